"""Long records in segments: the cores, the padding, and the results against the truth.

The records are 12 s of simulated case-1 backward rolling (16 Hz steady; a ramp from 14 to
18 Hz), analysed with ``segment_s = 4`` so that they are three segments; the simulator's truth
says what each window should find. Tolerances are those of the accuracy tests
(``test_process_accuracy``): speed within 0.2 %, whirl within 1 % or one bin (1 / window
length) with the right direction, the regime right on every window.

On the code before segments a record was read and analysed whole (one window of 12 s for the
steady record): peak memory grew with the record; these tests pin that each segment reads
only its padded slice and that the segmented results stay right.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rubexp.analysis.truth import compare_with_truth
from rubexp.pipeline.process import process_run
from rubexp.pipeline.segments import needed_pad, pad_samples, segment_cores
from rubexp.pipeline.settings import ProcessSettings

pytest.importorskip("rubexp.sim.sweeps")
SEGMENTED = {"segment_s": 4.0}


@pytest.fixture(scope="module")
def long_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    from rubexp.sim.sweeps import simulate_run

    root = tmp_path_factory.mktemp("long")
    common = {"duration_s": 12.0, "settle_s": 1.0, "sample_rate_hz": 4000.0,
              "baseline": False}
    return {
        "steady": simulate_run("choi1994-case1", root / "steady", speeds_hz=(16.0,),
                               sweep="up", min_revolutions=0, seed=3,
                               backward_trigger_hz=16.0, **common),
        "ramp": simulate_run("choi1994-case1", root / "ramp", speeds_hz=(14.0, 18.0),
                             sweep="up", ramp=True, seed=4, backward_trigger_hz=14.0,
                             **common),
    }


def _processed(run: Path, settings: dict[str, float], out: str) -> pd.DataFrame:
    res = process_run(run, out_dir=run / out, settings=settings, jobs=1)
    assert res.status == "processed" and res.ok, (res.message, res.failures)
    return compare_with_truth(run, res.table)


def _check(df: pd.DataFrame, rows: slice = slice(None)) -> None:
    assert df["true_regime"].notna().all()
    assert (df["regime"] == df["true_regime"]).all(), df[["window", "regime", "true_regime"]]
    assert df["speed_error_rel"].abs().max() < 2e-3
    sel = df.iloc[rows]
    tol = np.maximum(0.01 * sel["true_whirl_hz"].abs(), 1.0 / (sel["t_end_s"] - sel["t_start_s"]))
    assert (sel["whirl_error_hz"].abs() <= tol).all(), sel[["window", "whirl_hz",
                                                            "true_whirl_hz"]]
    assert (np.sign(df["whirl_hz"]) == np.sign(df["true_whirl_hz"])).all()


def test_cores_cover_the_record_in_equal_parts() -> None:
    st = ProcessSettings(segment_s=4.0, settle_s=0.5)
    assert segment_cores(4000 * 4 + 2000, 4000.0, st) is None  # 4 s after settling: whole
    cores = segment_cores(4000 * 12, 4000.0, st)
    assert cores is not None and len(cores) == 3  # 11.5 s in parts of at most 4 s
    assert cores[0][0] == 2000 and cores[-1][1] == 4000 * 12
    assert all(a[1] == b[0] for a, b in zip(cores, cores[1:], strict=False))  # contiguous
    sizes = [b - a for a, b in cores]
    assert max(sizes) <= 4 * 4000 and max(sizes) - min(sizes) <= 1


@pytest.mark.parametrize("speed_hz", [None, 0.5, 3.0, 16.0])
def test_the_padding_is_what_its_slice_needs(speed_hz: float | None) -> None:
    """The padding is the fixed point: the slice it makes needs no more at either end."""
    st = ProcessSettings(segment_s=4.0)
    fs, core = 4000.0, 16000
    pad = pad_samples(fs, core, st, speed_hz)
    tail = int(round(st.window_s * fs))
    assert needed_pad(fs, core + 2 * pad + tail, st, speed_hz) <= pad
    # three periods of the residual high-pass at least (its floor, 0.2 Hz, for no speed)
    hp = max(st.residual_highpass_fraction * (speed_hz or 0.5), 0.2)
    assert pad >= math.ceil(3 * fs / max(hp, 13 * fs / (core + 2 * pad + tail)))


def test_a_long_steady_record_in_segments_reads_slices_and_is_right(
        long_runs: dict[str, Path], monkeypatch: pytest.MonkeyPatch) -> None:
    from rubexp.io.hdf5 import HDF5Backend

    run = long_runs["steady"]
    whole = _processed(run, {}, "whole")
    assert len(whole) == 1  # 12 s < segment_s = 60 s: one window
    reads: list[int] = []
    real = HDF5Backend.read_slice

    def spy(self: HDF5Backend, name: str, a: int, b: int) -> np.ndarray:
        reads.append(b - a)
        return real(self, name, a, b)

    monkeypatch.setattr(HDF5Backend, "read_slice", spy)
    monkeypatch.setattr(HDF5Backend, "read_channel", lambda self, name: pytest.fail(
        f"{name} read whole"))
    df = _processed(run, SEGMENTED, "seg")
    assert list(df["window"]) == [0, 1, 2]
    np.testing.assert_allclose(df["t_start_s"], [0.0, 4.0, 8.0])
    np.testing.assert_allclose(df["t_end_s"], [4.0, 8.0, 12.0])
    # each channel of each segment read once, as a slice no longer than the core, its two
    # paddings and a ramp window (16 Hz: the padding is the edge trim, well under 3 s)
    assert len(reads) == 3 * 5 and max(reads) < 4000 * (4 + 2 * 3 + 2)
    _check(df)
    assert not df["flag_stator_unsettled"].any()
    # the same motion measured over a third of the time: runouts agree with the whole record
    # to 1 % (the orbit is steady; what differs is noise and the stretch kept)
    for col in ("rotor_runout_mm", "relative_runout_mm"):
        np.testing.assert_allclose(df[col], whole[col].iloc[0], rtol=0.01)


def test_a_long_ramp_in_segments_keeps_the_window_grid_and_is_right(
        long_runs: dict[str, Path]) -> None:
    run = long_runs["ramp"]
    whole = _processed(run, {}, "whole")
    df = _processed(run, SEGMENTED, "seg")
    # the same windows (2 s every 1 s from the record's start), whichever segment holds them
    pd.testing.assert_frame_equal(df[["window", "t_start_s", "t_end_s"]],
                                  whole[["window", "t_start_s", "t_end_s"]])
    assert len(df) == 11 and df["flag_ramp"].all()
    # at the record's two ends the stator's stretch is short (a chirp over 1 s): there the
    # whirl of the whole and of the segmented analysis are both within their own resolution,
    # and the windows between them within the tolerance
    _check(df, slice(1, -1))
    _check(whole, slice(1, -1))
    assert df["speed_hz"].to_numpy() == pytest.approx(whole["speed_hz"].to_numpy(), rel=1e-5)


def test_a_segment_shorter_than_a_window_is_refused() -> None:
    from rubexp._validate import SettingsError

    with pytest.raises(SettingsError, match="segment_s: 1 s is shorter than window_s = 2 s"):
        ProcessSettings(segment_s=1.0)

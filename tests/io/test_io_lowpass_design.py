"""The matching low-pass: designed in one place, validated, and refused in the user's terms.

Before, a record at 1e12 Hz or ``lowpass_hz = 1e-6`` ended in "Singular matrix" and
``lowpass_order = 1000`` in "9600 non-finite samples" (blaming the data). The design now goes
through :func:`rubexp.signal.filters.butterworth_sos`, which checks the rounded design against
the Butterworth it should be, and :func:`rubexp.io.prepare` turns a refusal into a
RecordError of the record naming ``lowpass_hz``, ``lowpass_order`` and ``sample_rate_hz``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.signal as sps
from io_samples import float_record

from rubexp import io
from rubexp._validate import RecordError, RigError, RubexpError
from rubexp.record import CHANNELS, Record
from rubexp.rig import load_rig
from rubexp.signal.filters import (
    DESIGN_RTOL,
    MAX_ORDER,
    FilterDesignError,
    butterworth_sos,
    min_cutoff_ratio,
)


def _record(fs_hz: float, n: int = 600, source: str = "rec.h5") -> Record:
    rng = np.random.default_rng(0)
    units = {"prox_x": "m", "prox_y": "m", "acc_x": "m/s^2", "acc_y": "m/s^2", "gear": "V"}
    return Record.from_arrays({c: rng.standard_normal(n) for c in CHANNELS}, units, fs_hz,
                              source=source)


# --- butterworth_sos ---------------------------------------------------------------------
@pytest.mark.parametrize("order", [1, 2, 4, 8, MAX_ORDER])
@pytest.mark.parametrize("ratio", [1e-5, 1e-3, 0.05, 0.45])
def test_design_is_scipys_butterworth_where_it_is_sound(order: int, ratio: float) -> None:
    """Sound designs are exactly scipy's (no change to any filter rubexp ran before)."""
    sos = butterworth_sos(1.0, ratio, order)
    np.testing.assert_array_equal(sos, sps.butter(order, ratio, output="sos", fs=1.0))
    _, h = sps.sosfreqz(sos, worN=[0.0, ratio], fs=1.0)
    np.testing.assert_allclose(np.abs(h), [1.0, math.sqrt(0.5)], rtol=DESIGN_RTOL)


def test_design_refused_below_the_ratio_float64_can_represent() -> None:
    """The threshold is sharp and found by bisection to 1 %: just above designs, below not."""
    r = min_cutoff_ratio(4)
    assert 1e-8 < r < 1e-5  # about 5e-7 for order 4 (float64, bilinear transform)
    butterworth_sos(1.0, r * 1.02, 4)
    with pytest.raises(FilterDesignError) as info:
        butterworth_sos(1.0, r / 1.5, 4)
    assert info.value.min_ratio == r and info.value.ratio == pytest.approx(r / 1.5)
    # the old failures: a singular start-up state, or an unstable rounded pole
    for fs, fc in ((1e12, 100.0), (2000.0, 1e-6)):
        with pytest.raises(FilterDesignError, match="cannot be designed"):
            butterworth_sos(fs, fc, 4)
        with pytest.raises(Exception, match="Singular matrix|LinAlg"):  # what scipy did
            sps.sosfiltfilt(sps.butter(4, fc, output="sos", fs=fs), np.ones(100))


@pytest.mark.parametrize(("args", "field"), [
    ((0.0, 10.0, 4), "sample_rate_hz"),
    ((float("nan"), 10.0, 4), "sample_rate_hz"),
    ((100.0, 50.0, 4), "cutoff_hz"),
    ((100.0, -1.0, 4), "cutoff_hz"),
    ((100.0, 10.0, 0), "order"),
    ((100.0, 10.0, MAX_ORDER + 1), "order"),
    ((100.0, 10.0, 1000), "order"),
    ((100.0, 10.0, 2.5), "order"),
])
def test_design_arguments_are_validated(args: tuple, field: str) -> None:
    with pytest.raises(RubexpError) as info:
        butterworth_sos(*args)
    assert info.value.field == field


def test_band_and_high_pass_designs() -> None:
    sos = butterworth_sos(1000.0, (10.0, 50.0), 3, "bandpass")
    np.testing.assert_array_equal(sos, sps.butter(3, [10.0, 50.0], "bandpass", output="sos",
                                                  fs=1000.0))
    np.testing.assert_array_equal(butterworth_sos(1000.0, 5.0, 2, "highpass"),
                                  sps.butter(2, 5.0, "highpass", output="sos", fs=1000.0))
    with pytest.raises(RubexpError, match="low_hz"):
        butterworth_sos(1000.0, (50.0, 10.0), 3, "bandpass")
    with pytest.raises(RubexpError, match="low_hz, high_hz"):
        butterworth_sos(1000.0, 10.0, 3, "bandpass")


def test_io_designs_no_filter_of_its_own() -> None:
    """One source: no scipy.signal.butter call left in rubexp/io."""
    io_dir = Path(io.__file__).parent
    for p in io_dir.glob("*.py"):
        assert "butter(" not in p.read_text(), p


# --- prepare: refused in the user's terms --------------------------------------------------
@pytest.mark.parametrize(("fs_hz", "lowpass_hz"), [(1e12, 100.0), (2000.0, 1e-6)])
def test_prepare_names_rate_and_lowpass(fs_hz: float, lowpass_hz: float) -> None:
    try:
        rig = dataclasses.replace(load_rig("choi1994-case1"), lowpass_hz=lowpass_hz,
                                  source="/runs/a/rig.toml")
    except RigError as exc:  # below the physical range of an acquisition low-pass: the rig
        assert "lowpass_hz" in str(exc)  # refuses it before any record is read
        return
    rec = _record(fs_hz)
    with pytest.raises(RecordError) as info:
        io.prepare(rec, rig)  # at once, not later on the samples
    msg = str(info.value)
    assert info.value.source == "rec.h5" and info.value.field == "sample_rate_hz"
    assert f"lowpass_hz = {lowpass_hz:g} Hz" in msg and "lowpass_order 4" in msg
    assert "/runs/a/rig.toml" in msg and f"{fs_hz:g} Hz" in msg
    assert "Singular" not in msg and "non-finite" not in msg
    assert f"lowpass_hz / sample_rate_hz >= {min_cutoff_ratio(4):.2g}" in msg


@pytest.mark.parametrize("fs_hz", [1e-9, 150.0])
def test_prepare_refuses_a_rate_below_twice_the_lowpass(fs_hz: float) -> None:
    """A record sampled below twice its anti-alias low-pass cannot hold the band the filter
    passes (1e-9 Hz was processed, exit 0): refused, naming the rate, the rig's low-pass and
    what to check."""
    rig = dataclasses.replace(load_rig("choi1994-case1"), source="/runs/a/rig.toml")
    with pytest.raises(RecordError) as info:
        io.prepare(_record(fs_hz), rig)
    msg = str(info.value)
    assert info.value.field == "sample_rate_hz" and f"{fs_hz:g} Hz" in msg
    assert "lowpass_hz = 100 Hz in rig.toml /runs/a/rig.toml" in msg and ">= 200 Hz" in msg
    io.prepare(_record(200.0), rig)  # twice the low-pass is enough


def test_a_gain_that_is_not_finite_is_said_so() -> None:
    """At 1e12 Hz the rounded design's gain is NaN: said "not finite", not "off by nan"."""
    rig = load_rig("choi1994-case1")
    with pytest.raises(RecordError) as info:
        io.prepare(_record(1e12), rig)
    assert "nan" not in str(info.value).lower()


def test_prepare_names_an_impossible_order() -> None:
    """lowpass_order 1000: refused as the rig's (RigError) or the record's (RecordError)."""
    base = load_rig("choi1994-case1")
    try:
        rig = dataclasses.replace(base, lowpass_order=1000)
    except RigError as exc:  # rig validation to physical ranges may refuse it first
        assert "lowpass_order" in str(exc)
        return
    with pytest.raises(RecordError) as info:
        io.prepare(_record(2000.0), rig)
    assert info.value.field == "lowpass_order"
    assert "1000" in str(info.value) and f"1 to {MAX_ORDER}" in str(info.value)
    assert "non-finite" not in str(info.value)


def test_prepare_at_a_high_but_sound_rate_still_filters() -> None:
    """1 MHz sampling (ratio 1e-4) designs fine and cuts a 300 Hz tone as |H|^2 predicts."""
    rig = load_rig("choi1994-case1")
    fs, n = 1e6, 200_000
    t = np.arange(n) / fs
    x = np.sin(2 * np.pi * 300.0 * t)
    units = {"prox_x": "m", "prox_y": "m", "acc_x": "m/s^2", "acc_y": "m/s^2", "gear": "V"}
    rec = Record.from_arrays({c: x.copy() for c in CHANNELS}, units, fs)
    out = io.prepare(rec, rig).si("acc_x")[n // 4: -n // 4]
    w = np.tan(np.pi * 300.0 / fs) / np.tan(np.pi * rig.lowpass_hz / fs)
    h2 = 1.0 / (1.0 + w ** 8)  # order 4, filtfilt: |H|^2
    # amplitude of whole periods (60 of them in the middle half): exact to ~1e-6
    amp = 2 * abs(np.mean(out * np.exp(-2j * np.pi * 300.0 * t[n // 4: -n // 4])))
    assert amp == pytest.approx(h2, rel=1e-3)


def test_prepare_of_a_read_record_names_its_file(tmp_path: Path) -> None:
    import h5py

    path = io.write(float_record(n=500), tmp_path / "fast.h5")
    with h5py.File(path, "r+") as f:
        f.attrs["sample_rate_hz"] = 1e12
    with pytest.raises(RecordError) as info:
        io.prepare(io.read(path), load_rig("choi1994-case1"))
    assert info.value.source == str(path)

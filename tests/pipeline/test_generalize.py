"""Issue 10: right answers on rigs and records the pipeline was never tuned on.

The generalization suite (rubexp.bench.generalize: 10 rigs drawn over the physical box with a
fixed seed, each swept up and down with taps) and one test per bullet of the issue's first
list, each of which failed on the code before the kinematic rules (commit 8cf0b01).

The suite's bars are the issue's (measured: 97.0 % of windows right, every rig 90 % or more,
no wrong answer with confidence above 0.8, mean confidence of wrong answers 0.38 against 0.94
for right ones, whirl right on every window whose truth is one whirl line).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rubexp.analysis.truth import compare_with_truth
from rubexp.pipeline.process import process_run
from rubexp.rig import load_rig

pytestmark = pytest.mark.slow


@pytest.fixture(scope="session")
def suite(tmp_path_factory: pytest.TempPathFactory) -> pd.DataFrame:
    from rubexp.bench.generalize import score_suite

    return score_suite(tmp_path_factory.mktemp("generalize") / "suite")


def test_suite_regimes(suite: pd.DataFrame) -> None:
    from rubexp.bench.generalize import per_rig_table

    table = per_rig_table(suite).set_index("rig")
    assert table.loc["all", "windows"] >= 180
    # the bars (96.5 % and 85 % before the stator's quasi-static motion was
    # estimated: tests/analysis/test_quasi_static.py)
    assert table.loc["all", "regime_ok"] >= 0.97
    assert (table.drop(index="all")["regime_ok"] >= 0.90).all(), table
    # every regime of the paper occurs in the suite, so every rule is exercised
    assert set(suite["true_regime"]) == {"no_rub", "partial_rub", "forward_whirl",
                                         "backward_rolling", "backward_slipping"}


def test_suite_confidence_means_something(suite: pd.DataFrame) -> None:
    from rubexp.bench.generalize import reliability_table

    right, wrong = suite[suite["regime_ok"]], suite[~suite["regime_ok"]]
    assert not ((~suite["regime_ok"]) & (suite["confidence"] > 0.8)).any()
    assert wrong["confidence"].mean() < right["confidence"].mean()
    rel = reliability_table(suite)
    confident = rel[rel["confidence"].map(lambda b: b.left >= 0.8)]
    assert (confident["right"].dropna() >= 0.99).all()


def test_suite_whirl(suite: pd.DataFrame) -> None:
    from rubexp.bench.generalize import whirl_one_line

    one = whirl_one_line(suite)
    assert len(one) >= 150
    # the bar: every one-line whirl (98.8 % before the whirl was chosen as the motion
    # at the clearance: tests/pipeline/test_whirl_choice.py)
    assert one["whirl_ok"].all(), one.loc[~one["whirl_ok"], ["rig", "record", "whirl_hz",
                                                            "true_whirl_hz"]]
    # the direction is never wrong where the whirl is one line
    assert (np.sign(one["whirl_hz"]) == np.sign(one["true_whirl_hz"])).mean() >= 0.99


# --- the first list -----------------------------------------------------------------
def _simulate(tmp: Path, rig: object, **kw: object) -> Path:
    from rubexp.sim.sweeps import simulate_run

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate_run(rig, tmp, **kw)  # type: ignore[arg-type]


def test_rolling_under_a_compliant_contact_is_rolling(tmp_path: Path) -> None:
    """A soft contact (1e6 N/m): the rolling whirl sits a few % below a Omega / C, the slip
    is 0; the old rule (|w| C / (a Omega) >= 0.99 with the nominal C) called it slipping."""
    from rubexp.sim.settings import ContactSettings, SimSettings

    run = _simulate(tmp_path / "soft", "choi1994-case1", speeds_hz=(14.0, 17.0, 20.0),
                    sweep="down", coast_down_from="backward_whirl", duration_s=2.0,
                    baseline=False, seed=5,
                    sim_settings=SimSettings(contact=ContactSettings(contact_stiffness_n_m=1e6)))
    df = compare_with_truth(run, process_run(run, only="regime").table)
    rolling = df[df["true_regime"] == "backward_rolling"]
    assert len(rolling) >= 2
    rig = load_rig(run)
    below = rolling["true_whirl_hz"].abs() / (rig.contact_radius_m * rolling["speed_hz"]
                                             / rig.clearance_m)
    assert (below < 0.99).all()  # the compliance is there
    assert (rolling["regime"] == "backward_rolling").all(), rolling[["regime", "reasons"]]


def test_the_whirl_is_the_line_across_the_clearance(tmp_path: Path) -> None:
    """Case 2, short records at 14-18 Hz in backward rolling: the rotor also rings at the
    coupled natural frequency w_rs+ (14.26 Hz), which the old rule took for the whirl."""
    run = _simulate(tmp_path / "c2", "choi1994-case2", speeds_hz=(14.0, 16.0, 18.0),
                    sweep="down", coast_down_from="backward_whirl", duration_s=1.0,
                    min_revolutions=0.0, baseline=False, seed=3)
    df = compare_with_truth(run, process_run(run, only="regime").table)
    rolling = df[df["true_regime"] == "backward_rolling"]
    assert len(rolling) >= 2
    assert (rolling["whirl_hz"] < -40).all()  # backward, at -a Omega / r
    np.testing.assert_allclose(rolling["whirl_hz"], rolling["true_whirl_hz"], rtol=0.01)
    assert (rolling["regime"] == "backward_rolling").all()


@pytest.mark.parametrize(("speed_hz", "duration_s"), [(2.5, 3.0), (3.0, 2.0), (3.5, 1.5),
                                                      (4.5, 1.5)])
def test_short_records_are_analysed_and_flagged(tmp_path: Path, speed_hz: float,
                                               duration_s: float) -> None:
    run = _simulate(tmp_path / "short", "choi1994-case1", speeds_hz=(speed_hz,), sweep="up",
                    duration_s=duration_s, min_revolutions=0.0, baseline=False, seed=2,
                    backward_trigger_hz=4.1)
    res = process_run(run, only="regime")
    assert res.n_failed == 0, res.failures
    row = res.table.iloc[0]
    assert bool(row["flag_short_record"]) and row["revolutions"] < 8
    assert row["regime"] in ("no_rub", "backward_rolling", "partial_rub", "backward_slipping")
    assert math.isfinite(row["confidence"])


def test_fewer_than_two_revolutions_fail_with_the_reason(tmp_path: Path) -> None:
    run = _simulate(tmp_path / "tiny", "choi1994-case1", speeds_hz=(2.0,), sweep="up",
                    duration_s=0.8, min_revolutions=0.0, baseline=False, seed=2)
    res = process_run(run, only="regime")
    assert res.n_failed == 1
    assert "too short" in res.failures[0][1] and "2 revolutions" in res.failures[0][1]


def test_gear_at_four_samples_per_tooth(tmp_path: Path) -> None:
    """4 kHz at 15 Hz: 4.4 samples per tooth, well below Nyquist for the 900 Hz tooth rate."""
    run = _simulate(tmp_path / "gear", "choi1994-case1", speeds_hz=(15.0,), sweep="up",
                    duration_s=2.0, sample_rate_hz=4000.0, baseline=False, seed=4)
    df = compare_with_truth(run, process_run(run, only="speed").table)
    assert (df["speed_source"] == "gear").all()
    assert df["speed_error_rel"].abs().max() < 2e-3


def test_a_60_minus_2_wheel_gives_the_eccentricity(tmp_path: Path) -> None:
    rig = load_rig("choi1994-case1").replace(gear_missing_teeth=2)
    run = _simulate(tmp_path / "w60-2", rig, speeds_hz=(5.0,), sweep="up", duration_s=2.0,
                    seed=6, baseline_settle_s=2.0)
    res = process_run(run, only=["speed", "eccentricity"])
    assert res.n_failed == 0, res.failures
    assert (res.table["gear_absolute_phase"]).all()
    ecc = res.eccentricity
    assert ecc is not None and ecc["source"] == "baseline_fit"
    assert ecc["eccentricity_mm"] == pytest.approx(0.5, rel=0.05)


def test_no_gear_no_guess(tmp_path: Path) -> None:
    """A flat gear and proximeters without a clear 1X: the nominal speed is used (capped
    confidence), never a line of the orbit that is not the 1X; without a nominal speed the
    record fails with ``no speed:``."""
    import h5py

    run = _simulate(tmp_path / "nogear", "choi1994-case1", speeds_hz=(8.0,), sweep="up",
                    duration_s=2.0, baseline=False, seed=8, backward_trigger_hz=4.1)
    rec = next((run / "records").glob("*.h5"))
    with h5py.File(rec, "r+") as f:
        d = f["channels/gear"]
        d[...] = np.zeros(d.shape, d.dtype)  # a dead tacho
    res = process_run(run, only="regime")
    row = res.table.iloc[0]
    assert row["speed_source"] in ("nominal", "orbit_1x")
    assert abs(row["speed_hz"] - 8.0) < 0.05 * 8.0
    if row["speed_source"] == "nominal":
        assert row["confidence"] <= 0.5
    with h5py.File(rec, "r+") as f:
        del f.attrs["nominal_speed_hz"]
        for ch in ("prox_x", "prox_y"):
            d = f["channels"][ch]
            rng = np.random.default_rng(0)
            d[...] = rng.integers(-3, 4, d.shape).astype(d.dtype)  # noise, no 1X
    res = process_run(run, only="regime")
    assert res.n_failed == 1 and "no speed:" in res.failures[0][1]


def test_stator_runout_of_a_short_record_is_settled(tmp_path: Path) -> None:
    """1 s records: the integration's residual path settles over 3 periods of its high-pass,
    which a fixed 10 % trim did not cover (stator runout 1.6-2.3x the true one). Compared with
    the true stator orbit: within 15 % (the accelerometer noise integrated over a short
    record), where the rotor rolls on the stator and so moves it (a free stator's runout is
    the noise floor, which the report draws)."""
    from rubexp.analysis.features import orbit_runout
    from rubexp.io import read_run

    run = _simulate(tmp_path / "one_s", "choi1994-case1", speeds_hz=(6.0, 10.0, 16.0),
                    sweep="down", coast_down_from="backward_whirl", duration_s=1.0,
                    min_revolutions=0.0, baseline=False, seed=9, truth_detail="full")
    res = process_run(run, only=["runout", "regime"])
    df = compare_with_truth(run, res.table)
    recs = {Path(r.source).name: r for r in read_run(run).records}
    ratios = []
    for row in df[df["true_regime"] == "backward_rolling"].itertuples():
        truth = recs[row.record].truth()
        assert truth is not None
        z = np.asarray(truth.arrays["stator_x_m"]) + 1j * np.asarray(truth.arrays["stator_y_m"])
        n = z.size
        true_mm = orbit_runout(z[n // 4: n - n // 4])[0] * 1e3  # a steady orbit: the middle
        ratios.append(row.stator_runout_mm / true_mm)
    assert len(ratios) >= 2 and all(0.85 <= r <= 1.15 for r in ratios), ratios

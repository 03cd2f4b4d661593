"""Processing against the truth the simulator stored: the bundled samples and a fresh rig.

Tolerances are the issue's: speed within 0.2 %; whirl within 1 % or one spectral bin
(1 / analysed length) with the right direction, on every record whose true regime is a single
whirl line (all but partial rub, where intermittent contact has no one whirl frequency: there
the truth's mean angular rate and the strongest spectral line differ by design); eccentricity
within 5 %; regime right on at least 95 % of records.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rubexp.analysis.truth import compare_with_truth
from rubexp.io import read_run
from rubexp.pipeline.process import process_run
from rubexp.rig import load_rig

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "data_samples"


def _check_accuracy(df: pd.DataFrame, *, min_regime: float = 0.95) -> None:
    assert len(df) > 0
    assert df["true_regime"].notna().all(), "every row has a truth"
    # speed: 0.2 %
    assert df["speed_error_rel"].abs().max() < 2e-3
    # whirl: 1 % or one bin, direction right, wherever the truth is one whirl line
    steady = df["true_regime"] != "partial_rub"
    bin_hz = 1.0 / (df["t_end_s"] - df["t_start_s"])
    tol = np.maximum(0.01 * df["true_whirl_hz"].abs(), bin_hz)
    err = df["whirl_error_hz"].abs()
    bad = steady & (err > tol)
    assert not bad.any(), df.loc[bad, ["record", "whirl_hz", "true_whirl_hz"]]
    wrong_dir = steady & (np.sign(df["whirl_hz"]) != np.sign(df["true_whirl_hz"]))
    assert not wrong_dir.any(), df.loc[wrong_dir, ["record", "whirl_hz", "true_whirl_hz"]]
    # regime
    acc = float(df["regime_ok"].mean())
    assert acc >= min_regime, df.loc[~df["regime_ok"], ["record", "regime", "true_regime",
                                                         "confidence"]]
    # a wrong regime is never a confident one
    assert (df.loc[~df["regime_ok"], "confidence"] < 0.8).all()


def _true_eccentricity(run_dir: Path) -> float:
    run = read_run(run_dir)
    truth = run.baseline[0].truth()
    assert truth is not None
    return float(truth.attrs["eccentricity_m"])


@pytest.fixture(scope="module", params=["choi1994-case1", "choi1994-case2"])
def processed_sample(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
                     ) -> tuple[Path, pd.DataFrame, dict]:
    src = SAMPLES / request.param
    if not src.is_dir():
        pytest.skip("data_samples not generated")
    run_dir = tmp_path_factory.mktemp(request.param) / "run"
    shutil.copytree(src, run_dir, ignore=shutil.ignore_patterns("results"))  # a fresh run
    res = process_run(run_dir)
    assert res.status == "processed"
    assert res.n_failed == 0, res.failures
    import json

    prov = json.loads((run_dir / "results" / "provenance.json").read_text())
    return run_dir, compare_with_truth(run_dir), prov


@pytest.mark.slow
def test_samples_against_truth(processed_sample: tuple[Path, pd.DataFrame, dict]) -> None:
    run_dir, df, prov = processed_sample
    _check_accuracy(df)
    ecc = prov["eccentricity"]
    assert ecc["source"] == "baseline_fit"
    e_true = _true_eccentricity(run_dir)
    assert abs(ecc["eccentricity_mm"] * 1e-3 - e_true) < 0.05 * e_true
    # the fit's own uncertainty is honest: the error is within 4 standard uncertainties
    assert abs(ecc["eccentricity_mm"] * 1e-3 - e_true) < 4 * ecc["eccentricity_std_mm"] * 1e-3


@pytest.mark.slow
def test_samples_show_every_regime_of_their_case(
        processed_sample: tuple[Path, pd.DataFrame, dict]) -> None:
    run_dir, df, _ = processed_sample
    found = set(df["regime"])
    if run_dir.parent.name.startswith("choi1994-case1"):
        # the paper's case 1: rolling, slipping (dry whip), partial rub and no rub
        assert {"no_rub", "partial_rub", "backward_rolling", "backward_slipping"} <= found
        slip = df[(df["regime"] == "backward_slipping") & (df["speed_hz"] < 12.0)]
        # dry whip (below Omega_slip) locks near the coupled natural frequency
        # w_rs+ = 19.5 Hz: within 10 % (the simulated whip sits 1-2 % below the theory's root)
        assert len(slip) >= 4
        assert np.all(np.abs(slip["whirl_hz"] + 19.5) < 2.0)
    else:
        # case 2: forward whirl and backward rolling, no backward slipping (paper Sec. 6.2)
        assert {"forward_whirl", "backward_rolling"} <= found
        assert "backward_slipping" not in found


@pytest.mark.slow
def test_sample_slipping_runouts_follow_the_whirl_they_slip_at(
        processed_sample: tuple[Path, pd.DataFrame, dict]) -> None:
    """Case 1's slipping windows: the rotor runout within 5 % of Eq. 7 at the window's
    measured whirl plus the 1X in contact (with the run's eccentricity), and the rotor orbit's
    whirl line within 5 % of Eq. 7's rotor radius up to 7.5 Hz (measured 0-3.3 % and
    0.1-1.4 %). The friction-limited branch (2.43 mm) they miss by 2-12 %: the windows slip
    slower (-17.84 to -18.13 Hz against -18.23 Hz), with a mean T/N of 0.18-0.26 against mu =
    0.3, and the radii are steep there. Above 8 Hz the stick-slip cycle smears the whirl line
    (5-13 % low) and swings the stator's radius (its 0-peak 8-25 % above Eq. 7), so neither is
    asserted there. Case 2 has no backward slipping."""
    from rubexp import theory

    run_dir, df, prov = processed_sample
    slip = df[df["regime"] == "backward_slipping"]
    if not run_dir.parent.name.startswith("choi1994-case1"):
        assert slip.empty
        return
    rig = load_rig("choi1994-case1")
    e = prov["eccentricity"]["eccentricity_mm"] * 1e-3
    at = theory.runouts_at_whirl(rig, slip["whirl_hz"].to_numpy(), slip["speed_hz"].to_numpy(),
                                 eccentricity_m=e)
    assert len(slip) >= 8
    np.testing.assert_allclose(slip["rotor_runout_mm"], at.rotor_runout_m * 1e3, rtol=0.05)
    low = (slip["speed_hz"] < 7.75).to_numpy()
    np.testing.assert_allclose(slip.loc[low, "rotor_whirl_line_mm"],
                               at.rotor_whirl_m[low] * 1e3, rtol=0.05)


@pytest.fixture(scope="module")
def fresh_dirty_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Another rig (lighter, stiffer rotor; smaller clearance), dirty sensors."""
    from rubexp.rig import load_rig
    from rubexp.sim.sensors import SensorSettings
    from rubexp.sim.sweeps import simulate_run

    rig = load_rig("choi1994-case1").replace(
        name="other-rig", rotor_mass_kg=0.45, rotor_natural_frequency_hz=13.0,
        clearance_m=0.9e-3, stator_natural_frequency_hz=26.0, eccentricity_m=0.3e-3)
    sensors = SensorSettings(noise=2.0, acc_offset_g=(0.05, -0.04), prox_offset_mm=(0.3, -0.2),
                             gear_tooth_error_rms_rad=2e-3, gear_missing_pulses=1,
                             prox_sensitivity_v_per_mm=1.0)
    out = tmp_path_factory.mktemp("other") / "run"
    simulate_run(rig, out, speeds_hz=[3.0, 5.0, 6.0, 8.0, 12.0, 16.0], sweep="both",
                 duration_s=2.0, settle_s=1.0, sample_rate_hz=4800.0, seed=11,
                 sensor_settings=sensors, backward_trigger_hz=4.5,
                 baseline_speeds_hz=[4.0, 6.0, 8.0, 10.0, 16.0, 19.0, 22.0],
                 eccentricity_phase_rad=1.3)
    return out


@pytest.mark.slow
def test_fresh_rig_with_dirty_sensors(fresh_dirty_run: Path) -> None:
    res = process_run(fresh_dirty_run)
    assert res.n_failed == 0, res.failures
    df = compare_with_truth(fresh_dirty_run)
    _check_accuracy(df)
    # the missing gear pulse was found and filled in every record
    assert (df["gear_missing_filled"] >= 1).all()
    import json

    prov = json.loads((fresh_dirty_run / "results" / "provenance.json").read_text())
    e_true = _true_eccentricity(fresh_dirty_run)
    assert abs(prov["eccentricity"]["eccentricity_mm"] * 1e-3 - e_true) < 0.05 * e_true


@pytest.mark.slow
def test_ramp_is_analysed_in_windows(tmp_path: Path) -> None:
    """One continuous 3 -> 18 Hz run-up in 20 s (0.75 Hz/s, fast for a rig), tapped at 4.1 Hz.

    Windows are 2 s with 1 s steps; at this sweep rate the speed changes by 1.5 Hz within
    a window (30 % at 5 Hz) and a rolling whirl chirps by ~5 Hz across it. A window whose
    truth changes regime within it (less than 90 % of it in one regime: 7 of the 19 here)
    has no single right answer; the others are scored at the bar of a fast ramp: 80 %
    (measured 11 of 12; 15 of 19 over all windows), and a wrong answer must not be confident
    (< 0.8; measured 0.38). Speed within 0.2 %.
    """
    from rubexp.sim.sweeps import simulate_run

    run_dir = simulate_run("choi1994-case1", tmp_path / "ramp", speeds_hz=[3.0, 18.0],
                           ramp=True, sweep="up", duration_s=20.0, baseline=False,
                           backward_trigger_hz=4.1, seed=3)
    res = process_run(run_dir)
    assert res.n_failed == 0
    df = compare_with_truth(run_dir)
    assert len(df) >= 15 and df["flag_ramp"].all()
    assert np.all(np.diff(df["speed_hz"]) > 0)  # windows follow the run-up
    assert df["speed_error_rel"].abs().max() < 2e-3
    single = df[df["true_regime_fraction"] >= 0.9]
    assert len(single) >= 12
    assert single["regime_ok"].mean() >= 0.8
    assert (single.loc[~single["regime_ok"], "confidence"] < 0.8).all()
    assert {"backward_rolling", "backward_slipping", "partial_rub"} <= set(df["regime"])


@pytest.mark.slow
def test_other_spin_direction_end_to_end(tmp_path: Path) -> None:
    """A rig whose rotor spins from y towards x: the probes see the mirror image, and
    processing (spin applied once, at ingestion) must give the same signed whirl as truth."""
    from rubexp.rig import load_rig
    from rubexp.sim.sweeps import simulate_run

    rig = load_rig("choi1994-case1").replace(spin="y_to_x", name="mirrored")
    run_dir = simulate_run(rig, tmp_path / "mirror", speeds_hz=[3.0, 5.0, 13.0], sweep="up",
                           duration_s=3.0, backward_trigger_hz=4.5, baseline=False, seed=5)
    res = process_run(run_dir)
    assert res.n_failed == 0
    df = compare_with_truth(run_dir)
    assert (np.sign(df["whirl_hz"]) == np.sign(df["true_whirl_hz"])).all()
    assert (df["whirl_hz"] > 0).any() and (df["whirl_hz"] < 0).any()  # both directions seen
    assert df["regime_ok"].all()

"""Issue 24's first list: the contact's evidence weighed with its uncertainty and with the
physical bounds no noise estimate overrides. Each test failed on the code before (commit
6ce0dcd; the figures it gave are in each docstring). The compliant contact of the list is
tested where its confidence was lost: against the run's rolling reference
(tests/pipeline/test_rolling_reference.py)."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from rubexp.analysis.contact import judge_contact, radius_stats
from rubexp.analysis.kinematics import K_SIGMA

C = 1e-3
TOL = 0.02


def _partial_rub_radius(n: int = 20000) -> np.ndarray:
    """A rotor at the bore a fifth of each turn and down to 0.2 C between (an impacting
    partial rub's relative radius: 0.2-1.0 C)."""
    theta = np.linspace(0, 40 * math.pi, n)
    return np.minimum(C, C * (0.6 + 0.5 * np.cos(theta)))


def test_impacts_read_as_noise_do_not_make_a_full_contact() -> None:
    """The issue's case: impacts' broadband stator acceleration gave a radius sigma of 0.436 C
    while the radius spans 0.2-1.0 C; the threshold fell to -0.33 C and every sample counted
    as touching ("full contact (100.0 %)", confidence 0.98-0.99). A noise cannot be wider than
    the radius it is part of: the threshold stays above 0.2 C and the contact is partial."""
    rho = _partial_rub_radius()
    stats = radius_stats(rho, 1000)
    c = judge_contact(stats, C, 0.436 * C, clearance_tolerance=TOL)
    assert c.state == "partial"
    assert c.threshold_m > 0.2 * C
    # the span's bound: (0.99 - 0.1) C over 2 z99, with its allowance
    assert c.sigma_rho_m < 0.3 * C
    # a model sigma the data hold is left as it is
    quiet = judge_contact(stats, C, 0.002 * C, clearance_tolerance=TOL)
    assert quiet.sigma_rho_m == pytest.approx(0.002 * C)
    assert quiet.threshold_m == pytest.approx(C * (1 - TOL) - K_SIGMA * 0.002 * C)


def test_no_threshold_rests_on_a_noise_wider_than_the_radius_that_holds_it() -> None:
    """A grazing partial rub (the radius 0.75-1.07 C) whose model noise is 1.25 C: the
    span's bound was used only where it turned a full contact into another state, so the
    window stayed full with its threshold at -2.8 C, at confidence 0.99 (lab box seed 1225,
    rig-04, truth partial_rub). Every judgement now takes the noise the data can hold."""
    rng = np.random.default_rng(4)
    rho = C * np.clip(1.0 + 0.07 * rng.standard_normal(20000), 0.75, 1.07)
    stats = radius_stats(rho, 1000)
    c = judge_contact(stats, C, 1.25 * C, clearance_tolerance=TOL)
    widest = (stats.high_m - stats.low_m) * 1.35 / (2 * 2.326)
    assert c.sigma_rho_m <= widest
    assert c.threshold_m >= C * (1 - TOL) - K_SIGMA * widest > 0
    assert c.confidence < 0.9


def _one_record(tmp: Path, rig, speed_hz: float, **kw) -> tuple:
    import rubexp
    from rubexp.analysis.truth import compare_with_truth
    from rubexp.pipeline.process import process_run
    from rubexp.sim.settings import ContactSettings, SimSettings, SupportSettings

    sim = SimSettings(ContactSettings(contact_stiffness_n_m=kw.pop("kc")),
                      supports=SupportSettings(stiffness_ratio_y=kw.pop("ky", 1.0)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rubexp.simulate_run(rig, tmp / "run", speeds_hz=[speed_hz], sweep="up",
                            duration_s=2.0, sample_rate_hz=5000.0, baseline=False, seed=3,
                            min_revolutions=4.0, sim_settings=sim, **kw)
    res = process_run(tmp / "run", only=["whirl", "regime"], report=False)
    df = compare_with_truth(tmp / "run", res.table)
    return df.iloc[0], res


def test_a_near_miss_is_not_called_contact_with_confidence(tmp_path: Path) -> None:
    """A free orbit just short of the bore (the case-1 rotor at 9.55 Hz, never in contact:
    its orbit's top 0.997 C, within the clearance's 2 % tolerance) came out ``partial_rub``
    at confidence 0.97. Its stator does not move beyond its noise, so nothing pushes it: the
    contact rests on the radius alone, which reaches the bore with probability 0.44: no
    better than a coin toss (a grazing contact looks the same)."""
    from rubexp.rig import load_rig

    row, res = _one_record(tmp_path, load_rig("choi1994-case1"), 9.55, kc=1e8)
    assert row["true_regime"] == "no_rub"
    assert row["confidence"] <= 0.5, row["reasons"]
    assert "no force on the stator" in row["reasons"]
    log = res.decision_log
    assert {"stator_force", "bore_reached"} <= set(log["test"])


def test_steady_rolling_on_a_compliant_contact_is_rolling_with_confidence(
        tmp_path: Path) -> None:
    """Steady backward rolling pressed 1.4 % of C into a soft contact (3e5 N/m): its measured
    radius lies above C and spans 0.997-1.032 C, and the decision stays rolling with
    confidence. (The issue's compliant runs came from another simulator, where a run's
    rolling windows stray from their reference by their compliance, speed by speed: that is
    tests/pipeline/test_rolling_reference.py's test of a window held against the scatter.)"""
    from rubexp.rig import load_rig

    row, _ = _one_record(tmp_path, load_rig("choi1994-case1"), 5.5, kc=3e5,
                         backward_trigger_hz=4.0)
    assert row["true_regime"] == "backward_rolling"
    assert row["feature_relative_radius_ratio"] > 1.005  # pressed into the stator
    assert row["regime"] == "backward_rolling"
    assert row["confidence"] > 0.9, row["reasons"]


def test_a_partial_rub_lifting_off_at_the_bore_is_no_full_contact(tmp_path: Path) -> None:
    """A lab-box rig (seed 7, rig 9: supports Ky/Kx 0.815, a 2.3e7 N/m contact) at 17.55 Hz:
    the synchronous whirl presses on the bore with a force its supports modulate at 2X, down
    to zero a quarter of the time, leaving gaps of 0.2 % of C, which the radius (0.996-1.012
    C) cannot show. It came out ``forward_whirl`` at confidence 1.00 with "full contact
    (100.0 %)"; the normal force's values at zero now make it a partial rub."""
    from rubexp.bench._rigbox import rig_from_draw

    draw = {"mass_ratio": 0.627102150096172, "frequency_ratio": 2.2299807344844016,
            "clearance_mm": 1.535397285280729, "radius_ratio": 3.430298651562214,
            "contact_stiffness_n_m": 22965647.229486722,
            "friction_coefficient": 0.11890419664935915,
            "eccentricity_ratio": 0.19788795548462385, "noise": 0.65,
            "sample_rate_hz": 9250.0, "record_length_s": 6.0,
            "stiffness_ratio_y": 0.8153429883159298, "speed_fluctuation": 0.0,
            "near_miss_ratio": 0.9941172805497741, "rotor_mass_kg": 0.7529735764482313,
            "rotor_natural_frequency_hz": 17.37758681979619,
            "stator_loss_factor": 0.06432201826434293, "spin": "y_to_x",
            "eccentricity_phase_rad": 5.238378608266915}
    spec = rig_from_draw(draw)
    row, res = _one_record(tmp_path, spec.rig.replace(lowpass_hz=200.0), 17.55,
                           kc=spec.contact_stiffness_n_m, ky=draw["stiffness_ratio_y"],
                           eccentricity_phase_rad=draw["eccentricity_phase_rad"])
    assert row["true_regime"] == "partial_rub"
    assert row["regime"] == "partial_rub", row["reasons"]
    assert row["hold_away_share"] > 0.1
    assert "force_held" in set(res.decision_log["test"])

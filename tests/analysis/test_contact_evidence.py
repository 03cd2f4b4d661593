"""Issue 24's first list: the contact's evidence weighed with its uncertainty and with the
physical bounds no noise estimate overrides. Each test failed on the code before (commit
6ce0dcd; the figures it gave are in each docstring). (The compliant contact of the list is
not here: see the issue's closing note.)"""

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

"""Issue 24's first list: the contact's evidence weighed with its uncertainty and with the
physical bounds no noise estimate overrides. Each test failed on the code before (commit
6ce0dcd; the figures it gave are in each docstring)."""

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


def test_a_compliant_steady_contact_is_trusted_within_the_stators_motion() -> None:
    """The issue's case: steady rolling under a compliant contact, the relative radius's
    1-99 % span 0.988-1.019 C with a sample noise of 0.002 C, was called rolling at confidence
    0.0005-0.65: its excess over C was taken for error the noise could not explain. A contact
    is no softer than the stator's mount, so it can be compressed as far as the stator moves
    under its force (here 0.2 C): the excess is the compliance, and the contact is sure."""
    rng = np.random.default_rng(1)
    theta = np.linspace(0, 40 * math.pi, 20000)
    rho = C * (1.0035 + 0.0125 * np.sin(theta)) + 0.002 * C * rng.standard_normal(theta.size)
    stats = radius_stats(rho, 1000)
    assert stats.low_m / C == pytest.approx(0.988, abs=0.003)
    assert stats.high_m / C == pytest.approx(1.019, abs=0.003)
    before = judge_contact(stats, C, 0.002 * C, clearance_tolerance=TOL)
    assert before.state == "full" and before.confidence < 0.1  # no stator motion given
    c = judge_contact(stats, C, 0.002 * C, clearance_tolerance=TOL,
                      penetration_bound_m=0.2 * C)
    assert c.state == "full" and c.confidence > 0.99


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


def test_a_near_miss_is_not_called_contact(tmp_path: Path) -> None:
    """A free orbit just short of the bore (the case-1 rotor at 9.55 Hz, never in contact:
    its orbit's top 0.997 C, within the clearance's 2 % tolerance) came out ``partial_rub``
    at confidence 0.97. Its stator does not move beyond its noise, so nothing pushes it: the
    contact rests on the radius alone, which reaches the bore with probability below one
    half."""
    from rubexp.rig import load_rig

    row, res = _one_record(tmp_path, load_rig("choi1994-case1"), 9.55, kc=1e8)
    assert row["true_regime"] == "no_rub"
    assert row["regime"] == "no_rub", row["reasons"]
    assert 0.5 < row["confidence"] < 0.8  # the radius alone cannot say much
    assert "no force on the stator" in row["reasons"]
    log = res.decision_log
    assert {"stator_force", "bore_reached"} <= set(log["test"])


def test_compliant_rolling_on_anisotropic_supports_is_sure(tmp_path: Path) -> None:
    """Steady rolling (case 1 at 5 Hz, tapped into backward whirl) on a soft contact (2e6
    N/m: penetration 0.13 % of C) and supports 20 % softer along y, with little sensor noise:
    the relative radius spans 0.967-1.032 C around a sample noise of 0.01 C; it was called
    rolling at confidence 2e-7."""
    from rubexp.rig import load_rig

    row, _ = _one_record(tmp_path, load_rig("choi1994-case1"), 5.0, kc=2e6, ky=0.8,
                         noise=0.3, backward_trigger_hz=5.0)
    assert row["true_regime"] == row["regime"] == "backward_rolling"
    assert row["confidence"] > 0.9

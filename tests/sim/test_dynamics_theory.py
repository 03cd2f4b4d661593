"""The simulator against closed-form theory: Jeffcott, rolling runouts (Eq. 7), dry whip."""

from __future__ import annotations

import math

import numpy as np
import pytest

import rubexp.theory as theory
from rubexp.rig import load_rig
from rubexp.sim.dynamics import SimState, simulate_motion
from rubexp.sim.profiles import SpeedProfile

CASE1 = load_rig("choi1994-case1")
CASE2 = load_rig("choi1994-case2")


def _mean_whirl_hz(motion) -> float:  # noqa: ANN001
    d = motion.rotor_m - motion.stator_m
    theta = np.unwrap(np.angle(d))
    return float((theta[-1] - theta[0]) / (2 * math.pi * (motion.time_s[-1] - motion.time_s[0])))


@pytest.mark.parametrize("speed_hz", [5.0, 20.0])
def test_stator_free_unbalance_response_is_jeffcott(speed_hz: float) -> None:
    # below and above the 11.7 Hz critical. e = 0.1 mm keeps orbit and start-up transient
    # (free whirl at 11.7 Hz) well inside C, so the stator-free rotor never touches the ring
    # (with 0.5 mm the 20 Hz start-up transient hits it and whips on it: not Jeffcott).
    # settle 15 s: the free transient decays as exp(-zeta w_n t) = exp(-0.735 t) -> 2e-5 of
    # its start, far below the 0.5 % tolerance of the issue; the integrator is at 1e-7.
    rig = CASE1.replace(eccentricity_m=1e-4)
    motion, _ = simulate_motion(rig, SpeedProfile.steady(speed_hz), 1.0, settle_s=15.0,
                                stator_present=False, eccentricity_phase_rad=0.3,
                                output_rate_hz=2000.0)
    assert not motion.in_contact.any()
    vec = np.mean(motion.rotor_m * np.exp(-1j * (motion.shaft_angle_rad - 0.3)))
    expected = complex(theory.jeffcott_response(rig, speed_hz))
    assert abs(vec - expected) < 0.005 * abs(expected)
    # sign check of the frame: forward 1X (whirl = +speed)
    assert np.median(motion.whirl_hz) == pytest.approx(speed_hz, rel=1e-3)
    assert np.all(motion.stator_m == 0)


@pytest.mark.parametrize(("rig", "speed_hz"), [(CASE1, 5.0), (CASE1, 13.0), (CASE2, 8.0)])
def test_steady_backward_rolling_matches_eq7(rig, speed_hz: float) -> None:  # noqa: ANN001
    rig0 = rig.replace(eccentricity_m=0.0)  # Eq. 4-7 are without eccentricity
    motion, _ = simulate_motion(rig0, SpeedProfile.steady(speed_hz), 0.5, settle_s=3.0,
                                initial_state=SimState.backward_whirl(rig0, speed_hz),
                                output_rate_hz=4000.0)
    assert motion.in_contact.all()
    rel = np.abs(motion.rotor_m - motion.stator_m)
    radius = float(np.mean(rel))  # C + penetration (N / k_c)
    whirl = _mean_whirl_hz(motion)
    compliant = -rig.contact_radius_m * speed_hz / radius
    # stick-slip friction has no regularisation bias: rolling is exact up to the integrator
    # (1e-7) and the settling transient; 0.05 % leaves room for both
    assert whirl == pytest.approx(compliant, rel=5e-4)
    assert whirl == pytest.approx(float(theory.rolling_whirl_hz(rig, speed_hz)), rel=5e-3)
    assert np.all(np.abs(motion.slip_velocity_m_s) < 1e-3 * rig.contact_radius_m
                  * 2 * math.pi * speed_hz)
    # Eq. 7 runouts scale with the contact radius C: evaluate at the simulated radius
    fr = theory.full_rub(rig0, whirl)
    scale = radius / rig.clearance_m
    assert np.mean(np.abs(motion.rotor_m)) == pytest.approx(
        float(fr.rotor_runout_m) * scale, rel=2e-3)
    assert np.mean(np.abs(motion.stator_m)) == pytest.approx(
        float(fr.stator_runout_m) * scale, rel=2e-3)
    assert np.mean(motion.normal_force_n) == pytest.approx(float(fr.normal_force_n) * scale,
                                                           rel=5e-3)
    # friction needed for rolling stays inside the cone
    assert np.all(np.abs(motion.tangential_force_n)
                  <= motion.attrs["friction_coefficient"] * motion.normal_force_n + 1e-12)
    assert (motion.regime == 3).all()  # backward_rolling


@pytest.mark.parametrize(("ecc_m", "speed_hz"), [(0.0, 7.0), (0.5e-3, 8.0)])
def test_dry_whip_whirl_locks_at_friction_limit(ecc_m: float, speed_hz: float) -> None:
    rig = CASE1.replace(eccentricity_m=ecc_m)
    motion, _ = simulate_motion(rig, SpeedProfile.steady(speed_hz), 1.0, settle_s=4.0,
                                initial_state=SimState.backward_whirl(rig, speed_hz),
                                output_rate_hz=4000.0)
    root = theory.dry_whip_whirl_hz(rig)
    assert root is not None
    whirl = _mean_whirl_hz(motion)
    # The simulated dry whip is a stick-slip limit cycle around the steady slip of Eq. 4-6
    # (N swings about +-30 %, short sticks), so its mean whirl sits 1-2 % below the root
    # of |T/N| = mu_k (measured 1.3 % at e = 0 and 1.7 % with e = 0.5 mm; unchanged when the
    # stick relaxation time or contact damping change 25x, so it is the model's physics, not
    # a regularisation); it is nowhere near rolling (-a Omega / C, 20-35 % away).
    assert whirl == pytest.approx(root, rel=0.02)
    assert abs(whirl - float(theory.rolling_whirl_hz(rig, speed_hz))) > 0.15 * abs(whirl)
    assert motion.in_contact.all()
    assert (motion.regime == 4).all()  # backward_slipping
    # friction opposes the true slip: T has the sign of v_slip and saturates while slipping
    # (below ~5e-3 m/s the stick law relaxes the slip to zero with |T| < mu N: see _kernel)
    surface = rig.contact_radius_m * 2 * math.pi * speed_hz
    slipping = np.abs(motion.slip_velocity_m_s) > 0.1 * surface
    mu_n = motion.attrs["friction_coefficient"] * motion.normal_force_n
    assert slipping.mean() > 0.3  # a stick-slip cycle: slips most of the time, sticks briefly
    np.testing.assert_allclose(motion.tangential_force_n[slipping],
                               np.sign(motion.slip_velocity_m_s[slipping]) * mu_n[slipping],
                               rtol=1e-9)

"""The simulator at the edges: zero damping, huge unbalance, clearance near zero, stiff contact.

Each must give finite motion that keeps the contact law (N >= 0, |T| <= mu N) or a clear
SettingsError, never NaN.
"""

from __future__ import annotations

import numpy as np
import pytest

from rubexp._validate import SettingsError
from rubexp.rig import load_rig
from rubexp.sim.dynamics import SimState, simulate_motion
from rubexp.sim.profiles import SpeedProfile
from rubexp.sim.settings import ContactSettings

CASE1 = load_rig("choi1994-case1")


def _check_contact_law(m, mu: float) -> None:
    for arr in (m.rotor_m, m.stator_m, m.normal_force_n, m.tangential_force_n):
        assert np.all(np.isfinite(arr))
    assert np.all(m.normal_force_n >= 0)
    # friction never exceeds Coulomb (1e-9 relative: round-off of the clip)
    assert np.all(np.abs(m.tangential_force_n) <= mu * m.normal_force_n * (1 + 1e-9) + 1e-12)


def test_zero_damping_rolling_stays_bounded() -> None:
    rig = CASE1.replace(rotor_loss_factor=0.0, stator_loss_factor=0.0, eccentricity_m=0.0)
    m, _ = simulate_motion(rig, SpeedProfile.steady(5.0), 1.0,
                           initial_state=SimState.backward_whirl(rig, 5.0))
    _check_contact_law(m, rig.friction_coefficient)
    rel = np.abs(m.rotor_m - m.stator_m)
    # undamped but constrained by the contact: the relative orbit stays at the clearance
    assert rel.max() < 1.05 * rig.clearance_m


def test_huge_unbalance_is_finite() -> None:
    rig = CASE1.replace(eccentricity_m=10 * CASE1.clearance_m)  # e = 10 C
    m, _ = simulate_motion(rig, SpeedProfile.steady(8.0), 0.5)
    _check_contact_law(m, rig.friction_coefficient)
    assert m.in_contact.any()


def test_clearance_near_zero_is_finite() -> None:
    rig = CASE1.replace(clearance_m=1e-6)  # 1 um: contact almost at once
    m, _ = simulate_motion(rig, SpeedProfile.steady(5.0), 0.5)
    _check_contact_law(m, rig.friction_coefficient)


def test_stiff_contact_is_finite_and_penetrates_less() -> None:
    soft = ContactSettings(contact_stiffness_n_m=1e6)
    stiff = ContactSettings(contact_stiffness_n_m=1e9)
    rig = CASE1.replace(eccentricity_m=0.0)
    start = SimState.backward_whirl(rig, 5.0)
    pens = []
    for s in (soft, stiff):
        m, _ = simulate_motion(rig, SpeedProfile.steady(5.0), 0.3, initial_state=start,
                               settings=s)
        _check_contact_law(m, rig.friction_coefficient)
        pens.append(np.max(np.abs(m.rotor_m - m.stator_m)) - rig.clearance_m)
    assert 0 < pens[1] < pens[0] / 10  # 1000x stiffer: far less penetration


def test_a_diverging_state_is_an_error_not_nan() -> None:
    # a stator kicked at 100 m/s: a state no rig can follow, refused with the reason
    bad = SimState(rotor_m=0j, rotor_velocity_m_s=0j, stator_m=0j, stator_velocity_m_s=100 + 0j,
                   shaft_angle_rad=0.0, time_s=0.0)
    with pytest.raises(SettingsError, match="diverged"):
        simulate_motion(CASE1, SpeedProfile.steady(5.0), 0.5, initial_state=bad)

"""Stability of steady solutions: eigenvalues against a nonlinear time integration."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rubexp.rig import load_rig
from rubexp.theory import (
    full_rub,
    full_rub_stability,
    rolling_bands_hz,
    rolling_stability,
    synchronous_full_rub,
)
from rubexp.theory.stability import sliding_rhs
from rubexp.theory.stiffness import TWO_PI

CASE1 = load_rig("choi1994-case1")


def _deviation_growth(rig, x0, whirl_hz, mu, u, t_end):
    """Observed log growth rate of a 1e-6 perturbation of the nonlinear model."""
    pert = x0 + np.array([1e-6 * rig.clearance_m, 0, 1e-6, 0, 0, 0])
    sol = solve_ivp(lambda t, x: sliding_rhs(rig, x, whirl_hz, mu, u)[0], (0, t_end), pert,
                    rtol=1e-10, atol=1e-16, dense_output=True)
    dev = [np.linalg.norm((sol.sol(t) - x0)[:2]) for t in (t_end / 2, t_end)]
    return np.log(dev[1] / dev[0]) / (t_end / 2)


def test_synchronous_stability_matches_time_integration() -> None:
    # friction destabilises synchronous full rub (Jiang & Ulbrich): stable at mu = 0.3,
    # unstable at mu = 1.0, case 1 at 18 Hz
    lo = synchronous_full_rub(CASE1, 18.0, 0.3)
    hi = synchronous_full_rub(CASE1, 18.0, 1.0)
    assert lo.any_stable and not hi.any_stable
    s = synchronous_full_rub(CASE1, 12.0, 1.0)
    k = int(np.flatnonzero(s.exists)[0])
    u = CASE1.rotor_mass_kg * CASE1.eccentricity_m * (TWO_PI * 12.0) ** 2 * np.exp(
        1j * s.delta_rad[k])
    x0 = np.array([s.rotor_runout_m[k], 0, s.tau_rad[k], 0, 0, 0])
    rate = _deviation_growth(CASE1, x0, 12.0, 1.0, u, 0.6)
    # the slowest mode dominates after a few time constants; 35 % covers the faster modes'
    # leftovers over half a window of 0.3 s
    assert rate < 0 and s.stable[k]
    assert rate == pytest.approx(s.growth_rate_per_s[k], rel=0.35)


def test_dry_whip_growth_matches_time_integration() -> None:
    w = -18.23
    fr = full_rub(CASE1, w)
    st = full_rub_stability(CASE1, w)
    x0 = np.array([float(fr.rotor_runout_m), 0, float(fr.tau_rad), 0, 0, 0])
    rate = _deviation_growth(CASE1, x0, w, float(fr.friction_ratio), 0j, 0.3)
    assert float(st.growth_rate_per_s) > 0 and not bool(st.stable)
    assert rate == pytest.approx(float(st.growth_rate_per_s), rel=0.35)


def test_rolling_stability_is_friction_limit() -> None:
    # rolling_stability evaluates N and T/N pointwise; rolling_bands_hz finds the same limits
    # as polynomial roots: the two must agree away from the band edges
    speeds = np.array([3.0, 4.5, 5.5, 6.2, 7.0, 12.0])
    ok = rolling_stability(CASE1, speeds)
    k = CASE1.clearance_m / CASE1.contact_radius_m
    bands = rolling_bands_hz(CASE1, "friction")
    inside = [any(lo * k <= s <= (np.inf if hi is None else hi * k) for lo, hi in bands)
              for s in speeds]
    assert ok.tolist() == inside
    # N <= 0 below C f_r / a; |T/N| > 0.3 between the dry-whip whirl and past w_s
    assert ok.tolist() == [False, True, True, False, False, True]

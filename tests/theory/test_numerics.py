"""Numerical stability: zero damping, resonances, zero whirl, tiny clearance, huge eccentricity.

All run with warnings turned into errors: no RuntimeWarning spam, no NaN where a value exists.
"""

from __future__ import annotations

import numpy as np
import pytest

from rubexp._validate import RubexpError
from rubexp.rig import load_rig
from rubexp.theory import (
    crossing_frequencies,
    eccentric_band,
    eccentric_rub,
    full_rub,
    jeffcott_response,
    omega_slip_hz,
    receptance,
    slipping_whirl_friction_hz,
    synchronous_full_rub,
    transitions,
)

pytestmark = pytest.mark.filterwarnings("error")

CASE1 = load_rig("choi1994-case1")
UNDAMPED = CASE1.replace(rotor_loss_factor=0.0, stator_loss_factor=0.0)


def _fields(fr):
    return (fr.normal_force_n, fr.tangential_force_n, fr.friction_ratio, fr.rotor_runout_m,
            fr.stator_runout_m, fr.tau_rad, fr.gamma_rad)


def test_zero_damping_no_nan_and_signs() -> None:
    plus, minus = crossing_frequencies(UNDAMPED)
    w = np.concatenate([np.linspace(-60, 60, 20001), [0.0, plus, -plus, minus,
                                                       UNDAMPED.stator_natural_frequency_hz]])
    fr = full_rub(UNDAMPED, w)
    for x in _fields(fr):
        assert not np.isnan(x).any()
    # undamped: T = 0 and mu = 0 everywhere; N changes sign at w_r, w_rs+, w_s
    assert np.all(fr.tangential_force_n == 0)
    assert np.all(np.abs(fr.friction_ratio) < 1e-12)
    eps = 1e-6
    n = full_rub(UNDAMPED, [plus * (1 - eps), plus * (1 + eps)]).normal_force_n
    assert n[0] > 1e3 and n[1] < -1e3  # +inf from below, -inf from above the resonance
    n_r = full_rub(UNDAMPED, [11.7 * (1 - eps), 11.7 * (1 + eps)]).normal_force_n
    assert n_r[0] < 0 < n_r[1]


def test_exact_resonance_is_inf_not_nan() -> None:
    # the stator at its own undamped resonance: D_s = 0 exactly -> receptance inf, r_r = 0
    fs = UNDAMPED.stator_natural_frequency_hz
    rec = receptance(UNDAMPED, fs)
    assert np.isinf(rec.stator.real) and not np.isnan(rec.stator.imag)
    fr = full_rub(UNDAMPED, fs)
    assert float(fr.rotor_runout_m) == 0.0
    assert float(fr.normal_force_n) == 0.0 and not bool(fr.admissible)
    # rotor alone at its undamped critical speed: infinite response, no NaN
    z = jeffcott_response(UNDAMPED, UNDAMPED.rotor_natural_frequency_hz)
    assert np.isinf(abs(z)) and not np.isnan(z.real)


def test_whirl_zero_and_tiny_clearance() -> None:
    fr = full_rub(CASE1, 0.0)
    k_r, k_s = CASE1.rotor_stiffness_n_m, CASE1.stator_stiffness_n_m
    # static: rotor and stator springs in series pulling apart -> N = -C K_r K_s / (K_r + K_s)
    assert float(fr.normal_force_n) == pytest.approx(-CASE1.clearance_m * k_r * k_s / (k_r + k_s))
    assert float(fr.tangential_force_n) == 0.0
    tiny = CASE1.replace(clearance_m=1e-6)  # the smallest clearance a rig may have (1 um)
    frt = full_rub(tiny, np.linspace(-50, 50, 101))
    base = full_rub(CASE1, np.linspace(-50, 50, 101))
    # everything is linear in C
    np.testing.assert_allclose(frt.normal_force_n, base.normal_force_n * 1e-6 / 1.035e-3,
                               rtol=1e-9)
    assert np.isfinite(frt.friction_ratio).all()
    t = transitions(tiny)  # rolling speeds scale with C, none NaN
    assert t.backward_rolling_from_hz == pytest.approx(
        transitions(CASE1).backward_rolling_from_hz * 1e-6 / 1.035e-3, rel=1e-9)


def test_huge_eccentricity_reports_no_solution() -> None:
    sol = eccentric_rub(CASE1, 10.0, -19.5, np.linspace(0, 2 * np.pi, 16), eccentricity_m=1.0)
    assert not sol.exists.all()
    assert np.isnan(sol.normal_force_n[~sol.exists]).all()
    assert not sol.admissible[~sol.exists].any()
    band = eccentric_band(CASE1, [10.0], -19.5, eccentricity_m=1.0)
    assert not band.all_phases_exist[0]
    assert synchronous_full_rub(CASE1, 10.0, eccentricity_m=1.0).exists.sum() <= 2
    # broken where slip would begin: Omega_slip is that start, C w_rs+ / a (no slipping)
    start = CASE1.clearance_m * crossing_frequencies(CASE1)[0] / CASE1.contact_radius_m
    assert omega_slip_hz(CASE1, eccentricity_m=1.0) == start


def test_zero_eccentricity_equals_e0_solution() -> None:
    w = np.linspace(-40, 40, 81)
    sol = eccentric_rub(CASE1, 10.0, w, 0.3, eccentricity_m=0.0)
    fr = full_rub(CASE1, w)
    np.testing.assert_allclose(sol.rotor_runout_m, fr.rotor_runout_m, rtol=1e-12)
    np.testing.assert_allclose(sol.normal_force_n, fr.normal_force_n, rtol=1e-9, atol=1e-12)


def test_million_whirl_speeds_evaluate_finite() -> None:
    # (speed is measured in rubexp.bench.theory, not here)
    fr = full_rub(CASE1, np.linspace(-100, 100, 1_000_000))
    assert fr.normal_force_n.shape == (1_000_000,)
    assert np.isfinite(fr.normal_force_n).all() and np.isfinite(fr.friction_ratio).all()


def test_jeffcott_against_ode_steady_state() -> None:
    # M z'' + C z' + K z = M e W^2 e^{iWt}  ->  z = M e W^2 / (K - M W^2 + i C W)
    speeds = np.array([1.0, 5.0, 11.7, 20.0, 50.0])
    w = 2 * np.pi * speeds
    m, c, k = CASE1.rotor_mass_kg, CASE1.rotor_damping_ns_m, CASE1.rotor_stiffness_n_m
    expect = m * 0.5e-3 * w**2 / (k - m * w**2 + 1j * c * w)
    np.testing.assert_allclose(jeffcott_response(CASE1, speeds), expect, rtol=1e-12)
    # below the critical speed the free response is in phase (forward 1X, |phase| < 90 deg)
    assert abs(np.angle(jeffcott_response(CASE1, 5.0))) < np.pi / 2


def test_missing_inputs_are_clear_errors() -> None:
    bare = CASE1.replace(eccentricity_m=None, friction_coefficient=None)
    with pytest.raises(RubexpError, match="eccentricity"):
        jeffcott_response(bare, 5.0)
    with pytest.raises(RubexpError, match="friction"):
        slipping_whirl_friction_hz(bare)
    t = transitions(bare)  # still works: eccentricity- and friction-dependent keys are None
    assert t.omega_slip_hz is None and t.slipping_whirl_friction_hz is None
    assert t.backward_slipping_from_hz == pytest.approx(transitions(CASE1).
                                                        backward_slipping_from_hz)

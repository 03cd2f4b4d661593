"""Closed forms against direct numerical solutions of the complex equations (hypothesis).

Eq. 4-6: with the contact normal as phase reference the equations are linear in Z_r, Z_s and
F = N(1 + i mu): a 3x3 complex solve, independent of the closed forms. Eq. 11 with Eq. 6:
solved by a Newton iteration (scipy fsolve) from a perturbed start. Tolerances are relative
1e-7 (double precision through a 3x3 solve or a converged Newton iteration on well-conditioned
random rigs; conditioning is kept away from resonances by the samplers).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import fsolve
from theory_strategies import rigs

from rubexp.rig import Rig
from rubexp.theory import (
    dynamic_stiffness,
    eccentric_rub,
    full_rub,
    synchronous_full_rub,
)
from rubexp.theory.stability import sliding_rhs
from rubexp.theory.stiffness import TWO_PI

whirls = st.floats(-100.0, 100.0).filter(lambda w: abs(w) > 0.1)
SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(rigs(), whirls)
def test_full_rub_matches_linear_solve(rig: Rig, whirl_hz: float) -> None:
    d = dynamic_stiffness(rig, whirl_hz)
    dr, ds = complex(d.rotor), complex(d.stator)
    c = rig.clearance_m
    # unknowns x = [Zr, Zs, F] in the frame of the contact normal (e^{i alpha} = 1):
    # D_r Zr + F = 0 ; D_s Zs - F = 0 ; Zr - Zs = C
    a = np.array([[dr, 0, 1], [0, ds, -1], [1, -1, 0]], dtype=complex)
    zr, zs, f = np.linalg.solve(a, np.array([0, 0, c], dtype=complex))
    fr = full_rub(rig, whirl_hz)
    assert float(fr.rotor_runout_m) == pytest.approx(abs(zr), rel=1e-7)
    assert float(fr.stator_runout_m) == pytest.approx(abs(zs), rel=1e-7)
    assert float(fr.normal_force_n) == pytest.approx(f.real, rel=1e-7, abs=1e-9 * abs(f))
    assert float(fr.tangential_force_n) == pytest.approx(f.imag, rel=1e-7, abs=1e-9 * abs(f))
    # tau: the normal leads the rotor by tau -> rotor at -tau in the contact frame
    assert np.exp(1j * float(fr.tau_rad)) == pytest.approx(abs(zr) / zr, rel=1e-7)
    assert np.exp(1j * float(fr.gamma_rad)) == pytest.approx((zs / zr) / abs(zs / zr), rel=1e-7)
    if f.real != 0:
        assert float(fr.friction_ratio) == pytest.approx(f.imag / f.real, rel=1e-6)
    assert bool(fr.admissible) == (f.real > 0)


def _eq11_residual(x: np.ndarray, dr: complex, ds: complex, c: float, u: complex) -> list[float]:
    r_r, tau, n, t, zs_re, zs_im = x
    e = np.exp(1j * tau)
    zs = zs_re + 1j * zs_im
    f = (n + 1j * t) * e
    r1 = dr * r_r + f - u          # Eq. 11, rotor
    r2 = ds * zs - f               # Eq. 11, stator
    r3 = r_r - zs - c * e          # Eq. 6
    scale = abs(dr) * c
    return [r1.real / scale, r1.imag / scale, r2.real / scale, r2.imag / scale,
            r3.real / c, r3.imag / c]


@SETTINGS
@given(rigs(), st.floats(0.5, 30.0), whirls, st.floats(0.0, 2 * np.pi))
def test_eccentric_rub_solves_eq11(rig: Rig, speed_hz: float, whirl_hz: float,
                                   delta: float) -> None:
    sol = eccentric_rub(rig, speed_hz, whirl_hz, delta)
    d = dynamic_stiffness(rig, whirl_hz)
    dr, ds = complex(d.rotor), complex(d.stator)
    u = rig.rotor_mass_kg * rig.eccentricity_m * (TWO_PI * speed_hz) ** 2 * np.exp(1j * delta)
    if not bool(sol.exists):
        assert np.isnan(sol.normal_force_n) and np.isnan(sol.rotor_runout_m)
        return
    zs = float(sol.stator_runout_m) * np.exp(1j * float(sol.gamma_rad))
    x = np.array([float(sol.rotor_runout_m), float(sol.tau_rad), float(sol.normal_force_n),
                  float(sol.tangential_force_n), zs.real, zs.imag])
    # the closed form is a root ...
    assert np.max(np.abs(_eq11_residual(x, dr, ds, rig.clearance_m, u))) < 1e-9
    # ... and Newton from a perturbed start returns to it (same branch)
    start = x * (1 + 0.01 * np.array([1, 0, -1, 1, -1, 1]))
    root, info, ier, _ = fsolve(_eq11_residual, start, args=(dr, ds, rig.clearance_m, u),
                                full_output=True, xtol=1e-13)
    if ier == 1:
        assert root[0] == pytest.approx(x[0], rel=1e-7)
        assert root[2] == pytest.approx(x[2], rel=1e-6, abs=1e-9 * abs(x[2]) + 1e-12)


@SETTINGS
@given(rigs(), st.floats(0.05, 3.0), st.floats(0.0, 2 * np.pi))
def test_eccentric_tends_to_e0(rig: Rig, whirl_ratio: float, delta: float) -> None:
    # vanishing eccentricity gives the e = 0 solution (the arcsin branch that tends to it).
    # From Eq. 12 the runout moves by at most U / |D_rs| (+ O(U^2)) and tau by at most
    # U / (C |D_s|), which bounds the change of N + iT = D_s (r_r e^{-i tau} - C).
    w = whirl_ratio * rig.rotor_natural_frequency_hz
    e, speed = 1e-10, 10.0
    sol = eccentric_rub(rig, speed, w, delta, eccentricity_m=e)
    fr = full_rub(rig, w)
    d = dynamic_stiffness(rig, w)
    u = rig.rotor_mass_kg * e * (TWO_PI * speed) ** 2
    assert bool(sol.exists)
    dr_bound = 1.01 * u / abs(complex(d.combined))
    dtau_bound = 1.01 * u / (rig.clearance_m * abs(complex(d.stator)))
    r0 = float(fr.rotor_runout_m)
    assert abs(float(sol.rotor_runout_m) - r0) <= dr_bound + 1e-12 * r0
    df_bound = abs(complex(d.stator)) * (dr_bound + r0 * dtau_bound) + 1e-9 * abs(
        float(fr.normal_force_n))
    assert abs(float(sol.normal_force_n) - float(fr.normal_force_n)) <= df_bound


@SETTINGS
@given(rigs(), whirls)
def test_steady_state_is_equilibrium_of_dynamic_model(rig: Rig, whirl_hz: float) -> None:
    # the closed form is a fixed point of the time-domain contact model (sliding at mu);
    # a state with N = 0 needs mu = inf, which the sliding model cannot hold: skipped
    fr = full_rub(rig, whirl_hz)
    assume(abs(float(fr.normal_force_n)) > 1e-6 * abs(float(fr.tangential_force_n)))
    x = np.array([float(fr.rotor_runout_m), 0, float(fr.tau_rad), 0, 0, 0])
    dx, n = sliding_rhs(rig, x, whirl_hz, float(fr.friction_ratio))
    w = TWO_PI * abs(whirl_hz)
    assert np.max(np.abs(dx[3:5])) < 1e-8 * rig.clearance_m * max(w, 1.0) ** 2
    assert abs(dx[5]) < 1e-8 * max(w, 1.0) ** 2
    assert n == pytest.approx(float(fr.normal_force_n), rel=1e-6, abs=1e-9)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rigs(), st.floats(2.0, 60.0))
def test_synchronous_solutions_solve_eq11(rig: Rig, speed_hz: float) -> None:
    s = synchronous_full_rub(rig, speed_hz, check_stability=False)
    d = dynamic_stiffness(rig, speed_hz)
    mu = rig.friction_coefficient
    for k in np.flatnonzero(s.exists):
        u = (rig.rotor_mass_kg * rig.eccentricity_m * (TWO_PI * speed_hz) ** 2
             * np.exp(1j * s.delta_rad[k]))
        zs = s.stator_runout_m[k] * np.exp(1j * s.gamma_rad[k])
        x = np.array([s.rotor_runout_m[k], s.tau_rad[k], s.normal_force_n[k],
                      s.tangential_force_n[k], zs.real, zs.imag])
        assert s.tangential_force_n[k] == pytest.approx(mu * s.normal_force_n[k])
        res = _eq11_residual(x, complex(d.rotor), complex(d.stator), rig.clearance_m, u)
        assert np.max(np.abs(res)) < 1e-8

"""Stability of the steady full-rub solutions (a solution can exist and still be unstable).

Sliding states (backward slipping / dry whip, forward synchronous whirl) are linearised in the
frame whirling with them. The model is the paper's (rigid contact ``|Z_r - Z_s| = C``) with
Coulomb sliding ``T = mu N`` at constant ``mu`` (the sign of the slip does not change near a
state with ``V_rel != 0``). Coordinates: the rotor ``z = Z_r e^{-iwt}`` and the contact angle
``theta = alpha - w t``; the normal force is the constraint reaction. Eigenvalues of the 6x6
Jacobian decide (after dropping the neutral mode of the rotational symmetry when there is no
unbalance).

Rolling (stick) states have ``alpha' = -a Omega / C`` imposed, so the rotor obeys the linear
coupled system ``D_rs``; they are stable when rotor plus stator damping is positive and the
contact holds: ``N > 0`` and ``|T / N| <= mu``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rubexp.rig import Rig
from rubexp.theory.stiffness import TWO_PI

__all__ = [
    "Stability",
    "sliding_rhs",
    "sliding_stability",
    "full_rub_stability",
    "rolling_stability",
]


@dataclass(frozen=True, eq=False)
class Stability:
    """Linear stability of one or more steady solutions.

    Attributes
    ----------
    stable : bool ndarray
        All growth rates negative.
    growth_rate_per_s : ndarray
        Largest real part of the eigenvalues (1/s); > 0 unstable.
    eigenvalues_per_s : complex ndarray, shape (..., 6)
        Eigenvalues of the linearisation (NaN where no solution was given).
    """

    stable: np.ndarray
    growth_rate_per_s: np.ndarray
    eigenvalues_per_s: np.ndarray


def sliding_rhs(rig: Rig, state: np.ndarray, whirl_hz: float, friction_ratio: float,
                unbalance_n: complex = 0j) -> tuple[np.ndarray, float]:
    """Right-hand side of the sliding full-contact model in the whirling frame.

    Parameters
    ----------
    rig : Rig
    state : ndarray, shape (6,)
        ``[Re z, Im z, theta, Re z', Im z', theta']`` (m, rad, m/s, rad/s).
    whirl_hz : float
        Speed of the frame (signed Hz).
    friction_ratio : float
        ``mu``, the constant ratio ``T / N`` while sliding.
    unbalance_n : complex
        Unbalance force ``U e^{i delta}`` in the whirling frame (synchronous whirl only).

    Returns
    -------
    (dstate, normal_force_n)
    """
    w = TWO_PI * whirl_hz
    mr, ms = rig.rotor_mass_kg, rig.stator_mass_kg
    cr, cs = rig.rotor_damping_ns_m, rig.stator_damping_ns_m
    kr, ks = rig.rotor_stiffness_n_m, rig.stator_stiffness_n_m
    c, mu = rig.clearance_m, friction_ratio
    z = state[0] + 1j * state[1]
    zd = state[3] + 1j * state[4]
    th, thd = state[2], state[5]
    e_a = np.exp(1j * th)
    zr_d = zd + 1j * w * z
    ad = w + thd
    zs = z - c * e_a
    zs_d = zr_d - 1j * c * ad * e_a
    r1 = unbalance_n - (ms * c * ad**2 * e_a + cr * zr_d + kr * z + cs * zs_d + ks * zs)
    g0 = ms * c * ad**2 + np.conj(e_a) * (cs * zs_d + ks * zs)
    # unknowns u = [Re A, Im A, alpha''], A = Z_r''
    cols = []
    for a_, add in ((1.0, 0.0), (1j, 0.0), (0.0, 1.0)):
        eq1 = (mr + ms) * a_ - 1j * ms * c * e_a * add
        gg = ms * np.conj(e_a) * a_ - 1j * ms * c * add
        cols.append([eq1.real, eq1.imag, gg.imag - mu * gg.real])
    mat = np.array(cols).T
    rhs = np.array([r1.real, r1.imag, -(g0.imag - mu * g0.real)])
    u = np.linalg.solve(mat, rhs)
    acc = u[0] + 1j * u[1]
    zdd = acc - 2j * w * zd + w**2 * z
    g = ms * np.conj(e_a) * acc - 1j * ms * c * u[2] + g0
    return np.array([zd.real, zd.imag, thd, zdd.real, zdd.imag, u[2]]), float(g.real)


def _jacobian(rig: Rig, x0: np.ndarray, whirl_hz: float, mu: float, u: complex) -> np.ndarray:
    w = max(abs(TWO_PI * whirl_hz), rig.rotor_omega_rad_s)
    scale = np.array([rig.clearance_m] * 2 + [1.0] + [rig.clearance_m * w] * 2 + [w])
    jac = np.empty((6, 6))
    for k in range(6):
        h = 1e-6 * scale[k]
        dx = np.zeros(6)
        dx[k] = h
        fp = sliding_rhs(rig, x0 + dx, whirl_hz, mu, u)[0]
        fm = sliding_rhs(rig, x0 - dx, whirl_hz, mu, u)[0]
        jac[:, k] = (fp - fm) / (2 * h)
    return jac


def sliding_stability(rig: Rig, whirl_hz: float, rotor_runout_m: float, tau_rad: float,
                      friction_ratio: float, unbalance_n: complex = 0j) -> Stability:
    """Stability of one sliding steady state (``z = r_r``, ``theta = tau`` in its frame)."""
    x0 = np.array([rotor_runout_m, 0.0, tau_rad, 0.0, 0.0, 0.0])
    lam = np.linalg.eigvals(_jacobian(rig, x0, whirl_hz, friction_ratio, unbalance_n))
    lam = lam[np.argsort(np.abs(lam))]
    size = max(float(np.max(np.abs(lam))), 1.0)
    active = lam[1:] if unbalance_n == 0 else lam  # drop the neutral rotation mode
    growth = float(np.max(active.real))
    return Stability(np.asarray(growth < -1e-9 * size), np.asarray(growth), lam)


def full_rub_stability(rig: Rig, whirl_hz: np.ndarray | float) -> Stability:
    """Stability of the e = 0 steady sliding full rub at each whirl speed.

    The state is held by sliding with ``mu`` equal to its own required friction ratio (the dry
    whip state when that equals the Coulomb coefficient). Inadmissible (``N <= 0``) or
    non-finite states are reported unstable with NaN eigenvalues.
    """
    from rubexp.theory.steady import full_rub

    fr = full_rub(rig, whirl_hz)
    shape = fr.whirl_hz.shape
    stable = np.zeros(shape, dtype=bool)
    growth = np.full(shape, np.nan)
    lam = np.full(shape + (6,), np.nan, dtype=complex)
    for idx in np.ndindex(shape):
        ok = fr.admissible[idx] and np.isfinite(fr.rotor_runout_m[idx]) and np.isfinite(
            fr.friction_ratio[idx])
        if not ok:
            continue
        s = sliding_stability(rig, float(fr.whirl_hz[idx]), float(fr.rotor_runout_m[idx]),
                              float(fr.tau_rad[idx]), float(fr.friction_ratio[idx]))
        stable[idx], growth[idx], lam[idx] = s.stable, s.growth_rate_per_s, s.eigenvalues_per_s
    return Stability(stable, growth, lam)


def rolling_stability(rig: Rig, speed_hz: np.ndarray | float,
                      friction_coefficient: float | None = None) -> np.ndarray:
    """Whether steady backward rolling at ``speed_hz`` is stable (e = 0), bool array.

    Stable when ``C_r + C_s > 0`` (the coupled linear system decays), ``N > 0`` and the
    friction ratio it needs stays within the Coulomb coefficient (Black's friction limit).
    """
    from rubexp.theory.steady import full_rub, resolve_friction, rolling_whirl_hz

    mu = resolve_friction(rig, friction_coefficient)
    fr = full_rub(rig, rolling_whirl_hz(rig, speed_hz))
    damped = rig.rotor_damping_ns_m + rig.stator_damping_ns_m > 0
    return np.asarray(damped & fr.admissible & (np.abs(fr.friction_ratio) <= mu))

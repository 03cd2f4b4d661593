"""Forward synchronous full rub with eccentricity (paper Sec. 5, last paragraph).

The whirl equals the rotor speed, the contact slides with ``T = mu N`` (``mu`` the Coulomb
coefficient, ``V_rel = (a + C) Omega > 0``), and the unknown is the phase ``delta`` of the
unbalance. From Eq. 11 with Eq. 6, ``r_r e^{-i tau} = C + N (1 + i mu) / D_s`` and

    |C D_r + N (1 + i mu) D_rs / D_s| = U = M_r e Omega^2,

a quadratic in ``N``: up to two solutions, each with its own phase and stability.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rubexp.rig import Rig
from rubexp.theory.jeffcott import resolve_eccentricity
from rubexp.theory.stability import sliding_stability
from rubexp.theory.steady import resolve_friction
from rubexp.theory.stiffness import TWO_PI, dynamic_stiffness

__all__ = ["SynchronousRub", "synchronous_full_rub"]


@dataclass(frozen=True, eq=False)
class SynchronousRub:
    """Forward synchronous full rub; every field has a trailing axis of 2 (the two roots).

    Attributes
    ----------
    speed_hz : ndarray
        Rotor speed (= whirl speed), without the trailing axis.
    normal_force_n, tangential_force_n : ndarray
    rotor_runout_m, stator_runout_m : ndarray
    tau_rad, gamma_rad : ndarray
        Contact-normal and stator phases against the rotor displacement.
    delta_rad : ndarray
        Phase of the unbalance force ahead of the rotor displacement.
    exists : bool ndarray
        A real root with ``N > 0`` (else the fields are NaN).
    stable : bool ndarray
        The solution exists and its linearisation is stable.
    growth_rate_per_s : ndarray
        Largest real part of its eigenvalues (NaN where it does not exist).
    """

    speed_hz: np.ndarray
    normal_force_n: np.ndarray
    tangential_force_n: np.ndarray
    rotor_runout_m: np.ndarray
    stator_runout_m: np.ndarray
    tau_rad: np.ndarray
    gamma_rad: np.ndarray
    delta_rad: np.ndarray
    exists: np.ndarray
    stable: np.ndarray
    growth_rate_per_s: np.ndarray

    @property
    def any_stable(self) -> np.ndarray:
        """A stable synchronous full rub exists at each speed."""
        return np.asarray(self.stable.any(axis=-1))


def synchronous_full_rub(rig: Rig, speed_hz: np.ndarray | float,
                         friction_coefficient: float | None = None, *,
                         eccentricity_m: float | None = None,
                         check_stability: bool = True) -> SynchronousRub:
    """Forward synchronous full rub with eccentricity at each rotor speed.

    Parameters
    ----------
    rig : Rig
    speed_hz : array_like
        Rotor speed in Hz (> 0).
    friction_coefficient : float, optional
        Coulomb coefficient; defaults to ``rig.friction_coefficient``.
    eccentricity_m : float, optional
        Defaults to ``rig.eccentricity_m``.
    check_stability : bool
        Linearise each solution (costs a few 6x6 eigenproblems per speed).

    Returns
    -------
    SynchronousRub
    """
    mu = resolve_friction(rig, friction_coefficient)
    e = resolve_eccentricity(rig, eccentricity_m)
    speed = np.asarray(speed_hz, dtype=float)
    d = dynamic_stiffness(rig, speed)
    c = rig.clearance_m
    u = rig.rotor_mass_kg * e * (TWO_PI * speed) ** 2
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        a = c * d.rotor
        b = (1 + 1j * mu) * d.combined / d.stator
        qa = np.abs(b) ** 2
        qb = 2 * (a * np.conj(b)).real
        qc = np.abs(a) ** 2 - u**2
        disc = qb**2 - 4 * qa * qc
        root = np.sqrt(np.where(disc >= 0, disc, np.nan))
        n = np.stack([(-qb + root) / (2 * qa), (-qb - root) / (2 * qa)], axis=-1)
        ds = d.stator[..., None]
        p = c + n * (1 + 1j * mu) / ds
        r_r = np.abs(p)
        tau = -np.angle(p)
        delta = tau + np.angle(a[..., None] + n * b[..., None])
        zs = r_r - c * np.exp(1j * tau)
    ok = np.isfinite(n) & (n > 0) & np.isfinite(r_r) & (r_r > 0)
    nan = np.nan

    def m(x: np.ndarray) -> np.ndarray:
        return np.where(ok, x, nan)

    stable = np.zeros(ok.shape, dtype=bool)
    growth = np.full(ok.shape, nan)
    if check_stability:
        for idx in zip(*np.nonzero(ok), strict=True):
            ue = complex(u[idx[:-1]] * np.exp(1j * delta[idx]))
            s = sliding_stability(rig, float(speed[idx[:-1]]), float(r_r[idx]),
                                  float(tau[idx]), mu, ue)
            stable[idx], growth[idx] = bool(s.stable), float(s.growth_rate_per_s)
    wrap = np.angle(np.exp(1j * delta))
    return SynchronousRub(speed, m(n), m(mu * n), m(r_r), m(np.abs(zs)),
                          m(np.angle(np.exp(1j * tau))), m(np.angle(zs)), m(wrap), ok, stable,
                          growth)

"""Full annular rub with rotor eccentricity (paper Eq. 11-12).

For a phase shift ``delta`` of the unbalance force ``U = M_r e Omega^2`` against the whirl::

    D_rs r_r = U e^{i delta} + C D_s e^{i tau}              (r_r real, > 0)
    sin(tau + beta_s - beta_rs) = -U sin(delta - beta_rs) / (C |D_s|)
    r_r = [U cos(delta - beta_rs) + C |D_s| cos(tau + beta_s - beta_rs)] / |D_rs|
    N + i T = D_s (r_r e^{-i tau} - C)
    r_s e^{i gamma} = r_r - C e^{i tau}

The arcsin branch is the one that tends to the e = 0 solution. Where the arcsin argument leaves
[-1, 1] (or ``r_r <= 0``) there is no real full-rub solution at that phase: the fields are NaN
and ``exists`` is False; nothing is raised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from rubexp._validate import check_number
from rubexp.rig import Rig
from rubexp.theory.jeffcott import resolve_eccentricity
from rubexp.theory.steady import rolling_whirl_hz
from rubexp.theory.stiffness import TWO_PI, crossing_frequencies, dynamic_stiffness

__all__ = [
    "EccentricRub",
    "EccentricBand",
    "eccentric_rub",
    "eccentric_band",
    "runout_band",
    "normal_force_band",
    "omega_slip_hz",
]


@dataclass(frozen=True, eq=False)
class EccentricRub:
    """Full annular rub with eccentricity at given speed, whirl and unbalance phase.

    Attributes
    ----------
    rotor_runout_m, stator_runout_m : ndarray
    normal_force_n, tangential_force_n : ndarray
        On the stator (``T > 0`` in the spin direction).
    friction_ratio : ndarray
        ``T / N``.
    tau_rad, gamma_rad : ndarray
        Contact-normal and stator phases against the rotor displacement.
    exists : bool ndarray
        A real solution exists (else the other fields are NaN).
    admissible : bool ndarray
        ``exists`` and ``N > 0``.
    """

    rotor_runout_m: np.ndarray
    stator_runout_m: np.ndarray
    normal_force_n: np.ndarray
    tangential_force_n: np.ndarray
    friction_ratio: np.ndarray
    tau_rad: np.ndarray
    gamma_rad: np.ndarray
    exists: np.ndarray
    admissible: np.ndarray


def eccentric_rub(rig: Rig, speed_hz: np.ndarray | float, whirl_hz: np.ndarray | float,
                  delta_rad: np.ndarray | float, *,
                  eccentricity_m: float | None = None) -> EccentricRub:
    """Full annular rub with eccentricity (Eq. 11-12), broadcast over the three inputs.

    Parameters
    ----------
    rig : Rig
    speed_hz : array_like
        Rotor speed ``Omega`` in Hz (sets ``U = M_r e Omega^2``).
    whirl_hz : array_like
        Signed whirl speed in Hz.
    delta_rad : array_like
        Phase of the unbalance force against the rotor displacement.
    eccentricity_m : float, optional
        Defaults to ``rig.eccentricity_m``.

    Returns
    -------
    EccentricRub
    """
    e = resolve_eccentricity(rig, eccentricity_m)
    speed, whirl, delta = np.broadcast_arrays(np.asarray(speed_hz, dtype=float),
                                              np.asarray(whirl_hz, dtype=float),
                                              np.asarray(delta_rad, dtype=float))
    d = dynamic_stiffness(rig, whirl)
    c = rig.clearance_m
    u = rig.rotor_mass_kg * e * (TWO_PI * speed) ** 2
    b_s, b_rs = np.angle(d.stator), np.angle(d.combined)
    cds = c * np.abs(d.stator)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        s = -u * np.sin(delta - b_rs) / cds
        s = np.where(u * np.sin(delta - b_rs) == 0, 0.0, s)  # 0/0 at U = 0 or on the line
        ok = np.isfinite(s) & (np.abs(s) <= 1.0)
        phi = np.arcsin(np.where(ok, s, 0.0))
        tau = phi - b_s + b_rs
        r_r = (u * np.cos(delta - b_rs) + cds * np.cos(phi)) / np.abs(d.combined)
        ok &= np.isfinite(r_r) & (r_r > 0)
        zrel = r_r * np.exp(-1j * tau) - c
        f = d.stator * zrel
        zs = r_r - c * np.exp(1j * tau)
        normal, tangential = f.real, f.imag
        mu = tangential / normal
    nan = np.nan

    def m(x: np.ndarray) -> np.ndarray:
        return np.where(ok, x, nan)

    normal_m = m(normal)
    return EccentricRub(m(r_r), m(np.abs(zs)), normal_m, m(tangential), m(mu),
                        m(np.angle(np.exp(1j * tau))), m(np.angle(zs)), ok,
                        ok & (np.where(ok, normal, -1.0) > 0))


@dataclass(frozen=True, eq=False)
class EccentricBand:
    """Bands over the unbalance phase ``delta`` at each rotor speed.

    Attributes
    ----------
    speed_hz, whirl_hz : ndarray
    rotor_runout_min_m, rotor_runout_max_m : ndarray
        Over the phases that have a solution (NaN where none has).
    normal_force_min_n, normal_force_max_n : ndarray
        Likewise.
    all_phases_exist : bool ndarray
        Every phase has a real solution (else full rub is broken at some phase).
    """

    speed_hz: np.ndarray
    whirl_hz: np.ndarray
    rotor_runout_min_m: np.ndarray
    rotor_runout_max_m: np.ndarray
    normal_force_min_n: np.ndarray
    normal_force_max_n: np.ndarray
    all_phases_exist: np.ndarray


def eccentric_band(rig: Rig, speed_hz: np.ndarray | float,
                   whirl_hz: np.ndarray | float | None = None, n_delta: int = 360, *,
                   eccentricity_m: float | None = None) -> EccentricBand:
    """Runout and normal-force bands over ``delta`` in [0, 2 pi) (paper Figs. 7-8).

    ``whirl_hz`` defaults to backward rolling, ``-a Omega / C``.
    """
    check_number(n_delta, "n_delta", integer=True, minimum=4)
    speed = np.atleast_1d(np.asarray(speed_hz, dtype=float))
    whirl = rolling_whirl_hz(rig, speed) if whirl_hz is None else np.broadcast_to(
        np.asarray(whirl_hz, dtype=float), speed.shape)
    delta = np.linspace(0.0, 2 * np.pi, int(n_delta), endpoint=False)
    sol = eccentric_rub(rig, speed[..., None], whirl[..., None], delta,
                        eccentricity_m=eccentricity_m)
    anyx = np.asarray(sol.exists.any(axis=-1))

    def red(fn: str, x: np.ndarray) -> np.ndarray:
        safe = np.where(anyx[..., None], x, 0.0)
        out = getattr(np, fn)(safe, axis=-1)
        return np.where(anyx, out, np.nan)

    return EccentricBand(
        speed, np.asarray(whirl, dtype=float),
        red("nanmin", sol.rotor_runout_m), red("nanmax", sol.rotor_runout_m),
        red("nanmin", sol.normal_force_n), red("nanmax", sol.normal_force_n),
        np.asarray(sol.exists.all(axis=-1)),
    )


def runout_band(rig: Rig, speed_hz: np.ndarray | float,
                whirl_hz: np.ndarray | float | None = None, n_delta: int = 360, *,
                eccentricity_m: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Rotor runout band ``(min_m, max_m)`` over ``delta`` (whirl defaults to rolling)."""
    b = eccentric_band(rig, speed_hz, whirl_hz, n_delta, eccentricity_m=eccentricity_m)
    return b.rotor_runout_min_m, b.rotor_runout_max_m


def normal_force_band(rig: Rig, speed_hz: np.ndarray | float,
                      whirl_hz: np.ndarray | float | None = None, n_delta: int = 360, *,
                      eccentricity_m: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Normal force band ``(min_n, max_n)`` over ``delta`` (whirl defaults to rolling)."""
    b = eccentric_band(rig, speed_hz, whirl_hz, n_delta, eccentricity_m=eccentricity_m)
    return b.normal_force_min_n, b.normal_force_max_n


def _slip_margin(rig: Rig, speed_hz: float, whirl_hz: float, e: float, n_delta: int) -> float:
    """min over delta of N while slipping; -1 where some phase has no solution."""
    b = eccentric_band(rig, speed_hz, whirl_hz, n_delta, eccentricity_m=e)
    if not b.all_phases_exist[0]:
        return -1.0
    return float(b.normal_force_min_n[0])


def omega_slip_hz(rig: Rig, *, eccentricity_m: float | None = None,
                  whirl_hz: float | None = None, max_speed_hz: float | None = None,
                  n_delta: int = 1440) -> float | None:
    """Rotor speed where eccentricity breaks backward slipping (paper's ``Omega_slip``).

    Slipping with the whirl locked at ``w`` (``-w_rs+`` unless ``whirl_hz`` is given) is
    kinematically possible from ``Omega_start = C |w| / a`` (``V_rel >= 0``) up. It holds
    while every phase ``delta`` of the unbalance has a real solution of Eq. 11-12 with
    ``N > 0``; ``Omega_slip`` is the lowest speed from ``Omega_start`` up at which the
    minimum over ``delta`` of ``N`` reaches 0 (or some phase loses its solution), so
    backward slipping at ``w`` exists on ``[Omega_start, Omega_slip)``.

    Returns
    -------
    float or None
        ``Omega_slip`` in Hz. ``Omega_start`` itself when the slipping state is already
        broken there (the interval is empty: no backward slipping at ``w``). None when it holds
        up to ``max_speed_hz`` (default 20 x the whirl speed).

    Notes
    -----
    As damping vanishes, ``Omega_slip`` falls continuously to ``Omega_start`` and stays
    there. At ``w = -w_rs+`` the real part of ``D_rs`` is zero, so ``|D_rs| = C_rs |w|`` and
    the runout of Eq. 11, hence the ``N`` band over ``delta``, grows as ``1 / C_rs``, while
    ``N`` without eccentricity, ``N_0 = C A (C_s - C_r) / (C_r + C_s)`` with
    ``A = M_r w_rs+^2 - K_r``, depends on the damping ratio only. To first order in damping
    the band reaches ``N = 0`` at ``U = M_r e Omega^2 = C w_rs+ |C_s - C_r|``, so
    ``Omega_slip ~ sqrt(C w_rs+ |C_s - C_r| / (M_r e)) / 2 pi`` shrinks as the square root of
    the damping (10.5 Hz for case 1, where the exact value is 10.40 Hz; the law is exact to
    second order in the damping) until it meets ``Omega_start`` (case 1 at about 0.35 x its
    damping): below, slipping is broken where it would begin. Without damping ``D_rs = 0``
    there and Eq. 11 has no solution, which is the same limit, ``Omega_start``. That holds for
    ``e = 0`` too, the one discontinuity: with a damping that admits the state (``N_0 > 0``)
    nothing breaks slipping without eccentricity (None).
    """
    e = resolve_eccentricity(rig, eccentricity_m)
    w = -crossing_frequencies(rig)[0] if whirl_hz is None else float(whirl_hz)
    start = rig.clearance_m * abs(w) / rig.contact_radius_m  # slipping needs a Omega >= C|w|
    top = max(20.0 * abs(w), 2 * start) if max_speed_hz is None else float(max_speed_hz)
    if _slip_margin(rig, start, w, e, n_delta) <= 0:
        return start  # broken (or no admissible state) where slipping would begin
    grid = np.linspace(start, top, 401)[1:]
    b = eccentric_band(rig, grid, np.full(grid.shape, w), 181, eccentricity_m=e)
    bad = ~b.all_phases_exist | ~(b.normal_force_min_n > 0)
    if not bad.any():
        return None
    k = int(np.argmax(bad))
    lo = grid[k - 1] if k > 0 else start
    hi = grid[k]
    # refine on the coarse bracket with the fine phase grid (widen if the grids disagree)
    while _slip_margin(rig, lo, w, e, n_delta) <= 0 and lo > start:
        lo = max(start, lo - (hi - lo))
    if _slip_margin(rig, lo, w, e, n_delta) <= 0:
        return start
    while _slip_margin(rig, hi, w, e, n_delta) > 0 and hi < 4 * top:
        hi += hi - lo
    if _slip_margin(rig, hi, w, e, n_delta) > 0:
        return None
    return float(brentq(lambda s: _slip_margin(rig, s, w, e, n_delta), lo, hi, xtol=1e-6))

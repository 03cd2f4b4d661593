"""Steady full annular rub without eccentricity (paper Eq. 4-7), for signed whirl speeds.

With ``Z_r = r_r e^{iwt}`` and the contact angle ``alpha = w t + tau``::

    N (1 + i mu) = -C D_r D_s / D_rs
    r_r = C |D_s| / |D_rs|,   r_s = C |D_r| / |D_rs|,   tau = -arg(D_s / D_rs)
    gamma = arg(-D_r / D_s)   (stator phase against the rotor)

``N`` is even in the whirl speed and ``T = mu N`` odd. Infinite values (an undamped resonance)
are reported as signed ``inf``, never NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as P

from rubexp._validate import RubexpError, check_number
from rubexp.rig import Rig
from rubexp.theory._poly import Band, positive_bands, real_positive_roots
from rubexp.theory.stiffness import (
    TWO_PI,
    crossing_frequencies,
    dynamic_stiffness,
    stiffness_polynomials,
)

__all__ = [
    "FullRub",
    "full_rub",
    "normal_force_bands_hz",
    "rolling_whirl_hz",
    "slipping_whirl_friction_hz",
    "dry_whip_whirl_hz",
    "slipping_whirl_polynomial",
    "force_polynomial",
    "friction_limit_polynomial",
    "resolve_friction",
]


@dataclass(frozen=True, eq=False)
class FullRub:
    """Steady full annular rub at each whirl speed (no eccentricity).

    Attributes
    ----------
    whirl_hz : ndarray
        Signed whirl speed.
    normal_force_n, tangential_force_n : ndarray
        ``N`` and ``T`` on the stator (``T > 0`` in the spin direction).
    friction_ratio : ndarray
        ``mu = T / N`` needed to hold this whirl (``tan(beta_r + beta_s - beta_rs)``).
    rotor_runout_m, stator_runout_m : ndarray
        Orbit radii of rotor and stator centres.
    tau_rad : ndarray
        Phase of the contact normal ahead of the rotor displacement.
    gamma_rad : ndarray
        Phase of the stator displacement against the rotor's, in (-pi, pi].
    admissible : bool ndarray
        ``N > 0``.
    """

    whirl_hz: np.ndarray
    normal_force_n: np.ndarray
    tangential_force_n: np.ndarray
    friction_ratio: np.ndarray
    rotor_runout_m: np.ndarray
    stator_runout_m: np.ndarray
    tau_rad: np.ndarray
    gamma_rad: np.ndarray
    admissible: np.ndarray


def _signed_inf(x: np.ndarray) -> np.ndarray:
    return np.where(x > 0, np.inf, np.where(x < 0, -np.inf, 0.0))


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """``num / den`` for real arrays with ``x / 0 = sign(x) inf`` and ``0 / 0 = 0``."""
    safe = np.where(den == 0, 1.0, den)
    return np.where(den == 0, _signed_inf(num), num / safe)


def full_rub(rig: Rig, whirl_hz: np.ndarray | float) -> FullRub:
    """Steady full annular rub at the given signed whirl speeds (paper Eq. 4-7, e = 0).

    Parameters
    ----------
    rig : Rig
    whirl_hz : array_like
        Signed whirl speed in Hz (negative = backward).

    Returns
    -------
    FullRub
        All fields broadcast to the shape of ``whirl_hz``.
    """
    d = dynamic_stiffness(rig, whirl_hz)
    c = rig.clearance_m
    dr, ds, drs = d.rotor, d.stator, d.combined
    zero = drs == 0                                     # an undamped resonance, exactly
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        # N + iT = -C D_r D_s / D_rs by complex division (scaled: no underflow of |D_rs|^2
        # for a vanishing damping); at D_rs = 0 the signs of -C D_r D_s conj(D_rs) / 0
        f = -c * (dr * ds) / np.where(zero, 1.0, drs)
        q = -c * (dr * ds) * np.conj(drs)
        normal = np.where(zero, _ratio(q.real, np.zeros(q.shape)), f.real)
        tangential = np.where(zero, _ratio(q.imag, np.zeros(q.shape)), f.imag)
        mu = f.imag / f.real                            # = T / N where |D_rs| > 0
        bad = zero | ~np.isfinite(mu)
        if np.any(bad):
            # N = 0 or an undamped resonance: mu = tan(arg(N + iT)) from the phases
            theta = np.angle(-dr) + np.angle(ds) - np.angle(drs)
            mu = np.where(bad, np.tan(theta), mu)
        abs_rs = np.abs(drs)
        r_r = _ratio(c * np.abs(ds), abs_rs)
        r_s = _ratio(c * np.abs(dr), abs_rs)
    tau = np.angle(drs * np.conj(ds))
    gamma = np.angle(-dr * np.conj(ds))
    return FullRub(d.whirl_hz, normal, tangential, mu, r_r, r_s, tau, gamma, normal > 0)


def force_polynomial(rig: Rig) -> np.ndarray:
    """Complex polynomial in ``w`` (rad/s) of ``P = D_r D_s conj(D_rs)``.

    ``N + iT = -C P / |D_rs|^2``, so ``N > 0`` exactly where ``-Re P > 0``.
    """
    dr, ds, drs = stiffness_polynomials(rig)
    return P.polymul(P.polymul(dr, ds), np.conj(drs))


def friction_limit_polynomial(rig: Rig, friction_coefficient: float) -> np.ndarray:
    """Real polynomial ``mu^2 (Re P)^2 - (Im P)^2`` in ``w`` (>= 0 where ``|T/N| <= mu``)."""
    p = force_polynomial(rig)
    re, im = p.real, p.imag
    return P.polysub(friction_coefficient**2 * P.polymul(re, re), P.polymul(im, im))


def normal_force_bands_hz(rig: Rig, *, signed: bool = False) -> list[Band]:
    """Whirl-speed bands (Hz) where the steady full rub has ``N > 0`` (e = 0).

    ``N`` is even in the whirl speed, so by default the bands are given for ``|w|``; with
    ``signed=True`` the mirrored backward bands are included (their ``low`` is ``-inf`` when
    unbounded and ``high`` None stays for the unbounded forward band).

    Returns
    -------
    list of (low_hz, high_hz or None)
    """
    p = force_polynomial(rig)
    bands = [(lo / TWO_PI, None if hi is None else hi / TWO_PI)
             for lo, hi in positive_bands([-p.real])]
    if not signed:
        return bands
    back: list[Band] = [(-math.inf if hi is None else -hi, -lo) for lo, hi in reversed(bands)]
    return back + bands


def rolling_whirl_hz(rig: Rig, speed_hz: np.ndarray | float) -> np.ndarray:
    """Backward rolling whirl ``w = -a Omega / C`` (signed Hz) at rotor speed ``speed_hz``."""
    return -rig.contact_radius_m * np.asarray(speed_hz, dtype=float) / rig.clearance_m


def resolve_friction(rig: Rig, friction_coefficient: float | None) -> float:
    """The friction coefficient to use: the argument, else the rig's; an error when neither."""
    if friction_coefficient is None:
        friction_coefficient = rig.friction_coefficient
    if friction_coefficient is None:
        raise RubexpError("no friction coefficient given and the rig has none",
                          source=rig.source, field="friction_coefficient",
                          expected="friction_coefficient= or [contact] friction_coefficient")
    return check_number(friction_coefficient, "friction_coefficient", nonnegative=True)


def slipping_whirl_polynomial(rig: Rig, friction_coefficient: float) -> np.ndarray:
    """Real polynomial ``s(x) = Im P(x) + mu Re P(x)`` in ``x = -w`` (rad/s, ascending).

    With ``N + iT = -C P / |D_rs|^2``, ``Re P`` even and ``Im P`` odd in ``w``, the steady full
    rub at the backward whirl ``w = -x`` has ``T / N - mu = s(x) / |Re P(x)|`` where
    ``N > 0`` (``Re P(x) < 0``): its roots are where the needed ``T / N`` equals ``+mu``.
    Unlike ``mu^2 (Re P)^2 - (Im P)^2`` it is not squared, so its roots stay simple (and
    accurate) down to vanishing damping.
    """
    p = force_polynomial(rig)
    return P.polyadd(p.imag, friction_coefficient * p.real)


def slipping_whirl_friction_hz(rig: Rig, friction_coefficient: float | None = None
                               ) -> float | None:
    """The friction-limited slipping whirl (signed Hz, negative = backward).

    Beyond the paper, which locks the slipping whirl at ``-w_rs+`` by its receptance
    argument: with Coulomb friction (Black 1968, "dry whip") a whirl slipping backward over
    the stator is driven by the friction force alone, and it settles where the steady full rub
    of Eq. 4-7 needs exactly the friction available, ``T / N = mu``. It lies just inside
    ``w_rs+`` (case 1: -18.23 Hz at mu = 0.3, beside w_rs+ = 19.50 Hz).

    Parameters
    ----------
    rig : Rig
    friction_coefficient : float, optional
        The Coulomb coefficient ``mu``, e.g. a run's measured estimate; defaults to
        ``rig.friction_coefficient``.

    Returns
    -------
    float or None
        The whirl ``w < 0`` in Hz; None when no whirl qualifies (no root, or ``mu = 0``:
        nothing drives the whirl).

    Raises
    ------
    RubexpError
        When no coefficient is given and the rig has none.

    Notes
    -----
    How the root is chosen. The whirls ``w = -x`` with ``T / N = +mu`` are the positive roots
    of :func:`slipping_whirl_polynomial`. A root is the slipping whirl when

    1. ``N > 0`` there (the rotor pushes on the stator);
    2. the needed ``T / N`` rises through ``mu`` as ``|w|`` grows: a whirl a little slower
       has friction to spare, which speeds it up, and a faster one lacks friction and slows
       down, so the whirl locks at the root (at a root where ``T / N`` falls through ``mu``
       the whirl is pushed away). These roots are the upper edges of the whirl bands where
       rolling holds under Black's friction limit.

    ``+mu`` and not ``-mu``: slipping backward, the rotor surface runs ahead of rolling
    (``V_rel = a Omega + C w > 0``), so friction pushes the stator along the spin.
    When several roots qualify, the slowest (smallest ``|w|``) is returned: the top of the
    first band where rolling holds, where a run-up in backward rolling slips first, and the
    whirl :func:`~rubexp.theory.transitions` uses for slipping under the friction criterion.

    As damping vanishes the root tends to ``-w_rs+`` (``T / N`` grows without bound only
    within the coupled resonance); a rig without damping (``T = 0`` at every other whirl)
    returns that limit, ``-w_rs+``, when ``N > 0`` just below ``w_rs+``.
    """
    mu = resolve_friction(rig, friction_coefficient)
    if mu == 0:
        return None
    plus = crossing_frequencies(rig)[0]
    if rig.rotor_damping_ns_m + rig.stator_damping_ns_m == 0:
        below = float(full_rub(rig, -plus * (1 - 1e-6)).normal_force_n)
        return -plus if below > 0 else None
    poly = slipping_whirl_polynomial(rig, mu)
    x = real_positive_roots(poly)
    if x.size == 0:
        return None
    n_pos = -P.polyval(x, force_polynomial(rig).real) > 0        # N > 0
    rising = P.polyval(x, P.polyder(poly)) > 0                   # T / N rising through mu
    ok = x[n_pos & rising]
    return None if ok.size == 0 else -float(ok.min()) / TWO_PI


#: Former name of :func:`slipping_whirl_friction_hz` (kept so existing code keeps working).
dry_whip_whirl_hz = slipping_whirl_friction_hz

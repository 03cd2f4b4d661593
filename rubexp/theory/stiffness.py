"""Dynamic stiffness and receptance of rotor, stator and the coupled system (paper Sec. 3-4).

``D_j(w) = K_j - M_j w^2 + i C_j w`` for j = rotor, stator, and ``D_rs = D_r + D_s``, with the
whirl speed ``w = 2 pi whirl_hz`` signed (negative = backward whirl).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as P

from rubexp.rig import Rig
from rubexp.theory._poly import real_positive_roots

__all__ = [
    "DynamicStiffness",
    "dynamic_stiffness",
    "receptance",
    "crossing_frequencies",
    "receptance_crossings_hz",
    "stiffness_polynomials",
    "receptance_difference_polynomial",
]

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, eq=False)
class DynamicStiffness:
    """Complex dynamic stiffness (N/m) or receptance (m/N) at each whirl speed.

    Attributes
    ----------
    whirl_hz : ndarray
        Signed whirl speed.
    rotor, stator, combined : complex ndarray
        ``D_r``, ``D_s`` and ``D_rs = D_r + D_s`` (or their inverses for a receptance; the
        combined receptance is ``1 / D_rs``, the receptance of rotor and stator moving together).
    """

    whirl_hz: np.ndarray
    rotor: np.ndarray
    stator: np.ndarray
    combined: np.ndarray


def _omega(whirl_hz: np.ndarray | float) -> np.ndarray:
    return TWO_PI * np.asarray(whirl_hz, dtype=float)


def stiffness_polynomials(rig: Rig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Complex polynomials in ``w`` (rad/s, ascending) of ``D_r``, ``D_s`` and ``D_rs``."""
    dr = np.array([rig.rotor_stiffness_n_m, 1j * rig.rotor_damping_ns_m, -rig.rotor_mass_kg])
    ds = np.array([rig.stator_stiffness_n_m, 1j * rig.stator_damping_ns_m, -rig.stator_mass_kg])
    return dr, ds, dr + ds


#: A real part ``K - M w^2`` within this many ulps of ``K`` is zero to working precision:
#: at ``w = 2 pi f`` for a natural or coupled frequency ``f`` the rounding of ``K``, ``w`` and
#: ``M w^2`` leaves at most 3 ulps (measured over 20000 rigs spanning the accepted ranges).
_RESONANCE_ULPS = 8.0


def _snap(re: np.ndarray, k: float) -> np.ndarray:
    """``re`` with values indistinguishable from 0 (relative to ``k``) set to exactly 0."""
    return np.where(np.abs(re) <= _RESONANCE_ULPS * np.finfo(float).eps * k, 0.0, re)


def dynamic_stiffness(rig: Rig, whirl_hz: np.ndarray | float) -> DynamicStiffness:
    """Dynamic stiffness ``D_j = K_j - M_j w^2 + i C_j w`` of rotor, stator and both (N/m).

    A real part that is zero to working precision (the whirl at a natural frequency, or at
    ``w_rs+`` for ``D_rs``) is returned as exactly 0, so a vanishing damping gives the limit of
    the damped model (``D_rs = i C_rs w`` at ``w_rs+``), not rounding noise.

    Parameters
    ----------
    rig : Rig
    whirl_hz : array_like
        Signed whirl speed in Hz (negative = backward).

    Returns
    -------
    DynamicStiffness
    """
    w = _omega(whirl_hz)
    kr, ks = rig.rotor_stiffness_n_m, rig.stator_stiffness_n_m
    re_r = _snap(kr - rig.rotor_mass_kg * w**2, kr)
    re_s = _snap(ks - rig.stator_mass_kg * w**2, ks)
    re_rs = _snap(re_r + re_s, kr + ks)
    im_r, im_s = rig.rotor_damping_ns_m * w, rig.stator_damping_ns_m * w
    dr, ds = re_r + 1j * im_r, re_s + 1j * im_s
    return DynamicStiffness(np.asarray(whirl_hz, dtype=float), dr, ds, re_rs + 1j * (im_r + im_s))


def _inverse(d: np.ndarray) -> np.ndarray:
    # 1/0 -> inf (a resonance without damping): report an infinite real receptance, no NaN
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(d == 0, complex(np.inf, 0.0), 1.0 / np.where(d == 0, 1.0, d))
    return out


def receptance(rig: Rig, whirl_hz: np.ndarray | float) -> DynamicStiffness:
    """Receptance ``1 / D_j`` of rotor, stator and both (m/N); ``inf`` at an undamped resonance.

    Parameters
    ----------
    rig : Rig
    whirl_hz : array_like
        Signed whirl speed in Hz.

    Returns
    -------
    DynamicStiffness
        With the inverse stiffnesses in its fields.
    """
    d = dynamic_stiffness(rig, whirl_hz)
    return DynamicStiffness(d.whirl_hz, _inverse(d.rotor), _inverse(d.stator),
                            _inverse(d.combined))


def crossing_frequencies(rig: Rig) -> tuple[float, float | None]:
    """The paper's crossings of the undamped receptances ``|D_r| = |D_s|`` (Hz).

    ``w_rs+ = sqrt((K_r + K_s) / (M_r + M_s))`` (where ``D_r = -D_s``: the coupled natural
    frequency) and ``w_rs- = sqrt((K_s - K_r) / (M_s - M_r))`` (where ``D_r = D_s``), the latter
    only when that ratio is positive and finite.

    Returns
    -------
    (w_rs_plus_hz, w_rs_minus_hz or None)
    """
    kr, ks = rig.rotor_stiffness_n_m, rig.stator_stiffness_n_m
    mr, ms = rig.rotor_mass_kg, rig.stator_mass_kg
    plus = math.sqrt((kr + ks) / (mr + ms)) / TWO_PI
    dm, dk = ms - mr, ks - kr
    if dm == 0 or dk == 0 or (dk > 0) != (dm > 0):
        return plus, None
    return plus, math.sqrt(dk / dm) / TWO_PI


def receptance_difference_polynomial(rig: Rig) -> np.ndarray:
    """Real polynomial in ``w`` (rad/s) of ``|D_s|^2 - |D_r|^2`` (> 0 where contact is assured)."""
    dr, ds, _ = stiffness_polynomials(rig)
    abs2 = [P.polymul(d, np.conj(d)).real for d in (dr, ds)]
    return P.polysub(abs2[1], abs2[0])


def receptance_crossings_hz(rig: Rig) -> list[float]:
    """All whirl speeds ``|w| > 0`` (Hz) where the damped receptances cross, ``|D_r| = |D_s|``.

    With zero damping these are ``w_rs+`` and ``w_rs-`` of :func:`crossing_frequencies`.
    """
    return [float(x) / TWO_PI for x in real_positive_roots(receptance_difference_polynomial(rig))]

"""Free (no-rub) unbalance response of the rotor alone: the Jeffcott rotor.

``z = e Omega^2 / (w_n^2 - Omega^2 + i eta w_n Omega)`` (``eta = 2 zeta``): the forward 1X
vector relative to the unbalance direction. Used for stator-free runs and below contact.
"""

from __future__ import annotations

import math

import numpy as np

from rubexp._validate import RubexpError, check_number
from rubexp.rig import Rig
from rubexp.theory.stiffness import TWO_PI

__all__ = ["jeffcott_response", "free_contact_band_hz", "resolve_eccentricity"]


def resolve_eccentricity(rig: Rig, eccentricity_m: float | None) -> float:
    """The eccentricity to use: the argument, else the rig's; an error when neither is known."""
    if eccentricity_m is None:
        eccentricity_m = rig.eccentricity_m
    if eccentricity_m is None:
        raise RubexpError("no eccentricity given and the rig has none", source=rig.source,
                          field="eccentricity_m",
                          expected="eccentricity_m= or [rotor] eccentricity_mm")
    return check_number(eccentricity_m, "eccentricity_m", nonnegative=True)


def jeffcott_response(rig: Rig, speed_hz: np.ndarray | float,
                      eccentricity_m: float | None = None) -> np.ndarray:
    """Stator-free unbalance response of the rotor (complex, m) at rotor speed ``speed_hz``.

    Parameters
    ----------
    rig : Rig
    speed_hz : array_like
        Rotor spin speed in Hz (>= 0).
    eccentricity_m : float, optional
        Mass eccentricity; defaults to ``rig.eccentricity_m``.

    Returns
    -------
    complex ndarray
        ``z`` relative to the unbalance direction. At an undamped resonance the value is
        ``-i inf`` (the limit of vanishing damping), never NaN.
    """
    e = resolve_eccentricity(rig, eccentricity_m)
    omega = TWO_PI * np.asarray(speed_hz, dtype=float)
    wn = rig.rotor_omega_rad_s
    den = wn**2 - omega**2 + 1j * rig.rotor_loss_factor * wn * omega
    num = e * omega**2
    with np.errstate(divide="ignore", invalid="ignore"):
        z = num / np.where(den == 0, 1.0, den)
    inf = complex(0.0, -np.inf) if e > 0 else 0j
    return np.where(den == 0, inf, z)


def free_contact_band_hz(rig: Rig, eccentricity_m: float | None = None
                         ) -> tuple[float, float | None] | None:
    """Rotor speeds (Hz) where the free rotor's runout reaches the clearance, ``|z| >= C``.

    ``|z|^2 >= C^2`` is a quadratic in ``x = Omega^2``:
    ``(e^2 - C^2) x^2 + C^2 w_n^2 (2 - eta^2) x - C^2 w_n^4 >= 0``.

    Returns
    -------
    (low_hz, high_hz or None) or None
        None when the free rotor never touches; ``high`` None when it touches at all speeds
        above ``low`` (``e >= C``).
    """
    e = resolve_eccentricity(rig, eccentricity_m)
    c, wn, eta = rig.clearance_m, rig.rotor_omega_rad_s, rig.rotor_loss_factor
    a2, a1, a0 = e**2 - c**2, c**2 * wn**2 * (2 - eta**2), -(c**2) * wn**4
    roots = np.roots([a2, a1, a0]) if a2 != 0 else np.array([-a0 / a1])
    x = np.sort(roots.real[(np.abs(roots.imag) <= 1e-9 * np.abs(roots)) & (roots.real > 0)])
    if a2 >= 0:  # upward parabola (or line): touching above the largest root
        return (math.sqrt(x[-1]) / TWO_PI, None) if x.size else (0.0, None)
    if x.size < 2:
        return None
    return math.sqrt(x[0]) / TWO_PI, math.sqrt(x[-1]) / TWO_PI

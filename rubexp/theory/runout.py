"""Runouts and contact force of steady full annular rub at a given whirl (paper Eq. 4-7),
with the 1X that the unbalance adds in contact; the slipping branch at the friction-limited
whirl and at the paper's ``-w_rs+``.

A slipping rotor whirls at whatever whirl the friction it gets holds: Eq. 4-7 give, for each
whirl ``w``, the orbit radii ``r_r = C |D_s| / |D_rs|``, ``r_s = C |D_r| / |D_rs|``, the
relative orbit at the clearance ``C`` and the force ``N + iT = -C D_r D_s / D_rs`` on the
stator. So the runouts of slipping are those of Eq. 4-7 at the whirl it slips at: at the
friction-limited whirl (:func:`~rubexp.theory.slipping_whirl_friction_hz`, ``T / N = mu``)
for a steady slip at the full Coulomb friction, at a measured whirl for a measured window.
Near ``w_rs+`` the radii are steep in ``w`` (case 1: ``r_r`` 2.43 mm at the friction-limited
-18.23 Hz, 4.12 mm at -19.50 Hz), so the whirl decides them.

With an eccentricity the unbalance ``U = M_r e Omega^2`` drives rotor and stator together at
1X: in full rub the sum of Eq. 1-2 has no contact force, ``D_r Z_r + D_s Z_s = U``, and the
relative orbit at the clearance carries no 1X, so both carry ``Z_1X = U / D_rs(Omega)`` on top
of their whirl. The 0-peak runout of an orbit made of the two circles is the sum of their
radii. (Eq. 11-12 treat the unbalance as a force turning with the whirl at a fixed phase:
quasi-static, for a slow beat ``Omega - w``; a slipping rotor beats at ``Omega + |w|``, and
its orbit follows the superposition, not that band.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rubexp.rig import Rig
from rubexp.theory.jeffcott import resolve_eccentricity
from rubexp.theory.steady import full_rub, resolve_friction, slipping_whirl_friction_hz
from rubexp.theory.stiffness import TWO_PI, crossing_frequencies, dynamic_stiffness

__all__ = ["RubRunout", "runouts_at_whirl", "contact_1x_m", "friction_limited_slipping",
           "paper_slipping", "slipping_runout_json"]


@dataclass(frozen=True, eq=False)
class RubRunout:
    """Steady full rub at each (whirl, rotor speed): radii, force, and the 1X in contact.

    Attributes
    ----------
    whirl_hz : ndarray
        Signed whirl speed.
    speed_hz : ndarray
        Rotor speed (NaN where none was given: no 1X).
    rotor_whirl_m, stator_whirl_m : ndarray
        Whirl radii of rotor and stator (Eq. 7).
    relative_m : ndarray
        Radius of the relative orbit, the clearance ``C`` (it carries no 1X in full rub).
    normal_force_n, tangential_force_n : ndarray
        ``N`` and ``T`` on the stator (Eq. 4-6); ``T > 0`` in the spin direction.
    friction_ratio : ndarray
        ``T / N`` the whirl needs.
    x1_contact_m : ndarray
        ``|U / D_rs(Omega)|``, the 1X both carry (0 without an eccentricity or a speed).
    rotor_runout_m, stator_runout_m : ndarray
        0-peak runouts: whirl radius plus ``x1_contact_m``.
    admissible : bool ndarray
        ``N > 0``.
    """

    whirl_hz: np.ndarray
    speed_hz: np.ndarray
    rotor_whirl_m: np.ndarray
    stator_whirl_m: np.ndarray
    relative_m: np.ndarray
    normal_force_n: np.ndarray
    tangential_force_n: np.ndarray
    friction_ratio: np.ndarray
    x1_contact_m: np.ndarray
    rotor_runout_m: np.ndarray
    stator_runout_m: np.ndarray
    admissible: np.ndarray


def contact_1x_m(rig: Rig, speed_hz: np.ndarray | float, eccentricity_m: float | None = None
                 ) -> np.ndarray:
    """``|U / D_rs(Omega)|`` (m), ``U = M_r e Omega^2``: the 1X radius of rotor and stator
    carried together by the unbalance in full rub (``inf`` at an undamped ``w_rs+``).

    ``eccentricity_m`` defaults to the rig's (an error when neither is known).
    """
    e = resolve_eccentricity(rig, eccentricity_m)
    speed = np.asarray(speed_hz, dtype=float)
    u = rig.rotor_mass_kg * e * (TWO_PI * speed) ** 2
    d = np.abs(dynamic_stiffness(rig, speed).combined)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(np.where(d == 0, np.inf, u / np.where(d == 0, 1.0, d)))


def runouts_at_whirl(rig: Rig, whirl_hz: np.ndarray | float,
                     speed_hz: np.ndarray | float | None = None, *,
                     eccentricity_m: float | None = None) -> RubRunout:
    """Runouts and contact force of steady full rub at the given whirl (and rotor speed).

    Parameters
    ----------
    rig : Rig
    whirl_hz : array_like
        Signed whirl speed, e.g. a window's measured whirl or the friction-limited one.
    speed_hz : array_like, optional
        Rotor speed, for the 1X in contact; without it (or without an eccentricity, given
        or the rig's) the 1X is 0 and the runouts are the whirl radii of Eq. 7.
    eccentricity_m : float, optional
        Defaults to the rig's.

    Returns
    -------
    RubRunout
        Broadcast over ``whirl_hz`` and ``speed_hz``.

    Examples
    --------
    >>> import rubexp
    >>> rig = rubexp.load_rig("choi1994-case1")
    >>> r = runouts_at_whirl(rig, -18.23, eccentricity_m=0.0)
    >>> round(float(r.rotor_runout_m) * 1e3, 2), round(float(r.stator_runout_m) * 1e3, 2)
    (2.43, 1.46)
    """
    w = np.asarray(whirl_hz, dtype=float)
    sp = np.full(w.shape, np.nan) if speed_hz is None else np.asarray(speed_hz, dtype=float)
    w, sp = np.broadcast_arrays(w, sp)
    fr = full_rub(rig, w)
    e = rig.eccentricity_m if eccentricity_m is None else eccentricity_m
    if e is None or speed_hz is None:
        x1 = np.zeros(w.shape)
    else:
        x1 = np.where(np.isfinite(sp), contact_1x_m(rig, np.nan_to_num(sp), e), 0.0)
    return RubRunout(
        whirl_hz=np.asarray(w, dtype=float), speed_hz=np.asarray(sp, dtype=float),
        rotor_whirl_m=fr.rotor_runout_m, stator_whirl_m=fr.stator_runout_m,
        relative_m=np.full(w.shape, rig.clearance_m), normal_force_n=fr.normal_force_n,
        tangential_force_n=fr.tangential_force_n, friction_ratio=fr.friction_ratio,
        x1_contact_m=x1, rotor_runout_m=fr.rotor_runout_m + x1,
        stator_runout_m=fr.stator_runout_m + x1, admissible=fr.admissible)


def friction_limited_slipping(rig: Rig, friction_coefficient: float | None = None
                              ) -> RubRunout | None:
    """Eq. 4-7 at the friction-limited slipping whirl (``T / N = mu``), without the 1X.

    ``friction_coefficient`` defaults to the rig's (an error when neither is known); None when
    there is no such whirl (:func:`~rubexp.theory.slipping_whirl_friction_hz`).
    """
    w = slipping_whirl_friction_hz(rig, resolve_friction(rig, friction_coefficient))
    return None if w is None else runouts_at_whirl(rig, w)


def paper_slipping(rig: Rig) -> RubRunout:
    """Eq. 4-7 at the paper's slipping whirl ``-w_rs+`` (its Eq. 7), without the 1X."""
    return runouts_at_whirl(rig, -crossing_frequencies(rig)[0])


def _finite(x: np.ndarray, scale: float = 1.0) -> float | None:
    v = float(x) * scale
    return v if math.isfinite(v) else None  # an undamped resonance: no finite value


def _json(r: RubRunout | None
          ) -> tuple[dict[str, float | None] | None, dict[str, float | None] | None]:
    if r is None:
        return None, None
    mm = {"rotor": _finite(r.rotor_runout_m, 1e3), "stator": _finite(r.stator_runout_m, 1e3),
          "relative": _finite(r.relative_m, 1e3)}
    force = {"normal": _finite(r.normal_force_n), "tangential": _finite(r.tangential_force_n)}
    return mm, force


def slipping_runout_json(rig: Rig, friction_coefficient: float | None = None
                         ) -> dict[str, Any]:
    """The slipping runouts and contact force for ``rubexp theory --json``.

    Keys ``slipping_runout_friction_mm`` (``{"rotor", "stator", "relative"}``, 0-peak mm) and
    ``slipping_contact_force_friction_n`` (``{"normal", "tangential"}``) at the
    friction-limited whirl (None without a coefficient or a root), and the same at the paper's
    ``-w_rs+`` (``slipping_runout_w_rs_plus_mm``, ``slipping_contact_force_w_rs_plus_n``);
    a value infinite at an undamped resonance is None. ``friction_coefficient`` defaults to
    the rig's.
    """
    mu = rig.friction_coefficient if friction_coefficient is None else friction_coefficient
    fric = None if mu is None else friction_limited_slipping(rig, mu)
    f_mm, f_n = _json(fric)
    p_mm, p_n = _json(paper_slipping(rig))
    return {"slipping_runout_friction_mm": f_mm, "slipping_contact_force_friction_n": f_n,
            "slipping_runout_w_rs_plus_mm": p_mm, "slipping_contact_force_w_rs_plus_n": p_n}

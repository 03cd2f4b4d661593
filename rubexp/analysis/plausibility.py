"""Plausibility from physics: channels that cannot be live, runouts no rig allows (pure).

A measurement that passes every format check can still be impossible, and a tool that
reports it with confidence is worse than one that fails. The rules here follow from what the
sensors and the rig physically are, not from any sample:

- **A dead axis.** A whirling rotor moves both proximeters of an x/y pair, and a stator's
  two accelerometers both carry at least their own noise. Two probes 90 degrees apart see
  motion within a factor of a few of each other; even a line-like orbit would have to lie
  within 0.06 degrees of one probe's axis, and noise-free, for one to see a thousandth of
  the other. So an axis whose AC rms is below :data:`DEAD_AXIS_RATIO` of its partner's is
  dead (a broken cable, a flat line, a wrong scale factor of 1e-30 or 1e30 on the other),
  and an axis with no variation at all is dead outright.
- **Below any sensor's floor.** Both axes below :data:`PROBE_FLOOR_M` (1 nm rms: finer than
  the best capacitive probes resolve, a hundredth of an eddy-current probe's resolution) or
  :data:`ACC_FLOOR_M_S2` (1e-6 m/s^2 rms, 0.1 ug: below the noise of seismic
  accelerometers over a 100 Hz band) are no live sensor's output: a unit or scale error.
- **Runouts the rig forbids.** The rotor cannot move more than the clearance (plus the
  contact's deflection) relative to the stator. The relative orbit's 0-peak radius about
  its mean is at most the clearance circle's diameter, ``2 C``; with a probe calibration
  off by tens of percent it stays below :data:`FAR_BEYOND_CLEARANCE` ``= 3 C``. Beyond is
  not rub but units or calibration. Without a stator, no rotor orbit exceeds
  :data:`MAX_ORBIT_M` (0.1 m, the largest air gap any rotor turns in:
  :data:`rubexp.rig.RIG_LIMITS` ``clearance_m``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["DEAD_AXIS_RATIO", "PROBE_FLOOR_M", "ACC_FLOOR_M_S2", "FAR_BEYOND_CLEARANCE",
           "MAX_ORBIT_M", "ac_rms", "dead_axes", "runout_implausible"]

#: An axis moving less than this share of its partner's AC rms is dead (see the module).
DEAD_AXIS_RATIO = 1e-3
#: AC rms below which neither proximeter of a pair can be live (m).
PROBE_FLOOR_M = 1e-9
#: AC rms below which neither accelerometer of a pair can be live (m/s^2).
ACC_FLOOR_M_S2 = 1e-6
#: The relative runout, in clearances, beyond which no rub explains it.
FAR_BEYOND_CLEARANCE = 3.0
#: The largest rotor runout any rig allows (m): the largest air gap of RIG_LIMITS.
MAX_ORBIT_M = 0.1


def ac_rms(x: ArrayLike) -> float:
    """The rms about the mean of the finite samples (0 for a constant; NaN with none)."""
    a = np.asarray(x, dtype=np.float64)
    a = a[np.isfinite(a)]
    if not a.size:
        return math.nan
    with np.errstate(over="ignore", invalid="ignore"):
        d = a - a.mean()
        r = float(np.sqrt(np.mean(d * d)))
    # a huge scale overflows the square: the largest deviation is then the scale
    return r if math.isfinite(r) else float(np.max(np.abs(d)))


def dead_axes(rms: Mapping[str, float], floor: float, unit: str) -> dict[str, str]:
    """The dead channels of an x/y pair and why, from their AC rms (``{name: rms}``).

    Returns ``{name: problem}`` (empty when both are live): an axis without variation, an
    axis below :data:`DEAD_AXIS_RATIO` of its partner, or both below ``floor``.

    Examples
    --------
    >>> dead_axes({"prox_x": 0.0, "prox_y": 2e-4}, 1e-9, "m")
    {'prox_x': 'dead: no variation at all (prox_y moves 0.0002 m rms)'}
    >>> dead_axes({"prox_x": 1e-4, "prox_y": 2e-4}, 1e-9, "m")
    {}
    """
    (a, ra), (b, rb) = rms.items()
    out: dict[str, str] = {}
    if max(ra, rb) < floor:
        for name, r in ((a, ra), (b, rb)):
            out[name] = (f"near zero: {r:.3g} {unit} rms, and {b if name == a else a} too, "
                         f"below any live sensor's {floor:g} {unit}: wrong units or a dead "
                         f"pair")
        return out
    for name, r, other, ro in ((a, ra, b, rb), (b, rb, a, ra)):
        if r == 0:
            out[name] = f"dead: no variation at all ({other} moves {ro:.3g} {unit} rms)"
        elif r < DEAD_AXIS_RATIO * ro:
            out[name] = (f"dead: it moves {r / ro:.3g} of {other}'s {ro:.3g} {unit} rms (a live "
                         f"x/y pair sees the same orbit on both axes): a dead channel or a "
                         f"wrong scale on one of the two")
    return out


#: The cause :func:`runout_implausible` names: on a record that passes its checks, a runout
#: no rig allows is a scale error.
CALIBRATION = "units or calibration"


def clipping_cause(why: str, clipped: list[str]) -> str:
    """:func:`runout_implausible`'s reason for a window whose ``clipped`` channels sat at their
    full scale: those channels, not the calibration, are the likely cause (a clipped orbit
    is cut at the sensor's range, and its difference with an unclipped one is no orbit).

    >>> clipping_cause("relative runout 3.3 mm = 3.95 C, beyond ...: units or calibration",
    ...                ["prox_x", "prox_y"])[-71:]
    "prox_x, prox_y clipped (the motion exceeds the sensors' range), not rub"
    """
    if not why or not clipped:
        return why
    base = why[: -len(CALIBRATION)] if why.endswith(CALIBRATION) else why + ": "
    return base + ", ".join(clipped) + " clipped (the motion exceeds the sensors' range), not rub"


def runout_implausible(relative_runout_m: float, rotor_runout_m: float,
                       clearance_m: float) -> str | None:
    """Why a window's runouts are beyond what the rig allows, or None when they are not.

    ``relative_runout_m`` is NaN for a stator-free record (then only :data:`MAX_ORBIT_M`
    binds the rotor).

    Examples
    --------
    >>> runout_implausible(0.4e-3, 0.3e-3, 0.2e-3) is None
    True
    >>> runout_implausible(2.7e26, 2.7e26, 0.2e-3)[:40]
    'relative runout 2.7e+29 mm = 1.35e+30 C,'
    """
    if math.isfinite(relative_runout_m) and relative_runout_m > FAR_BEYOND_CLEARANCE \
            * clearance_m:
        return (f"relative runout {relative_runout_m * 1e3:.3g} mm = "
                f"{relative_runout_m / clearance_m:.3g} C, beyond the {FAR_BEYOND_CLEARANCE:g} C "
                f"any rub allows: {CALIBRATION}")
    if math.isfinite(rotor_runout_m) and rotor_runout_m > MAX_ORBIT_M:
        return (f"rotor runout {rotor_runout_m * 1e3:.3g} mm, beyond any rotor's orbit "
                f"({MAX_ORBIT_M * 1e3:g} mm): {CALIBRATION}")
    return None

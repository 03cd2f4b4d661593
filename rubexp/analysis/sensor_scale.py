"""The sensors' scales from the physics of rolling, and what to fix in ``rig.toml`` (pure).

A record in volts read as if it were in millimetres or in g (a ``[scale]``, ``[units]`` or
``[sensitivity]`` left out) passes every format check: its numbers are smooth, finite and of a
sensible size, only their unit is wrong. Every length and acceleration the analysis measures
is then off by one factor per sensor pair, and a rotor that rolls on its bore may well be
judged out of contact everywhere. Two laws measure those factors without trusting them:

- **Rolling is recognised by its frequency alone.** A rotor rolling without slip on the bore
  whirls backward at ``-(a / C) Omega`` (``a`` the contact radius, ``C`` the clearance), a
  ratio no bouncing or free motion holds, and a frequency no scale changes. A window whose
  rotor orbit's strongest line besides its 1X sits there (within ``K_SIGMA`` of the rig's
  tolerances on ``a`` and ``C`` and of the line's own uncertainty), and whose stator moves at
  the same line in the same sense, rolls.
- **Its relative orbit is then the clearance circle, and its two bodies move as their
  dynamic stiffnesses say.** At the whirl ``w`` only the contact force ``F`` drives either
  body (the unbalance drives the 1X): ``D_r(w) z_r = F = -D_s(w) z_s``, so the stator's line
  is ``g = -D_r / D_s`` times the rotor's (``rig.toml``'s masses, natural frequencies and loss
  factors, :func:`rubexp.theory.stiffness.dynamic_stiffness`), and the relative line
  ``z_r - z_s = (1 - g) z_r`` has the radius ``C``. So the proximeters' true line is
  ``C / |1 - g|`` and the accelerometers' ``|g| C / |1 - g|``: their measured lines over those
  are the scales actually applied, each pair's on its own.

(On calibrated simulated rigs the two agree with 1 to 2 % of ``C``: the contact's
deflection and the loss factors' share.)

The rig's model enters through ``g``: near either body's natural frequency a few percent
error in it changes ``D`` by much. A window is used only where a :data:`FREQUENCY_TOLERANCE`
error of either natural frequency moves ``|g|`` and ``|1 - g|`` by less than
:data:`MODEL_ERROR` together, so the estimate it gives is good to that; the run's factor is
the median of its rolling windows'. A factor beyond :data:`SCALE_LIMIT` either way is no
calibration error (a proximeter system's scale factor is specified to +-5 %, API 670; an
accelerometer's calibration to a few percent) plus that model error, and it is what a unit
left out gives: volts read with a typical sensitivity (7.87 V/mm, 100 mV/g), or one unit read
as another (25.4 for mils, 1000 for um, 9.81 for g). Without rolling windows the baseline
fit's eccentricity against ``rig.toml``'s gives the proximeters' factor alone (the fit scales
with them), when ``rig.toml`` states one.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rubexp._validate import as_float
from rubexp.analysis.kinematics import K_SIGMA
from rubexp.rig import Rig
from rubexp.sensors import SensorMap, channel_kind, si_factor

__all__ = ["FREQUENCY_TOLERANCE", "MODEL_ERROR", "SCALE_LIMIT", "ScaleFinding",
           "rolling_scales", "scale_findings", "scale_advice", "undeclared_hint",
           "scale_warnings", "stored_units"]

#: The relative error assumed for ``rig.toml``'s natural frequencies (a tap test's few %).
FREQUENCY_TOLERANCE = 0.05
#: The largest relative error of a window's estimate that the model may cause.
MODEL_ERROR = 0.5
#: A sensor pair's factor beyond this (or below its inverse) is a unit, not a calibration.
SCALE_LIMIT = 2.0
#: Windows needed before the median of their estimates is trusted.
MIN_WINDOWS = 2

_PAIRS = {"proximeters": ("prox_x", "prox_y"), "accelerometers": ("acc_x", "acc_y")}


@dataclass(frozen=True)
class ScaleFinding:
    """One sensor pair read ``factor`` times its true motion, and what showed it."""

    pair: str  # "proximeters" or "accelerometers"
    factor: float
    evidence: str

    @property
    def channels(self) -> tuple[str, str]:
        """The pair's channel names."""
        return _PAIRS[self.pair]

    def to_dict(self) -> dict[str, Any]:
        """``run.json["sensor_scale"]``'s entry."""
        return {"pair": self.pair, "channels": list(self.channels), "factor": self.factor,
                "evidence": self.evidence}


def _gain(rig: Rig, whirl_hz: float, fn_scale: float = 1.0, fs_scale: float = 1.0) -> complex:
    """``g = -D_r / D_s`` at ``whirl_hz``, the natural frequencies scaled as given (the loss
    factors kept)."""
    import dataclasses

    from rubexp.theory.stiffness import dynamic_stiffness

    if fn_scale != 1.0 or fs_scale != 1.0:
        rig = dataclasses.replace(
            rig, rotor_natural_frequency_hz=rig.rotor_natural_frequency_hz * fn_scale,
            stator_natural_frequency_hz=rig.stator_natural_frequency_hz * fs_scale)
    d = dynamic_stiffness(rig, whirl_hz)
    ds = complex(d.stator)
    return complex(-complex(d.rotor) / ds) if ds != 0 else complex(math.inf)


def _well_conditioned(rig: Rig, whirl_hz: float) -> bool:
    """Whether a :data:`FREQUENCY_TOLERANCE` error of either natural frequency changes the
    window's two estimates (``|1 - g|`` and ``|g| / |1 - g|``) by less than
    :data:`MODEL_ERROR` in all."""
    g0 = _gain(rig, whirl_hz)
    if not (np.isfinite(g0) and abs(g0) > 0 and abs(1 - g0) > 0):
        return False
    worst = 0.0
    for fr, fs in ((1 + FREQUENCY_TOLERANCE, 1.0), (1 - FREQUENCY_TOLERANCE, 1.0),
                   (1.0, 1 + FREQUENCY_TOLERANCE), (1.0, 1 - FREQUENCY_TOLERANCE)):
        g = _gain(rig, whirl_hz, fr, fs)
        err = (abs(math.log(abs(1 - g) / abs(1 - g0)))
               + abs(math.log(abs(g) / abs(g0))))
        worst = max(worst, err)
    return worst < math.log1p(MODEL_ERROR)


def rolling_scales(rows: Sequence[Mapping[str, Any]], rig: Rig, ratio_tolerance: float
                   ) -> tuple[list[float], list[float], list[str]]:
    """Per rolling window (see the module notes), the proximeters' and the accelerometers'
    factors, and the windows' records; ``ratio_tolerance`` is the relative standard
    uncertainty of ``a / C``.

    Examples
    --------
    >>> from rubexp.rig import load_rig
    >>> rig = load_rig("choi1994-case1")
    >>> row = {"record": "r", "speed_hz": 4.5, "rotor_free_line_hz": -13.911,
    ...        "rotor_free_line_sigma_hz": 1e-4, "rotor_free_line_mm": 1.1536,
    ...        "stator_sense_hz": -13.911, "stator_same_sense_mm": 0.119,
    ...        "t_start_s": 0.0, "t_end_s": 2.0}
    >>> p, a, _ = rolling_scales([row], rig, 0.0206)
    >>> round(p[0], 2), round(a[0], 2)
    (1.0, 1.0)
    """
    ratio = rig.contact_radius_m / rig.clearance_m
    prox: list[float] = []
    acc: list[float] = []
    where: list[str] = []
    for r in rows:
        speed, f, sf, rotor_mm, fs, stator_mm, t0, t1 = (as_float(r.get(c)) for c in (
            "speed_hz", "rotor_free_line_hz", "rotor_free_line_sigma_hz", "rotor_free_line_mm",
            "stator_sense_hz", "stator_same_sense_mm", "t_start_s", "t_end_s"))
        if not all(math.isfinite(v) for v in (speed, f, rotor_mm, fs, t0, t1)) \
                or speed <= 0 or f >= 0 or t1 <= t0 or rotor_mm <= 0:
            continue
        rolling = -ratio * speed
        sigma = sf if math.isfinite(sf) and sf > 0 else 0.0
        if abs(f / rolling - 1.0) > K_SIGMA * math.hypot(ratio_tolerance, sigma / abs(rolling)):
            continue  # no rolling whirl
        if abs(fs - f) > 1.0 / (t1 - t0) or not _well_conditioned(rig, f):
            continue  # the stator moves at another line, or the model cannot tell here
        g = _gain(rig, f)
        true_rotor_mm = rig.clearance_m * 1e3 / abs(1 - g)
        prox.append(rotor_mm / true_rotor_mm)
        if math.isfinite(stator_mm) and stator_mm > 0:
            acc.append(stator_mm / (abs(g) * true_rotor_mm))
        where.append(str(r.get("record", "")))
    return prox, acc, where


def _beyond(factor: float) -> bool:
    return math.isfinite(factor) and factor > 0 and abs(math.log(factor)) > math.log(SCALE_LIMIT)


def scale_findings(rows: Sequence[Mapping[str, Any]], rig: Rig, ratio_tolerance: float,
                   fitted_eccentricity_m: float | None = None) -> list[ScaleFinding]:
    """The sensor pairs whose factor lies beyond :data:`SCALE_LIMIT` (see the module notes);
    ``fitted_eccentricity_m``: the baseline fit's, weighed against ``rig.toml``'s when no
    rolling window measures the proximeters."""
    prox, acc, where = rolling_scales(rows, rig, ratio_tolerance)
    out: list[ScaleFinding] = []
    ratio = rig.contact_radius_m / rig.clearance_m
    law = (f"{{n}} window(s) roll on the bore (first {where[0] if where else ''}: the whirl at "
           f"-(a/C) Omega = -{ratio:.4g} Omega, a scale-free test), where the relative orbit "
           f"is the clearance circle C = {rig.clearance_m * 1e3:.4g} mm and the two bodies' "
           "lines stand as rig.toml's dynamic stiffnesses say")
    for pair, values in (("proximeters", prox), ("accelerometers", acc)):
        if len(values) >= MIN_WINDOWS:
            k = statistics.median(values)
            if _beyond(k):
                out.append(ScaleFinding(pair, k, law.format(n=len(values))))
    if len(prox) < MIN_WINDOWS and fitted_eccentricity_m is not None \
            and rig.eccentricity_m is not None and rig.eccentricity_m > 0:
        k = fitted_eccentricity_m / rig.eccentricity_m
        if _beyond(k):
            out.append(ScaleFinding(
                "proximeters", k, f"the baseline fit's eccentricity "
                f"{fitted_eccentricity_m * 1e3:.4g} mm against rig.toml's "
                f"{rig.eccentricity_m * 1e3:.4g} mm (the fit scales with the proximeters; "
                "unless [rotor] eccentricity_mm is off by as much)"))
    return out


def _unit_slip(factor: float, unit: str, kind: str) -> str | None:
    """The unit of ``kind`` that numbers read as ``unit`` hold when they read ``factor``
    times the truth (within 10 %): a number ``n`` read as ``n unit`` is ``n unit / factor``."""
    from rubexp.sensors import UNIT_ALIASES, UNIT_NAMES

    here = si_factor(unit)
    names = list(UNIT_NAMES[kind]) + [a for a in UNIT_ALIASES[kind]
                                      if a in ("mil", "in")]
    for other in names:
        if other == unit:
            continue
        base, f = (other, 1.0) if other in UNIT_NAMES[kind] else UNIT_ALIASES[kind][other]
        there = si_factor(base) * f
        if abs(math.log(here / (factor * there))) < math.log(1.1):
            return other
    return None


def scale_advice(finding: ScaleFinding, sensors: SensorMap,
                 stored: Mapping[str, tuple[str, float]]) -> str:
    """The run's warning for ``finding``: the factor, the evidence and the key to add or check.

    ``sensors`` are ``rig.toml``'s sensor tables; ``stored`` the records' units and scale per
    channel (``{"prox_x": ("um", 1.0)}``, the first record's).
    """
    chans = finding.channels
    k = finding.factor
    head = (f"{chans[0]}, {chans[1]} read {k:.3g} x the motion the rig allows ("
            f"{finding.evidence}): their scale is wrong, every runout, orbit and regime of "
            "this run with it")
    kind = channel_kind(chans[0])
    spec = sensors.spec(chans[0])
    unit, scale = stored.get(chans[0], ("", 1.0))
    if spec.sensitivity is not None:
        fix = (f"check [sensitivity] {chans[0]} = \"{spec.sensitivity.text}\" and "
               f"{chans[1]}'s in rig.toml (the data say {k:.3g} x that)")
        return f"{head}; {fix}"
    if spec.units is not None:
        return (f"{head}; check [units] {chans[0]} = \"{spec.units}\" and {chans[1]}'s in "
                "rig.toml (or the records' [scale])")
    if scale != 1.0:
        return f"{head}; check the records' [scale] {chans[0]} = {scale:g} (and {chans[1]}'s)"
    if not unit:
        return head
    # volts read as `unit`: the sensitivity that would explain the factor
    per = "mm" if kind == "displacement" else "g"
    volts_per = k / si_factor(unit) * si_factor(per)
    shown = (f"{volts_per:.3g} V/{per}" if volts_per >= 1 else
             f"{volts_per * 1e3:.3g} mV/{per}")
    slip = _unit_slip(k, unit, kind)
    also = (f"; or the files hold {slip}, not {unit}: [units] {chans[0]} = \"{slip}\""
            if slip else "")
    return (f"{head}. rig.toml gives no [units] or [sensitivity] for {chans[0]}, {chans[1]} "
            f"and the records no [scale] (read as {unit}): if the files hold volts, add "
            f"[units] {chans[0]} = \"V\" and [sensitivity] {chans[0]} = \"{shown}\" (that "
            f"factor's, or your transducer's, the same for {chans[1]}){also}")


def stored_units(records: Sequence[Any]) -> dict[str, tuple[str, float]]:
    """Per channel, the units and scale the first record holding it states."""
    out: dict[str, tuple[str, float]] = {}
    for rec in records:
        for name, info in rec.channels.items():
            out.setdefault(name, (str(info.units), float(info.scale)))
    return out


def undeclared_hint(sensors: SensorMap, stored: Mapping[str, tuple[str, float]]) -> str | None:
    """What to check of the scales when no factor could be measured but windows moved as only
    a misjudged contact moves them: the channels for which neither ``rig.toml`` (``[units]``,
    ``[sensitivity]``) nor the records (``[scale]``) say anything beyond a unit, with the keys
    a DAQ's volts need; None when every channel's scale is declared somewhere.

    >>> undeclared_hint(SensorMap(), {"prox_x": ("um", 1.0), "acc_x": ("g", 1.0)})[:48]
    'rig.toml gives no [units] or [sensitivity] for p'
    """
    from rubexp.sensors import EXAMPLE_SENSITIVITY

    bare = [c for pair in _PAIRS.values() for c in pair if c in stored
            and stored[c][1] == 1.0 and sensors.spec(c).units is None
            and sensors.spec(c).sensitivity is None]
    if not bare:
        return None
    read = ", ".join(f"{c} as {stored[c][0]}" for c in bare)
    keys = " and ".join(
        f'[units] {c} = "V" with [sensitivity] {c} = "{EXAMPLE_SENSITIVITY[channel_kind(c)]}"'
        for c in dict.fromkeys(pair[0] for pair in _PAIRS.values()) if c in bare)
    return (f"rig.toml gives no [units] or [sensitivity] for {', '.join(bare)} and the records "
            f"no [scale] (read {read}), and no window rolls on the bore to measure their "
            f"scales: if the files hold volts, add {keys} (your transducers' values, the same "
            "for the y channels)")


def scale_warnings(rows: Sequence[Mapping[str, Any]], rig: Rig, ratio_tolerance: float,
                   records: Sequence[Any], fitted_eccentricity_m: float | None = None,
                   n_misjudged: int = 0) -> tuple[list[str], list[dict[str, Any]]]:
    """The run's warnings of :func:`scale_findings` (with :func:`scale_advice`) and
    ``run.json["sensor_scale"]``'s entries; when nothing measured the proximeters' scale
    (fewer than :data:`MIN_WINDOWS` rolling windows, no eccentricity in ``rig.toml`` to
    weigh the fit's against) and ``n_misjudged`` windows were judged to move as only a
    misjudged contact (or scale) moves them, the :func:`undeclared_hint` of what to check."""
    found = scale_findings(rows, rig, ratio_tolerance, fitted_eccentricity_m)
    stored = stored_units(records)
    texts = [scale_advice(f, rig.sensors, stored) for f in found]
    measured = len(rolling_scales(rows, rig, ratio_tolerance)[0]) >= MIN_WINDOWS or (
        fitted_eccentricity_m is not None and rig.eccentricity_m is not None)
    if not measured and n_misjudged:
        hint = undeclared_hint(rig.sensors, stored)
        if hint:
            texts.append(f"{n_misjudged} window(s) move as only a misjudged contact moves "
                         f"them (below), which the sensors' scales may cause: {hint}")
    return texts, [f.to_dict() for f in found]

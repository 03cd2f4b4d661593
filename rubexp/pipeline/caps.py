"""What a window's flags let its confidence be (the caps are checks of
:mod:`rubexp.pipeline.verdict`, which applies each once), the record's quality flags, and
the rows the run's fits may use.

A regime's confidence says how sure the kinematics are, given the data are what they claim.
Some flags say they may not be, and cap it whatever the kinematics say:

- the speed from a nominal set point or the orbit's 1X (``speed_confidence_cap``,
  :data:`rubexp.signal.speed_estimate.CONFIDENCE_CAP`);
- a clipped channel (``flag_clipped``): runouts understated, the spectrum distorted;
- a dead accelerometer (``flag_dead_channel``): the stator's motion on that axis is
  unknown, so the relative orbit, and the contact judged on it, may be wrong (the rotor's
  speed, whirl and runout are still measured);
- one accelerometer (``flag_one_accelerometer``): the missing axis is rebuilt from the other
  through the rotor's orbit, exact only for a circular whirl;
- runouts beyond what the rig allows (``flag_implausible_runout``): not rub but units or
  calibration, so no regime is trusted at all;
- a run whose 1X whirls backward (``flag_spin_reversed``, :mod:`rubexp.analysis.spin`): the
  spin in ``rig.toml`` or the probes are the wrong way round, every direction is mirrored;
  a run whose stator whirls against its rotor (``flag_stator_mirrored``): the accelerometers
  are mirrored against the proximeters, the relative orbit is wrong;
- a window judged out of contact whose rotor whirls as no free rotor does
  (``flag_unexplained_whirl``, :mod:`rubexp.analysis.free_whirl`): the contact may be
  misjudged, so its ``no_rub`` is a coin toss; the same for one whose stator moves as only
  a push moves it (``flag_stator_driven``, the same module), and for a window judged in
  partial contact that rolls on the bore as only a continuous contact does
  (``flag_rolling_off_clearance``): its relative orbit is no circle, the axes' scales differ;
- a window judged out of contact at a speed where the baseline fit's free 1X exceeds the
  clearance (``flag_free_orbit_beyond_clearance``, the same module);
- a run whose rolling contradicts the contact radius of ``rig.toml``
  (``flag_contact_radius_off``, :mod:`rubexp.pipeline.regime_pass`): every rolling test of
  its full backward windows is off.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, MutableMapping
from typing import Any

from rubexp.analysis.plausibility import clipping_cause
from rubexp.pipeline.verdict import FLAG_CAPS, KEPT_OUT_OF_FITS, LOW_CONFIDENCE, Ledger

__all__ = ["FLAG_CAPS", "KEPT_OUT_OF_FITS", "LOW_CONFIDENCE", "MISSING_AXIS", "mark_quality",
           "plausible", "plausibility_warnings"]

#: ``channel_health``'s word for an accelerometer the record lacks (its axis rebuilt from the
#: other through the rotor's orbit, :func:`rubexp.pipeline.products.stator.one_axis_stator`).
MISSING_AXIS = "missing: the stator's motion on this axis rebuilt from the other axis"


def mark_quality(rows: Iterable[MutableMapping[str, Any]], flags: Iterable[Any],
                 dead: Mapping[str, str]) -> None:
    """The record's quality columns on each of its rows (in place), then each row's verdict
    from what the record shows (:func:`rubexp.pipeline.verdict.record_entries`).

    ``flags`` are the :class:`rubexp.io.quality.QualityFlag` found while converting the
    channels; ``dead`` the record's dead channels (``channel_health``: only accelerometers
    reach here, a dead proximeter fails the record).
    """
    flags = list(flags)
    notes = [f"{f.field}: {f.message}" for f in flags]
    notes += [f"channels/{name}: {why}" for name, why in dead.items()
              if not any(f.field == f"channels/{name}" and f.kind == "flat" for f in flags)]
    missing = {name for name, why in dead.items() if why == MISSING_AXIS}
    clipped = sorted({f.field.rsplit("/", 1)[-1] for f in flags if f.kind == "clipped"})
    for row in rows:
        if row.get("implausible_runout"):
            row["implausible_runout"] = clipping_cause(str(row["implausible_runout"]), clipped)
        row["flag_clipped"] = any(f.kind == "clipped" for f in flags)
        row["flag_flat"] = any(f.kind == "flat" for f in flags)
        row["flag_dead_channel"] = bool(set(dead) - missing)
        row["flag_one_accelerometer"] = bool(missing)
        row["quality"] = "; ".join(notes)
        Ledger().render(row)


def plausibility_warnings(rows: Iterable[Mapping[str, Any]], where: str
                          ) -> list[tuple[str, str]]:
    """The run's warnings for its implausible windows, dead or missing accelerometers and
    speeds that fell back from the gear (one line each)."""
    rows = list(rows)
    out: list[tuple[str, str]] = []
    bad = [r for r in rows if r.get("flag_implausible_runout")]
    if bad:
        names = sorted({str(r["record"]) for r in bad})
        out.append((where, f"{len(bad)} window(s) in {len(names)} record(s) (first "
                           f"{names[0]}) with {bad[0]['implausible_runout']}: confidence 0, "
                           f"kept out of the friction fit and the transitions"))
    dead = sorted({str(r["record"]) for r in rows if r.get("flag_dead_channel")})
    if dead:
        out.append((where, f"{len(dead)} record(s) (first {dead[0]}) with a dead "
                           f"accelerometer: confidence capped at "
                           f"{FLAG_CAPS['flag_dead_channel'][0]:g}"))
    one = sorted({str(r["record"]) for r in rows if r.get("flag_one_accelerometer")})
    if one:
        out.append((where, f"{len(one)} record(s) (first {one[0]}) with one accelerometer: "
                           "the stator's other axis rebuilt from the rotor's orbit, "
                           f"confidence capped at "
                           f"{FLAG_CAPS['flag_one_accelerometer'][0]:g}"))
    fell: dict[str, list[str]] = {}
    for r in rows:
        src = r.get("speed_source")
        if src and src != "gear":
            why = _fallback_cause(str(r.get("gear_reason") or ""))
            fell.setdefault(f"from {src} ({why})", []).append(str(r["record"]))
    for how, recs in sorted(fell.items()):
        names = sorted(set(recs))
        out.append((where, f"{len(names)} record(s) (first {names[0]}) with the speed {how}, "
                           "not the gear (gear_reason in results.csv says why)"))
    return out


def _fallback_cause(gear_reason: str) -> str:
    """The gist of a ``gear_reason``: ``"gear flat"`` for ``"gear unusable (flat: ...); the
    orbit's ..."``, ``"no gear channel"`` as it is."""
    first = gear_reason.split(";")[0].strip()
    if first.startswith("gear unusable ("):
        return "gear " + first[len("gear unusable ("):].split(":")[0].rstrip(")")
    return first or "gear unusable"


def plausible(rows: Iterable[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """The rows with none of the flags of :data:`KEPT_OUT_OF_FITS` (runouts the rig allows, a
    run whose senses and contact radius are right, a regime its motion does not contradict):
    what the run's fits may use."""
    return [r for r in rows if not any(r.get(f) for f in KEPT_OUT_OF_FITS)]

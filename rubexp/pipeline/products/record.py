"""Record-level products: the prepared record, the rotor orbit, the gear, the speed, windows."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from rubexp._validate import RecordError
from rubexp.pipeline.caps import MISSING_AXIS
from rubexp.pipeline.graph import Context, product
from rubexp.record import Segment

__all__ = ["Speed", "Windows", "MIN_REVOLUTIONS", "SHORT_REVOLUTIONS"]


@product("record", "record")
def _record(ctx: Context) -> Any:
    """The record after ingestion: matching digital low-pass where needed (provenance kept)."""
    from rubexp.io.ingest import prepare

    return prepare(ctx.raw_record, ctx.rig)


@product("prox_z", "record", needs=("record",))
def _prox_z(ctx: Context) -> np.ndarray:
    """The proximeters as one complex signal, spin frame, metres (each channel read once)."""
    from rubexp.io.ingest import spin_frame

    rec = ctx["record"]
    return spin_frame(rec.si("prox_x"), rec.si("prox_y"), ctx.rig.spin)


@product("channel_health", "record", needs=("record", "prox_z", "stator_acc_raw"))
def _channel_health(ctx: Context) -> dict[str, str]:
    """The record's dead channels and why (:func:`rubexp.analysis.plausibility.dead_axes`):
    ``{channel: problem}``, empty when every x/y pair is live. Computed from the signals the
    other products read (the spin frame only flips the sign of y: the rms is the channel's)."""
    from rubexp.analysis import plausibility as P

    rec = ctx["record"]

    def rms(name: str, part: np.ndarray) -> float:
        r = P.ac_rms(part)
        # stored samples all equal (flagged while converting) stay so: the low-pass's
        # rounding is no motion
        flags = getattr(rec.backend, "flags", {}).get(name, ())
        return 0.0 if any(f.kind == "flat" for f in flags) else r

    z = ctx["prox_z"]
    dead = P.dead_axes({"prox_x": rms("prox_x", z.real), "prox_y": rms("prox_y", z.imag)},
                       P.PROBE_FLOOR_M, "m")
    acc = ctx["stator_acc_raw"]
    if acc is not None:
        dead.update(P.dead_axes({"acc_x": rms("acc_x", acc.real),
                                 "acc_y": rms("acc_y", acc.imag)}, P.ACC_FLOOR_M_S2, "m/s^2"))
        for name in ("acc_x", "acc_y"):
            if not rec.has(name):
                dead[name] = MISSING_AXIS
    return dead



@product("rotor_orbit", "record", needs=("record", "prox_z", "channel_health"))
def _rotor_orbit(ctx: Context) -> np.ndarray:
    """Rotor orbit from the proximeters, spin frame, metres, mean removed.

    A dead proximeter fails the record: with one axis the orbit is a line, and a line has no
    whirl direction (forward and backward are the same spectrum's two halves).
    """
    rec = ctx["record"]
    for name in ("prox_x", "prox_y"):
        if name in ctx["channel_health"]:
            raise RecordError(ctx["channel_health"][name] + ": no orbit, so no whirl "
                              "direction", source=rec.source, field=f"channels/{name}")
    z = ctx["prox_z"]
    return z - z.mean()


#: Why the gear gives no speed for a record without a gear channel (``gear_reason`` starts
#: with it, as :func:`rubexp.signal.speed_estimate.estimate_speed` words it).
NO_GEAR = "no gear channel"


@product("gear", "record", needs=("record",))
def _gear(ctx: Context) -> Any:
    """Gear pulses to instantaneous speed and shaft angle (with repair counts)."""
    from rubexp.signal.speed import gear_speed

    rec = ctx["record"]
    rig, st = ctx.rig, ctx.settings
    if not rec.has("gear"):
        # no pickup: an unusable gear, so that the speed falls back as for a flat one
        flat = gear_speed(np.zeros(rec.n_samples), rec.sample_rate_hz, teeth=rig.gear_teeth)
        return dataclasses.replace(flat, reason=NO_GEAR)
    return gear_speed(rec.si("gear"), rec.sample_rate_hz, teeth=rig.gear_teeth,
                      missing_teeth=rig.gear_missing_teeth,
                      expected_speed_hz=rec.nominal_speed_hz or None,
                      repair_tolerance=st.gear_repair_tolerance,
                      max_scatter=st.gear_max_scatter,
                      max_repair_fraction=st.gear_max_repair_fraction,
                      speed_tolerance=st.gear_speed_tolerance)


@dataclass(frozen=True)
class Speed:
    """Rotor speed of a record: per-sample speed, its source, the gear's report."""

    speed_hz: np.ndarray
    source: str  # "gear", "orbit_1x" or "nominal"
    gear: Any
    reason: str
    confidence_cap: float = 1.0


@product("speed", "record", needs=("record", "gear", "rotor_orbit"))
def _speed(ctx: Context) -> Speed:
    """Speed from the gear; else the orbit's 1X when it is really there; else the nominal.

    Raises ``no speed: ...`` (the record fails) when none of them is available.
    """
    from rubexp.signal.speed_estimate import estimate_speed

    g = ctx["gear"]
    rec = ctx["record"]
    st = ctx.settings
    orbit = None if g.usable else ctx["rotor_orbit"]
    try:
        est = estimate_speed(None if g.reason == NO_GEAR else g, orbit, rec.sample_rate_hz,
                             rec.nominal_speed_hz or None,
                             n_samples=rec.n_samples, false_alarm=st.speed_false_alarm,
                             nominal_tolerance=st.speed_nominal_tolerance)
    except RecordError as exc:
        raise RecordError(exc.problem, source=rec.source, field="channels/gear",
                          expected=exc.expected) from None
    return Speed(np.asarray(est.speed_hz, dtype=float), est.source, g, est.reason,
                 float(est.confidence_cap))


#: Fewest shaft revolutions a record (after settling) must hold to be analysed: two, so that
#: the 1X and the whirl are resolved from each other (they are at least one speed apart).
MIN_REVOLUTIONS = 2
#: Below this many revolutions a window is flagged short (``flag_short_record``): its
#: frequency resolution is coarser than the analysis was designed for, and its uncertainties
#: (which follow the resolution) are wide.
SHORT_REVOLUTIONS = 8


@dataclass(frozen=True)
class Windows:
    """Sample ranges analysed in one record, whether the record is a ramp, and its length in
    revolutions (after settling)."""

    bounds: tuple[tuple[int, int], ...]
    ramp: bool
    revolutions: float = float("inf")


@product("windows", "record", needs=("record", "speed"))
def _windows(ctx: Context) -> Windows:
    """One window for a steady record (after settling); sliding windows for a ramp.

    A segment of a long record (:mod:`rubexp.pipeline.segments`) is judged on its core: a
    steady core is one window, a ramp's windows are those of the record's own grid (from
    ``settle_s``, every ``window_step_s``) that start in the core.
    """
    rec = ctx["record"]
    st = ctx.settings
    fs = rec.sample_rate_hz
    n = rec.n_samples
    seg = rec.segment
    if seg is None:
        i0, i1 = min(int(round(st.settle_s * fs)), n - 1), n
    else:
        i0, i1 = seg.core_start, seg.core_stop
    sp = ctx["speed"].speed_hz[i0:i1]
    lo, hi = np.percentile(sp, [5, 95])
    mid = max(0.5 * (lo + hi), 1e-9)
    need_s = MIN_REVOLUTIONS / mid
    revs = (i1 - i0) / fs * mid
    if (i1 - i0) / fs < 0.98 * need_s:  # 2 % slack: a record of exactly 2 nominal turns passes
        raise RecordError(f"too short for the analysis: {(i1 - i0) / fs:.3g} s analysed "
                          f"({revs:.2g} revolutions)", source=rec.source, field="n_samples",
                          expected=f"at least {MIN_REVOLUTIONS} revolutions "
                                   f"({need_s:.3g} s at {mid:.3g} Hz) after settle_s")
    is_ramp = bool((hi - lo) / mid > st.ramp_threshold) or rec.extra.get(
        "sweep_direction") == "ramp"
    if not is_ramp:
        return Windows(((i0, i1),), False, revs)
    w = int(round(st.window_s * fs))
    step = int(round(st.window_step_s * fs))
    if seg is not None:
        return Windows(_grid_windows(seg, w, step, n, st.settle_s * fs) or ((i0, i1),), True,
                       w / fs * mid)
    if w >= n - i0:
        return Windows(((i0, n),), True, revs)
    starts = range(i0, n - w + 1, step)
    return Windows(tuple((s, s + w) for s in starts), True, w / fs * mid)


def _grid_windows(seg: Segment, w: int, step: int, n: int, settle: float
                  ) -> tuple[tuple[int, int], ...]:
    """A segment's ramp windows: those of the record's grid that start in its core (slice
    samples; each within the slice and the record)."""
    g0 = min(int(round(settle)), seg.parent_n_samples - 1)
    first, last = seg.offset + seg.core_start, seg.offset + seg.core_stop
    m0 = max(0, -(-(first - g0) // step))
    out = []
    for s in range(g0 + m0 * step, last, step):
        if s + w > seg.parent_n_samples or s - seg.offset + w > n:
            break
        out.append((s - seg.offset, s - seg.offset + w))
    return tuple(out)

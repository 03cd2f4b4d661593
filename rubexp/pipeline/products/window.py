"""Window-level products: the window's stretch of each orbit, spectra, runouts, stored arrays.

Stator-based quantities leave out the stretches at the record's ends where the stator
integration's residual path settles: at least its settling time (three periods of its
high-pass) and at least ``edge_trim_fraction`` of the record at each end. When a record is
too short for that (fewer than about 8 revolutions), the middle of the window is kept and the
window says so (``flag_stator_unsettled``); the residual path's amplitude then enters the
relative radius's uncertainty (:mod:`rubexp.pipeline.products.regime`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rubexp.analysis.features import orbit_runout
from rubexp.analysis.plausibility import runout_implausible
from rubexp.pipeline.graph import Context, product
from rubexp.pipeline.products.record import SHORT_REVOLUTIONS

__all__ = ["Stretch", "window_slice"]

#: Share of the window always kept for stator quantities, however short the record.
_KEEP_AT_LEAST = 0.5


@dataclass(frozen=True)
class Stretch:
    """The samples of a window used for stator-based quantities."""

    i0: int
    i1: int
    settled: bool


def stator_stretch(ctx: Context) -> Stretch:
    """The window's samples where the stator integration has settled (see the module)."""
    i0, i1 = ctx.bounds
    parts = ctx["stator_parts"]
    n = ctx["record"].n_samples
    e0 = e1 = int(ctx.settings.edge_trim_fraction * n)
    if parts is not None:
        e0, e1 = max(e0, parts.settling_samples), max(e1, parts.settling_end)
    lo, hi = max(i0, e0), min(i1, n - e1)
    if hi - lo >= _KEEP_AT_LEAST * (i1 - i0):
        return Stretch(lo, hi, True)
    mid, half = (i0 + i1) // 2, int(0.5 * _KEEP_AT_LEAST * (i1 - i0))
    return Stretch(mid - half, mid + half, False)


def window_slice(ctx: Context, z: np.ndarray | None, stretch: Stretch | None = None
                 ) -> np.ndarray | None:
    """The window's part of a record-level array (or ``stretch`` of it), mean removed."""
    if z is None:
        return None
    i0, i1 = ctx.bounds if stretch is None else (stretch.i0, stretch.i1)
    zz = z[i0:i1]
    return zz - zz.mean()


@product("stretch", "window", needs=("record", "stator_parts"))
def _stretch(ctx: Context) -> Stretch:
    """Where in the window the stator integration has settled."""
    return stator_stretch(ctx)


@product("speed_summary", "window", needs=("record", "speed", "windows"))
def _speed_summary(ctx: Context) -> dict[str, Any]:
    """Mean speed over the window, the gear's report, and whether the window is short."""
    sp = ctx["speed"]
    i0, i1 = ctx.bounds
    g = sp.gear
    speed = float(np.mean(sp.speed_hz[i0:i1]))
    revs = (i1 - i0) / ctx["record"].sample_rate_hz * speed
    return {
        "speed_hz": speed,
        "speed_source": sp.source,
        "gear_pulses": int(getattr(g, "n_pulses", 0)),
        "gear_missing_filled": int(getattr(g, "n_missing_filled", 0)),
        "gear_spurious_removed": int(getattr(g, "n_spurious_removed", 0)),
        "flag_gear_unusable": sp.source != "gear",
        "gear_reason": sp.reason,
        "gear_absolute_phase": bool(getattr(g, "absolute_phase", False)) and g.usable,
        "speed_confidence_cap": sp.confidence_cap,
        "revolutions": revs,
        "flag_short_record": bool(revs < SHORT_REVOLUTIONS),
    }


def _spectrum(ctx: Context, z: np.ndarray | None, stretch: Stretch | None = None) -> Any:
    from rubexp.signal.spectrum import full_spectrum

    zz = window_slice(ctx, z, stretch)
    if zz is None:
        return None
    return full_spectrum(zz, ctx["record"].sample_rate_hz,
                         window=ctx.settings.spectrum_window)


@product("rotor_spectrum", "window", needs=("record", "rotor_orbit"))
def _rotor_spectrum(ctx: Context) -> Any:
    """Full spectrum of the rotor orbit."""
    return _spectrum(ctx, ctx["rotor_orbit"])


@product("stator_spectrum", "window", needs=("record", "stator_orbit"))
def _stator_spectrum(ctx: Context) -> Any:
    """Full spectrum of the stator orbit."""
    return _spectrum(ctx, ctx["stator_orbit"])


@product("relative_spectrum", "window", needs=("record", "relative_orbit"))
def _relative_spectrum(ctx: Context) -> Any:
    """Full spectrum of the relative orbit."""
    return _spectrum(ctx, ctx["relative_orbit"])


@product("stator_sense", "window", needs=("rotor_spectrum", "stator_spectrum"))
def _stator_sense(ctx: Context) -> dict[str, float]:
    """The stator's lines at the rotor orbit's strongest line and at its mirror, with their
    noise: what the run's stator sense check reads (:mod:`rubexp.analysis.spin`)."""
    from rubexp.analysis.whirl import stator_sense_mm

    return stator_sense_mm(ctx["rotor_spectrum"], ctx["stator_spectrum"],
                           ctx.settings.min_whirl_hz)


@product("free_line", "window", needs=("rotor_spectrum", "speed_summary", "speed"))
def _free_line(ctx: Context) -> dict[str, float]:
    """The rotor orbit's strongest line besides its 1X: what the run checks a window judged
    out of contact against (:mod:`rubexp.analysis.free_whirl`)."""
    from rubexp.analysis.whirl import free_line

    i0, i1 = ctx.bounds
    return free_line(ctx["rotor_spectrum"], ctx["speed_summary"]["speed_hz"],
                     ctx.settings.min_whirl_hz, float(np.std(ctx["speed"].speed_hz[i0:i1])))


@product("runout", "window",
         needs=("rotor_orbit", "stator_orbit", "relative_orbit", "stretch"))
def _runout(ctx: Context) -> dict[str, Any]:
    """0-peak and peak-to-peak runouts of rotor, stator and relative orbits (mm), and
    whether they are beyond what the rig allows (``flag_implausible_runout``, the reason in
    ``implausible_runout``: :func:`rubexp.analysis.plausibility.runout_implausible`)."""
    out: dict[str, Any] = {}
    stretch = ctx["stretch"]
    for key, z in (("rotor", ctx["rotor_orbit"]), ("stator", ctx["stator_orbit"]),
                   ("relative", ctx["relative_orbit"])):
        zz = window_slice(ctx, z, None if key == "rotor" else stretch)
        r0, rpp = orbit_runout(zz) if zz is not None else (math.nan, math.nan)
        out[f"{key}_runout_mm"] = r0 * 1e3
        out[f"{key}_runout_pp_mm"] = rpp * 1e3
    out["flag_stator_unsettled"] = not stretch.settled and ctx["stator_orbit"] is not None
    why = runout_implausible(out["relative_runout_mm"] * 1e-3, out["rotor_runout_mm"] * 1e-3,
                             ctx.rig.clearance_m)
    out["flag_implausible_runout"] = why is not None
    out["implausible_runout"] = why or ""
    return out


@product("spectra", "window",
         needs=("record", "rotor_spectrum", "stator_spectrum", "relative_spectrum",
                "rotor_orbit", "stator_orbit", "relative_orbit", "stretch"))
def _spectra(ctx: Context) -> dict[str, np.ndarray]:
    """Arrays for results.h5: full spectra and orbits of rotor, stator, relative.

    In the single precision results.h5 stores them in (7 digits: plenty for plots), and
    copied out of the window's arrays, so that a record's windows hold only what is stored.
    """
    out: dict[str, np.ndarray] = {}
    f_keep = 1.5 * ctx.rig.lowpass_hz  # nothing survives the low-pass above this
    fs = ctx["record"].sample_rate_hz
    # orbits are kept at >= 8 samples per cycle of the low-pass edge (plenty for plots)
    q = max(1, int(fs // (8 * ctx.rig.lowpass_hz)))
    stretch = ctx["stretch"]
    for key in ("rotor", "stator", "relative"):
        spec = ctx[f"{key}_spectrum"]
        if spec is not None:
            keep = np.abs(spec.freq_hz) <= f_keep
            out[f"{key}_spectrum_freq_hz"] = _stored(np.asarray(spec.freq_hz)[keep])
            out[f"{key}_spectrum_amplitude_m"] = _stored(np.asarray(spec.amplitude)[keep])
        z = window_slice(ctx, ctx[f"{key}_orbit"], None if key == "rotor" else stretch)
        if z is not None:
            out[f"{key}_orbit_m"] = _stored(z[::q])
    out["orbit_sample_rate_hz"] = np.asarray(fs / q)
    return out


def _stored(a: np.ndarray) -> np.ndarray:
    """``a`` as results.h5 stores it (complex64 or float32), in an array of its own."""
    return np.array(a, dtype=np.complex64 if np.iscomplexobj(a) else np.float32)

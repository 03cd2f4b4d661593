"""The products of rubexp's processing, registered in the graph of :mod:`rubexp.pipeline.graph`.

Levels and their typed inputs (:class:`~rubexp.pipeline.graph.Context` attributes):

* run: ``ctx.rig`` (Rig), ``ctx.settings`` (ProcessSettings), ``ctx.baseline`` (Records);
* record: ``ctx.raw_record`` (Record as read);
* window: ``ctx.bounds`` ((i0, i1) sample range in the record).

Orbits are complex, in the spin frame (positive frequency = forward whirl), SI, mean removed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rubexp._validate import RecordError
from rubexp.analysis.classify import classify_regime
from rubexp.analysis.features import contact_fraction, impulsiveness, orbit_runout, rub_features
from rubexp.analysis.whirl import choose_whirl, harmonic_amplitudes_mm
from rubexp.pipeline.graph import Context, product
from rubexp.pipeline.settings import ProcessSettings

__all__ = ["Windows", "OUTPUT_PRODUCTS"]

#: What each ``--only`` output needs from the graph.
OUTPUT_PRODUCTS: dict[str, tuple[str, ...]] = {
    "speed": ("speed_summary",),
    "whirl": ("speed_summary", "whirl"),
    "runout": ("speed_summary", "runout"),
    "regime": ("speed_summary", "whirl", "runout", "regime"),
    "eccentricity": ("eccentricity",),
    "spectra": ("spectra",),
    # the regime too: the run's friction coefficient comes from its sliding windows
    "forces": ("speed_summary", "whirl", "runout", "regime", "forces", "stator_noise_floor"),
}


# --- record level -----------------------------------------------------------------------
@product("record", "record")
def _record(ctx: Context) -> Any:
    """The record after ingestion: matching digital low-pass where needed (provenance kept)."""
    from rubexp.io.ingest import prepare

    return prepare(ctx.raw_record, ctx.rig)


@product("rotor_orbit", "record", needs=("record",))
def _rotor_orbit(ctx: Context) -> np.ndarray:
    """Rotor orbit from the proximeters, spin frame, metres, mean removed."""
    from rubexp.io.ingest import spin_frame

    rec = ctx["record"]
    z = spin_frame(rec.si("prox_x"), rec.si("prox_y"), ctx.rig.spin)
    return z - z.mean()


@product("gear", "record", needs=("record",))
def _gear(ctx: Context) -> Any:
    """Gear pulses to instantaneous speed and shaft angle (with repair counts)."""
    from rubexp.signal.speed import gear_speed

    rec = ctx["record"]
    rig, st = ctx.rig, ctx.settings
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
        est = estimate_speed(g, orbit, rec.sample_rate_hz, rec.nominal_speed_hz or None,
                             n_samples=rec.n_samples, false_alarm=st.speed_false_alarm,
                             nominal_tolerance=st.speed_nominal_tolerance)
    except RecordError as exc:
        raise RecordError(exc.problem, source=rec.source, field="channels/gear",
                          expected=exc.expected) from None
    return Speed(np.asarray(est.speed_hz, dtype=float), est.source, g, est.reason,
                 float(est.confidence_cap))


@product("stator_acc", "record", needs=("record",))
def _stator_acc(ctx: Context) -> np.ndarray | None:
    """Stator acceleration, spin frame, m/s^2 (None for stator-free records)."""
    from rubexp.io.ingest import spin_frame

    rec = ctx["record"]
    if not (rec.has("acc_x") and rec.has("acc_y")):
        return None
    return spin_frame(rec.si("acc_x"), rec.si("acc_y"), ctx.rig.spin)


@product("stator_orbit", "record", needs=("record", "stator_acc", "speed", "windows"))
def _stator_orbit(ctx: Context) -> np.ndarray | None:
    """Stator displacement: steady lines integrated exactly, the rest in the frequency domain.

    A steady record is integrated whole. A ramp's lines are only steady over a window, so it
    is integrated block by block: each block of ``window_step_s`` padded on either side by
    the residual path's settling time (at least half a window), its high-pass set by the
    lowest speed in that stretch, and only the block itself kept.
    """
    acc = ctx["stator_acc"]
    if acc is None:
        return None
    rec = ctx["record"]
    st = ctx.settings
    speed = ctx["speed"].speed_hz
    if not ctx["windows"].ramp:
        return _integrate(acc, speed, rec.sample_rate_hz, st, ctx.rig.lowpass_hz)
    n = acc.shape[0]
    fs = rec.sample_rate_hz
    block = max(int(round(st.window_step_s * fs)), 1)
    out = np.empty(n, dtype=complex)
    for b0 in range(0, n, block):
        b1 = min(b0 + block, n)
        # pad by the residual path's settling time (3 periods of its high-pass) so that the
        # block kept lies where the frequency-domain integration has settled
        lowest = float(np.percentile(speed[b0:b1], 1))
        hp = max(st.highpass_fraction * lowest, 0.2)
        pad = int(round(max(0.5 * st.window_s, 3.0 / hp) * fs))
        j0, j1 = max(0, b0 - pad), min(n, b1 + pad)
        z = _integrate(acc[j0:j1], speed[j0:j1], rec.sample_rate_hz, st, ctx.rig.lowpass_hz)
        out[b0:b1] = z[b0 - j0: b1 - j0]
    return out - out.mean()


def _integrate(acc: np.ndarray, speed_hz: np.ndarray, fs: float, st: ProcessSettings,
               lowpass_hz: float) -> np.ndarray:
    from rubexp.signal.integrate_lines import double_integrate_lines

    lowest = float(np.percentile(speed_hz, 1))
    hp = max(st.highpass_fraction * lowest, 0.2)
    z = double_integrate_lines(acc, fs, highpass_hz=hp, lowpass_hz=lowpass_hz)
    return z - z.mean()


@product("relative_orbit", "record", needs=("rotor_orbit", "stator_orbit"))
def _relative_orbit(ctx: Context) -> np.ndarray | None:
    """Rotor relative to stator (the clearance is measured on this orbit)."""
    zs = ctx["stator_orbit"]
    return None if zs is None else ctx["rotor_orbit"] - zs


#: Fewest shaft revolutions a record (after settling) must hold to be analysed.
_MIN_REVOLUTIONS = 8


@dataclass(frozen=True)
class Windows:
    """Sample ranges analysed in one record, and whether the record is a ramp."""

    bounds: tuple[tuple[int, int], ...]
    ramp: bool


@product("windows", "record", needs=("record", "speed"))
def _windows(ctx: Context) -> Windows:
    """One window for a steady record (after settling); sliding windows for a ramp."""
    rec = ctx["record"]
    st = ctx.settings
    fs = rec.sample_rate_hz
    n = rec.n_samples
    i0 = min(int(round(st.settle_s * fs)), n - 1)
    sp = ctx["speed"].speed_hz[i0:]
    lo, hi = np.percentile(sp, [5, 95])
    mid = max(0.5 * (lo + hi), 1e-9)
    need_s = _MIN_REVOLUTIONS / mid
    if (n - i0) / fs < 0.98 * need_s:  # 2 % slack: a record of exactly 8 nominal turns passes
        raise RecordError(f"too short for the analysis: {(n - i0) / fs:.3g} s analysed",
                          source=rec.source, field="n_samples",
                          expected=f"at least {_MIN_REVOLUTIONS} revolutions "
                                   f"({need_s:.3g} s at {mid:.3g} Hz) after settle_s")
    is_ramp = bool((hi - lo) / mid > st.ramp_threshold) or rec.extra.get(
        "sweep_direction") == "ramp"
    if not is_ramp:
        return Windows(((i0, n),), False)
    w = int(round(st.window_s * fs))
    step = int(round(st.window_step_s * fs))
    if w >= n - i0:
        return Windows(((i0, n),), True)
    starts = range(i0, n - w + 1, step)
    return Windows(tuple((s, s + w) for s in starts), True)


# --- window level -----------------------------------------------------------------------
def _slice(ctx: Context, z: np.ndarray | None, *, trim_edges: bool = False
           ) -> np.ndarray | None:
    """The window's part of a record-level array, mean removed; with ``trim_edges`` the
    record's first and last ``edge_trim_fraction`` are left out (integration settling)."""
    if z is None:
        return None
    i0, i1 = ctx.bounds
    if trim_edges:
        n = z.shape[0]
        e = int(ctx.settings.edge_trim_fraction * n)
        lo, hi = max(i0, e), min(i1, n - e)
        if hi - lo >= 0.5 * (i1 - i0):
            i0, i1 = lo, hi
    zz = z[i0:i1]
    return zz - zz.mean()


@product("speed_summary", "window", needs=("record", "speed"))
def _speed_summary(ctx: Context) -> dict[str, Any]:
    """Mean speed over the window and the gear's report."""
    sp = ctx["speed"]
    i0, i1 = ctx.bounds
    g = sp.gear
    return {
        "speed_hz": float(np.mean(sp.speed_hz[i0:i1])),
        "speed_source": sp.source,
        "gear_pulses": int(getattr(g, "n_pulses", 0)),
        "gear_missing_filled": int(getattr(g, "n_missing_filled", 0)),
        "gear_spurious_removed": int(getattr(g, "n_spurious_removed", 0)),
        "flag_gear_unusable": sp.source != "gear",
        "gear_reason": sp.reason,
        "gear_absolute_phase": bool(getattr(g, "absolute_phase", False)) and g.usable,
        "speed_confidence_cap": sp.confidence_cap,
    }


def _spectrum(ctx: Context, z: np.ndarray | None) -> Any:
    from rubexp.signal.spectrum import full_spectrum

    zz = _slice(ctx, z)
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


@product("whirl", "window", needs=("record", "rotor_spectrum", "speed_summary"))
def _whirl(ctx: Context) -> dict[str, Any]:
    """Dominant whirl (signed), its directivity, the 1X and the X/3, X/2, 2X, 3X lines."""
    spec = ctx["rotor_spectrum"]
    speed = ctx["speed_summary"]["speed_hz"]
    st = ctx.settings
    peak = choose_whirl(spec, speed, ctx.rig.clearance_m, min_whirl_hz=st.min_whirl_hz,
                        min_clearance_fraction=st.whirl_min_clearance_fraction).peak
    row = {
        "whirl_hz": float(peak.whirl_hz),
        "whirl_amplitude_mm": float(peak.amplitude) * 1e3,
        "directivity": float(peak.directivity),
        "whirl_ratio": float(peak.whirl_hz / speed) if speed > 0 else math.nan,
    }
    row.update(harmonic_amplitudes_mm(spec, speed, ctx["record"].sample_rate_hz))
    return row


@product("runout", "window", needs=("rotor_orbit", "stator_orbit", "relative_orbit"))
def _runout(ctx: Context) -> dict[str, Any]:
    """0-peak and peak-to-peak runouts of rotor, stator and relative orbits (mm)."""
    out: dict[str, Any] = {}
    for key, z in (("rotor", ctx["rotor_orbit"]), ("stator", ctx["stator_orbit"]),
                   ("relative", ctx["relative_orbit"])):
        zz = _slice(ctx, z, trim_edges=key != "rotor")
        r0, rpp = orbit_runout(zz) if zz is not None else (math.nan, math.nan)
        out[f"{key}_runout_mm"] = r0 * 1e3
        out[f"{key}_runout_pp_mm"] = rpp * 1e3
    return out


@product("features", "window",
         needs=("whirl", "runout", "speed_summary", "relative_orbit", "stator_acc"))
def _features(ctx: Context) -> Any:
    """The classifier's features for this window."""
    rig = ctx.rig
    st = ctx.settings
    w, ro, sp = ctx["whirl"], ctx["runout"], ctx["speed_summary"]
    zr = _slice(ctx, ctx["relative_orbit"], trim_edges=True)
    acc = _slice(ctx, ctx["stator_acc"])
    return rub_features(
        speed_hz=sp["speed_hz"], whirl_hz=w["whirl_hz"], directivity=w["directivity"],
        rotor_runout_m=ro["rotor_runout_mm"] * 1e-3,
        stator_runout_m=ro["stator_runout_mm"] * 1e-3,
        relative_runout_m=ro["relative_runout_mm"] * 1e-3,
        contact_frac=(contact_fraction(zr, rig.clearance_m, st.contact_margin)
                      if zr is not None else math.nan),
        stator_impulsiveness=impulsiveness(acc) if acc is not None else math.nan,
        clearance_m=rig.clearance_m, contact_radius_m=rig.contact_radius_m)


@product("regime", "window", needs=("features", "speed_summary"))
def _regime(ctx: Context) -> dict[str, Any]:
    """Rub regime with its confidence, reasons and the features behind it.

    The confidence is capped by what the speed rests on (a nominal speed is a set point, not
    a measurement: see :data:`rubexp.signal.speed_estimate.CONFIDENCE_CAP`).
    """
    f = ctx["features"]
    d = classify_regime(f)
    cap = float(ctx["speed_summary"]["speed_confidence_cap"])
    reasons = list(d.reasons)
    if d.confidence > cap:
        reasons.append(f"confidence capped at {cap:g}: speed from "
                       f"{ctx['speed_summary']['speed_source']}")
    row = {"regime": d.regime, "confidence": min(d.confidence, cap),
           "reasons": "; ".join(reasons)}
    row.update({f"feature_{k}": v for k, v in f.to_dict().items()
                if k not in ("speed_hz", "whirl_hz")})
    return row


@product("spectra", "window",
         needs=("record", "rotor_spectrum", "stator_spectrum", "relative_spectrum",
                "rotor_orbit", "stator_orbit", "relative_orbit"))
def _spectra(ctx: Context) -> dict[str, np.ndarray]:
    """Arrays for results.h5: full spectra and orbits of rotor, stator, relative."""
    out: dict[str, np.ndarray] = {}
    f_keep = 1.5 * ctx.rig.lowpass_hz  # nothing survives the low-pass above this
    fs = ctx["record"].sample_rate_hz
    # orbits are kept at >= 8 samples per cycle of the low-pass edge (plenty for plots)
    q = max(1, int(fs // (8 * ctx.rig.lowpass_hz)))
    for key in ("rotor", "stator", "relative"):
        spec = ctx[f"{key}_spectrum"]
        if spec is not None:
            keep = np.abs(spec.freq_hz) <= f_keep
            out[f"{key}_spectrum_freq_hz"] = np.asarray(spec.freq_hz)[keep]
            out[f"{key}_spectrum_amplitude_m"] = np.asarray(spec.amplitude)[keep]
        z = _slice(ctx, ctx[f"{key}_orbit"], trim_edges=key != "rotor")
        if z is not None:
            out[f"{key}_orbit_m"] = z[::q]
    out["orbit_sample_rate_hz"] = np.asarray(fs / q)
    return out


# --- run level --------------------------------------------------------------------------
@dataclass(frozen=True)
class EccentricityResult:
    """Eccentricity used for the run, where it came from, and the fit behind it."""

    eccentricity_m: float | None
    source: str  # "baseline_fit", "rig" or "none"
    fit: Any
    speeds_hz: tuple[float, ...] = ()
    vectors_m: tuple[complex, ...] = ()
    failures: tuple[tuple[str, str], ...] = ()
    warnings: tuple[tuple[str, str], ...] = ()


@product("eccentricity", "run")
def _eccentricity(ctx: Context) -> EccentricityResult:
    """Rotor eccentricity from stator-free baseline records (Jeffcott fit), else rig.toml."""
    from rubexp._validate import RubexpError
    from rubexp.analysis.eccentricity import fit_jeffcott
    from rubexp.analysis.phase import align_baseline_vectors

    rig = ctx.rig
    st = ctx.settings
    baseline = ctx.baseline
    failures: list[tuple[str, str]] = []
    warnings: list[tuple[str, str]] = []
    if st.use_baseline_eccentricity and len(baseline) >= 4:
        points = []
        for rec in baseline:
            try:
                points.append(baseline_point(Context("record", ctx, raw_record=rec)))
            except RubexpError as exc:
                failures.append((rec.source, str(exc)))
        speeds, vecs, left_out = align_baseline_vectors(points, rig.gear_teeth)
        warnings.extend(left_out)
        if len(speeds) >= 4:
            try:
                fit = fit_jeffcott(np.asarray(speeds), np.asarray(vecs))
                return EccentricityResult(float(fit.eccentricity_m), "baseline_fit", fit,
                                          tuple(speeds), tuple(vecs), tuple(failures),
                                          tuple(warnings))
            except (RubexpError, ValueError, RuntimeError) as exc:
                warnings.append(("baseline", f"Jeffcott fit failed: {exc}"))
        else:
            warnings.append(("baseline", f"only {len(speeds)} usable baseline records: "
                             "eccentricity not fitted"))
    src = "rig" if rig.eccentricity_m is not None else "none"
    return EccentricityResult(rig.eccentricity_m, src, None, failures=tuple(failures),
                              warnings=tuple(warnings))


def baseline_point(rctx: Context) -> Any:
    """The 1X vector of one stator-free record (a record context), low-pass corrected.

    Raises
    ------
    RubexpError
        When the record cannot be read, or its gear gives no shaft angle.
    """
    from rubexp._validate import RecordError
    from rubexp.analysis.phase import BaselinePoint, synchronous_vector_corrected

    rec = rctx.raw_record
    speed = rctx.get("speed")
    z = rctx.get("rotor_orbit")
    if speed.source != "gear":
        raise RecordError("gear unusable: no shaft angle for the 1X vector", source=rec.source,
                          field="channels/gear")
    g = speed.gear
    rig = rctx.rig
    f1 = float(np.mean(speed.speed_hz))
    v = synchronous_vector_corrected(z, np.asarray(g.shaft_angle_rad), f1, rig.lowpass_hz,
                                     rig.effective_lowpass_order)
    return BaselinePoint(rec.source, f1, v, np.asarray(g.pulse_times_s), bool(g.absolute_phase))

"""Window-level products of the regime: the relative orbit's lines, the whirl, the contact,
the features and the regime (the rules are in :mod:`rubexp.analysis.classify`).

The whirl is the motion that spans the clearance: with a stator measured it is the strongest
line of the *relative* orbit (corrected for the acquisition's low-pass), so a large common
motion of rotor and stator (a ringing coupled mode) cannot pass for it; without one, the
rotor's (:func:`rubexp.analysis.whirl.choose_whirl`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from rubexp.analysis.classify import classify_regime
from rubexp.analysis.contact import (
    CALIBRATION_TOLERANCE,
    ContactState,
    RadiusStats,
    judge_contact,
    radius_stats,
)
from rubexp.analysis.features import RubFeatures, impulsiveness
from rubexp.analysis.kinematics import (
    K_SIGMA,
    AngularRate,
    OrbitLines,
    angular_rate,
    block_rates,
    corner_tolerance_term,
    lowband_noise,
    noise_path_factor,
    orbit_lines,
    slip_estimate,
    undo_acquisition_over,
    white_floor,
)
from rubexp.analysis.whirl import (
    at_mains,
    choose_whirl,
    harmonic_amplitudes_mm,
    line_noise_mm,
)
from rubexp.pipeline.graph import Context, product
from rubexp.pipeline.products.window import window_slice

__all__: list[str] = []

Gain = Callable[[np.ndarray], np.ndarray]
Response = Callable[[np.ndarray], np.ndarray]


@product("acquisition_response", "record", needs=("record",))
def _acquisition_response(ctx: Context) -> Response:
    """Complex response of the acquisition at signed ``f``: the rig's analog low-pass, times
    the matching zero-phase digital low-pass (real, ``|H|^2``) when ingestion applied one."""
    from rubexp.signal.filters import analog_lowpass_response, zero_phase_lowpass_gain

    rec = ctx["record"]
    rig = ctx.rig
    fs = rec.sample_rate_hz
    applied_hz, applied_order = rec.lowpass_applied_hz, rec.lowpass_applied_order

    def response(f: np.ndarray) -> np.ndarray:
        h = analog_lowpass_response(f, rig.lowpass_hz, rig.effective_lowpass_order)
        if applied_hz is not None:
            h = h * zero_phase_lowpass_gain(f, fs, applied_hz,
                                            int(applied_order or rig.effective_lowpass_order))
        return np.asarray(h, dtype=np.complex128)

    return response


@product("acquisition_gain", "record", needs=("acquisition_response",))
def _acquisition_gain(ctx: Context) -> Gain:
    """Magnitude of :func:`_acquisition_response` at ``|f|``."""
    response = ctx["acquisition_response"]

    def gain(f: np.ndarray) -> np.ndarray:
        return np.asarray(np.abs(response(np.abs(f))), dtype=float)

    return gain


@product("relative_lines", "window",
         needs=("record", "relative_orbit", "stretch", "acquisition_gain", "speed_summary",
                "stator_parts", "rotor_orbit", "windows"))
def _relative_lines(ctx: Context) -> OrbitLines | None:
    """The strongest lines of the relative orbit over the settled stretch, gain-corrected.

    Searched from the stator integration's high-pass (below it the stator is not measured)
    up to the low-pass's taper (1.25 ``lowpass_hz``).
    """
    z = relative_stretch(ctx)
    if z is None:
        return None
    st = ctx.settings
    speed = ctx["speed_summary"]["speed_hz"]
    f_min = max(st.min_whirl_hz, st.highpass_fraction * speed)
    fs = ctx["record"].sample_rate_hz
    return orbit_lines(z, fs, f_min_hz=f_min, f_max_hz=1.25 * ctx.rig.lowpass_hz,
                       gain=ctx["acquisition_gain"])


def _direction(lines: OrbitLines, k: int) -> tuple[float, float]:
    """Directivity of line ``k`` and ``|F - B|`` in standard uncertainties."""
    a = abs(complex(lines.amp_m[k]))
    b, sb = lines.counter_line(k)
    fwd, bwd = (a, abs(b)) if lines.freq_hz[k] > 0 else (abs(b), a)
    total = fwd + bwd
    sig = math.hypot(float(lines.sigma_amp_m[k]), sb)
    return ((fwd - bwd) / total if total > 0 else 0.0,
            abs(fwd - bwd) / sig if sig > 0 else math.inf)


@product("contact_rate", "window", needs=("record", "contact_orbit"))
def _contact_rate(ctx: Context) -> AngularRate | None:
    """The relative orbit's mean angular rate and median radius over the settled stretch
    (:func:`~rubexp.analysis.kinematics.angular_rate`): where the rotor is at the bore, the
    rate at which the contact point travels round it."""
    z = ctx["contact_orbit"]
    if z is None:
        return None
    return angular_rate(z, ctx["record"].sample_rate_hz, ctx.rig.lowpass_hz)


def _contact_point_rate(ctx: Context, line_hz: float, line_sigma_hz: float, duration_s: float
                        ) -> tuple[float, float] | None:
    """The rate at which the contact point turns round the bore (the relative orbit's mean
    angular rate over the stretch, :func:`~rubexp.analysis.kinematics.angular_rate`), when
    the whirl line ``line_hz`` lies outside the interquartile range of the orbit's angular
    rates over blocks of two shaft revolutions by more than ``K_SIGMA`` joint uncertainties
    and one frequency bin: that line is then not the motion at the clearance. None when it
    is (or the rate is not defined)."""
    z = ctx["contact_orbit"]
    ar = ctx["contact_rate"]
    speed = ctx["speed_summary"]["speed_hz"]
    if z is None or ar is None or not speed > 0 or not math.isfinite(ar.whirl_hz):
        return None
    fs = ctx["record"].sample_rate_hz
    rates = block_rates(z, fs, int(2.0 * fs / speed))
    if rates.size < 3:
        return None
    q25, q75 = (float(v) for v in np.percentile(rates, [25, 75]))
    apart = max(q25 - line_hz, line_hz - q75, 0.0)
    if apart <= max(K_SIGMA * math.hypot(line_sigma_hz, ar.sigma_hz), 1.0 / duration_s):
        return None
    return float(ar.whirl_hz), float(ar.sigma_hz)


def _rate_direction(z: np.ndarray, fs: float, whirl_hz: float) -> float:
    """Directivity ``(F - B) / (F + B)`` of the orbit ``z`` at ``+-|whirl_hz|`` (least-squares
    amplitudes of the two lines: the unwindowed full spectrum)."""
    from rubexp.signal.spectrum import full_spectrum

    spec = full_spectrum(z, fs, window="boxcar", remove_mean=False)
    fwd, bwd = spec.forward(whirl_hz), spec.backward(whirl_hz)
    return (fwd - bwd) / (fwd + bwd) if fwd + bwd > 0 else 0.0


@product("whirl", "window", needs=("record", "rotor_spectrum", "speed_summary",
                                   "relative_lines", "contact", "contact_orbit",
                                   "contact_rate", "rotor_orbit", "stretch", "windows",
                                   "relative_orbit", "stator_parts"))
def _whirl(ctx: Context) -> dict[str, Any]:
    """The whirl (signed) with its uncertainty and directivity; the rotor's line at the whirl
    (``rotor_whirl_line_mm``); the 1X and the X/3, X/2, 2X and 3X lines of the rotor.

    From the relative orbit when the rotor reaches the clearance: its strongest line, unless
    that line is not the motion that carries the contact round the bore
    (:func:`_contact_point_rate`: an impact-driven partial rub can ring a coupled mode louder
    than it whirls); the whirl is then the contact point's rate (``whirl_source = "rate"``).
    When the rotor never reaches the clearance (or no stator is measured) from the rotor
    orbit, which the proximeters measure without the stator integration's noise, unless the
    relative orbit's whirl line is one the stator carries and the rotor does not
    (:func:`_free_relative_line`: a stator ringing at its natural frequency opens and closes
    the gap as much as the rotor's motion does).
    """
    spec = ctx["rotor_spectrum"]
    speed = ctx["speed_summary"]["speed_hz"]
    st = ctx.settings
    lines = ctx["relative_lines"]
    contact = ctx["contact"]
    if lines is not None and len(lines) and contact is not None and contact.state.state != "none":
        k = lines.whirl_index()
        whirl = float(lines.freq_hz[k])
        sigma = lines.sigma_freq_hz(k)
        directivity, dz = _direction(lines, k)
        row = {"whirl_hz": whirl, "whirl_sigma_hz": sigma,
               "whirl_amplitude_mm": abs(complex(lines.amp_m[k])) * 1e3,
               "directivity": directivity, "direction_z": dz, "whirl_source": "relative"}
        rate = _contact_point_rate(ctx, whirl, sigma, lines.duration_s)
        if rate is not None:
            z = ctx["contact_orbit"]
            row.update(whirl_hz=rate[0], whirl_sigma_hz=rate[1],
                       whirl_amplitude_mm=float(np.median(np.abs(z))) * 1e3,
                       directivity=_rate_direction(z, ctx["record"].sample_rate_hz, rate[0]),
                       direction_z=math.nan, whirl_source="rate")
            whirl = rate[0]
    else:
        peak = choose_whirl(spec, speed, ctx.rig.clearance_m, min_whirl_hz=st.min_whirl_hz,
                            min_clearance_fraction=st.whirl_min_clearance_fraction,
                            out_of_contact=contact is not None and contact.state.state == "none"
                            ).peak
        whirl = float(peak.whirl_hz)
        row = {"whirl_hz": whirl, "whirl_sigma_hz": spec.bin_hz / math.sqrt(12.0),
               "whirl_amplitude_mm": float(peak.amplitude) * 1e3,
               "directivity": float(peak.directivity), "direction_z": math.nan,
               "whirl_source": "rotor"}
        free = _free_relative_line(ctx, lines, contact)
        if free is not None and abs(float(lines.freq_hz[free[0]]) - whirl) > 1.0 / lines.duration_s:
            # the stator carries a line the rotor does not: the gap opens and closes with it
            k, sig = free
            whirl = float(lines.freq_hz[k])
            amp = abs(complex(lines.amp_m[k]))
            directivity, dz = _direction(lines, k)
            row = {"whirl_hz": whirl, "whirl_sigma_hz": lines.sigma_freq_hz(k, sig),
                   "whirl_amplitude_mm": amp * 1e3, "directivity": directivity,
                   "direction_z": dz, "whirl_source": "relative"}
    row["whirl_ratio"] = whirl / speed if speed > 0 else math.nan
    # the rotor orbit's own line at the whirl (the relative orbit's line is at the clearance)
    row["rotor_whirl_line_mm"] = abs(complex(spec.line(whirl))) * 1e3
    row.update(harmonic_amplitudes_mm(spec, speed, ctx["record"].sample_rate_hz))
    row["x1_sigma_mm"] = line_noise_mm(spec, speed)  # for the run's spin check
    return row


def _free_line_sigma(ctx: Context, lines: OrbitLines, contact: WindowContact, k: int) -> float:
    """Standard uncertainty of line ``k``'s amplitude with the stator's integrated
    accelerometer noise at its frequency: a line of white acceleration noise (per-sample
    floor ``a``) fitted over ``N`` samples has amplitude ``a / sqrt(N)``, integrated exactly
    ``/ (2 pi f)^2`` and gain-corrected. The residual's floor beside a line holds none of it
    below the residual path's high-pass (nor any where the stator is its lines alone)."""
    n = max(lines.duration_s * ctx["record"].sample_rate_hz, 1.0)
    w2 = (2 * math.pi * float(lines.freq_hz[k])) ** 2
    g = max(float(lines.gain[k]), 1e-12)
    stator = contact.acc_floor / (math.sqrt(n) * w2 * g)
    return math.hypot(float(lines.sigma_amp_m[k]), stator)


def _free_relative_line(ctx: Context, lines: OrbitLines | None,
                        contact: WindowContact | None) -> tuple[int, float] | None:
    """Away from the clearance, the relative orbit's whirl line where it is the stator's: the
    strongest line that stands ``K_SIGMA`` above its noise with the stator's integrated
    noise in it (:func:`_free_line_sigma`), when the stator's own motion at that frequency
    stands ``K_SIGMA`` above that integrated noise too (a line the rotor orbit carries, such
    as the proximeters' runout, is the rotor's whatever the stator does). Returns the line's
    index and amplitude uncertainty, else None."""
    from rubexp.signal.spectrum import full_spectrum

    if lines is None or contact is None or not len(lines):
        return None
    for k in range(len(lines)):  # the first line above its noise (the others not needed)
        if at_mains(float(lines.freq_hz[k]), 1.0 / lines.duration_s) and abs(complex(
                lines.amp_m[k])) < ctx.settings.whirl_min_clearance_fraction * ctx.rig.clearance_m:
            continue  # the cables' mains hum on the accelerometers, no stator motion
        sig = _free_line_sigma(ctx, lines, contact, k)
        if abs(complex(lines.amp_m[k])) >= K_SIGMA * sig:
            break
    else:
        return None
    rotor, rel = window_slice(ctx, ctx["rotor_orbit"], ctx["stretch"]), relative_stretch(ctx)
    if rotor is None or rel is None:
        return None
    stator = full_spectrum(rotor - rel, ctx["record"].sample_rate_hz, window="hann")
    amp = abs(complex(stator.line(float(lines.freq_hz[k]))))
    # Hann's noise gain is 1.5 / N against a plain fit's 1 / N
    if amp / max(float(lines.gain[k]), 1e-12) >= K_SIGMA * math.sqrt(1.5) * sig:
        return k, sig
    return None


class NoiseParts(NamedTuple):
    """A window's radius noise parts, as :class:`WindowContact` stores them."""

    white_m: float
    lowband_m: float
    acc_floor: float
    path_factor: float
    stator_noise: bool


@dataclass(frozen=True)
class WindowContact:
    """A window's contact: the radius statistics, the parts of its noise, and the judgement
    with this record's own noise (the run's pass may judge again with the run's accelerometer
    floor: :mod:`rubexp.pipeline.regime_pass`)."""

    stats: RadiusStats
    white_m: float
    lowband_m: float
    acc_floor: float  # the accelerometer's white floor in this window (m/s^2 per sample)
    path_factor: float  # rms displacement per unit of it through the residual path
    stator_noise: bool  # whether the residual path is part of the relative orbit
    state: ContactState
    #: the calibration's share of the radius error: CALIBRATION_TOLERANCE of the stator's rms
    #: motion less its line at the whirl (m)
    scale_m: float = 0.0

    def sigma(self, acc_floor: float | None = None) -> float:
        """The per-sample radius uncertainty with the accelerometer floor ``acc_floor``."""
        if not self.stator_noise:
            return self.white_m
        a = self.acc_floor if acc_floor is None else min(self.acc_floor, acc_floor)
        return math.hypot(self.white_m, min(self.lowband_m, self.path_factor * a))

    def arrays(self) -> dict[str, np.ndarray]:
        """What the run's pass needs, as arrays (stored with the window's other arrays)."""
        return {"contact_quantiles_m": self.stats.quantiles_m,
                "contact_block_low_m": self.stats.block_low_m,
                "contact_block_high_m": self.stats.block_high_m,
                "contact_noise": np.array([self.white_m, self.lowband_m, self.acc_floor,
                                           self.path_factor, float(self.stator_noise)]),
                "contact_scale_sigma_m": np.array([self.scale_m])}

    @staticmethod
    def scale_sigma(a: Mapping[str, np.ndarray]) -> float:
        """The calibration's share of the radius error back from :meth:`arrays` (0 where it
        was not stored)."""
        v = a.get("contact_scale_sigma_m")
        return float(np.asarray(v).ravel()[0]) if v is not None else 0.0

    @staticmethod
    def noise_parts(a: Mapping[str, np.ndarray]) -> NoiseParts:
        """The noise parts back from :meth:`arrays`, by name."""
        white, lowband, acc, path, use = (float(v) for v in np.asarray(a["contact_noise"]))
        return NoiseParts(white, lowband, acc, path, bool(use))

    @classmethod
    def from_arrays(cls, a: Mapping[str, np.ndarray]) -> tuple[RadiusStats, np.ndarray]:
        """The statistics and the noise parts back from :meth:`arrays`."""
        return (RadiusStats(np.asarray(a["contact_quantiles_m"], dtype=float),
                            np.asarray(a["contact_block_low_m"], dtype=float),
                            np.asarray(a["contact_block_high_m"], dtype=float)),
                np.asarray(a["contact_noise"], dtype=float))


def _unsteady_rms(z: np.ndarray, fs: float, f_hz: float) -> float:
    """The rms of ``z`` less its mean and its line at ``f_hz`` (least squares): the part of a
    body's motion that moves a relative orbit's radius when the body's scale is off (a steady
    circle at the whirl only shifts the radius by a constant)."""
    t = np.arange(z.shape[0]) / fs
    e = np.exp(2j * math.pi * f_hz * t)
    d = z - z.mean()
    d = d - np.vdot(e, d) / e.shape[0] * e
    return float(np.sqrt(np.mean(np.abs(d) ** 2)))


@product("contact", "window", needs=("record", "contact_orbit", "relative_lines",
                                     "stator_parts", "stretch", "speed", "speed_summary",
                                     "windows", "rotor_orbit"))
def _contact(ctx: Context) -> WindowContact | None:
    """The relative orbit against the clearance, block by block.

    The orbit is first freed of the acquisition's low-pass (its phase bends the orbit: see
    :func:`rubexp.analysis.kinematics.undo_acquisition`). The per-sample uncertainty is the
    white noise floor of the relative orbit's residual (above its lines, below the low-pass
    corner) and the integrated accelerometer noise of the stator's residual path (the
    smaller of its low-band estimate and the accelerometer's white floor carried through the
    integration, :func:`rubexp.analysis.kinematics.lowband_noise`). Blocks are two shaft
    revolutions or more (:func:`rubexp.analysis.contact.judge_contact`).
    """
    stretch = ctx["stretch"]
    z = ctx["contact_orbit"]
    lines = ctx["relative_lines"]
    if z is None or lines is None:
        return None
    rig = ctx.rig
    fs = ctx["record"].sample_rate_hz
    rho = np.abs(z)
    top = float(np.max(np.abs(lines.freq_hz))) if len(lines) else 0.0
    lp = rig.lowpass_hz
    f_lo = min(max(1.2 * top, 0.5 * lp), 0.8 * lp)
    white = white_floor(lines.residual, fs, f_lo, min(0.9 * lp, 0.45 * fs))
    parts = ctx["stator_parts"]
    # the residual path's high-pass where this window was integrated: a steady record's own,
    # a ramp's block by block at the lowest speed around the window
    hp = parts.residual_highpass_hz
    if ctx["windows"].ramp:
        i0, i1 = ctx.bounds
        hp = max(ctx.settings.residual_highpass_fraction
                 * float(np.percentile(ctx["speed"].speed_hz[i0:i1], 1)), 0.2)
    sl = slice(stretch.i0, stretch.i1)
    use = bool(stretch.settled or ctx["windows"].ramp)
    lowband = lowband_noise(parts.residual[sl], fs, hp, lp, rotor=ctx["rotor_orbit"][sl])
    acc_floor = white_floor(parts.acc_residual[sl], fs, 0.6 * lp, min(0.9 * lp, 0.45 * fs))
    speed = max(ctx["speed_summary"]["speed_hz"], 1e-9)
    stats = radius_stats(rho, int(2.0 * fs / speed))
    scale = CALIBRATION_TOLERANCE * _unsteady_rms(parts.total[sl], fs,
                                                  float(lines.freq_hz[0]) if len(lines) else 0.0)
    wc = WindowContact(stats, white, lowband, acc_floor, noise_path_factor(fs, hp, lp), use,
                       ContactState(0.0, 0.0, 0.0, 0.0, 0.0, "", 0.0, np.zeros(0, bool)),
                       scale)
    state = judge_contact(stats, rig.clearance_m, wc.sigma(),
                          clearance_tolerance=ctx.settings.clearance_tolerance,
                          scale_sigma_m=scale)
    return dataclasses.replace(wc, state=dataclasses.replace(state, mask=rho >= state.threshold_m))


def relative_stretch(ctx: Context) -> np.ndarray | None:
    """The relative orbit over the window's stretch for the stator quantities.

    Where the record is too short for the stator integration's residual path to settle, its
    error would be as large as what it holds: the stator is then its steady lines alone
    (integrated exactly, with no settling), and what is not a steady line is left out.
    """
    src = relative_source(ctx)
    return None if src is None else window_slice(ctx, src, ctx["stretch"])


def relative_source(ctx: Context) -> np.ndarray | None:
    """The record-level relative orbit a window's stretch is cut from: the measured one where
    the stator integration has settled (and for ramps), else the rotor orbit less the
    stator's steady lines (see :func:`relative_stretch`)."""
    if ctx["stretch"].settled or ctx["windows"].ramp:  # a ramp's lines are not steady over it
        return ctx["relative_orbit"]
    parts = ctx["stator_parts"]
    return None if parts is None else ctx["rotor_orbit"] - parts.steady


@product("contact_orbit", "window", needs=("record", "relative_orbit", "stretch",
                                           "acquisition_response", "stator_parts",
                                           "rotor_orbit", "windows"))
def _contact_orbit(ctx: Context) -> np.ndarray | None:
    """The relative orbit over the settled stretch, freed of the acquisition's low-pass
    (:func:`~rubexp.analysis.kinematics.undo_acquisition_over`: with tapered orbit on either
    side, so that the stretch's ends do not ring)."""
    src = relative_source(ctx)
    if src is None:
        return None
    stretch = ctx["stretch"]
    return undo_acquisition_over(src, stretch.i0, stretch.i1, ctx["record"].sample_rate_hz,
                                 ctx["acquisition_response"])


def _stretch_speed_hz(ctx: Context) -> float:
    """Mean shaft speed over the window's settled stretch (``speed_summary`` takes the
    window's)."""
    stretch = ctx["stretch"]
    return float(np.mean(ctx["speed"].speed_hz[stretch.i0:stretch.i1]))


@product("features", "window",
         needs=("record", "whirl", "runout", "speed_summary", "contact", "relative_lines",
                "stator_acc", "contact_rate", "speed", "stretch"))
def _features(ctx: Context) -> RubFeatures:
    """The classifier's features for this window."""
    rig = ctx.rig
    st = ctx.settings
    w, ro, sp = ctx["whirl"], ctx["runout"], ctx["speed_summary"]
    wc = ctx["contact"]
    c = wc.state if wc is not None else None
    lines = ctx["relative_lines"]
    acc = window_slice(ctx, ctx["stator_acc"])
    C = rig.clearance_m
    speed, whirl = sp["speed_hz"], w["whirl_hz"]
    nan = math.nan
    slip = sigma_slip = radius = rate = rate_sigma = nan
    if lines is not None and len(lines):
        radius = lines.coherent_radius_m
    ar = ctx["contact_rate"]
    if c is not None and ar is not None:
        # were the orbit at the bore all the time, its mean angular rate and median radius are
        # exact for any variation of the whirl (a chirp in a run-up, stick-slip): the slip
        if math.isfinite(ar.whirl_hz) and ar.whirl_hz * whirl > 0:
            rate, rate_sigma = ar.whirl_hz, ar.sigma_hz
            if c.state == "full":
                radius = ar.radius_m
            if ar.whirl_hz < 0:
                # the shaft speed over the same samples as the rate (a ramp's stretch may be
                # a part of its window: the window's mean speed made a rolling window at the
                # record's end slip by 2.3 %)
                est = slip_estimate(
                    ar.whirl_hz, ar.sigma_hz, ar.radius_m, ar.sigma_radius_m,
                    _stretch_speed_hz(ctx),
                    rig.contact_radius_m, contact_radius_tolerance=st.contact_radius_tolerance,
                    corner_term=corner_tolerance_term(ar.whirl_hz, rig.lowpass_hz,
                                                      rig.effective_lowpass_order))
                slip, sigma_slip = est.slip, est.sigma
    return RubFeatures(
        speed_hz=float(speed), whirl_hz=float(whirl), whirl_sigma_hz=float(w["whirl_sigma_hz"]),
        whirl_ratio=float(whirl / speed) if speed > 0 else nan,
        rate_whirl_hz=rate, rate_whirl_sigma_hz=rate_sigma,
        directivity=float(w["directivity"]),
        direction_z=float(w["direction_z"]), relative_radius_ratio=radius / C,
        contact_fraction=c.fraction if c else nan,
        contact_threshold_ratio=c.threshold_m / C if c else nan,
        contact_low_ratio=c.low_m / C if c else nan,
        contact_high_ratio=c.high_m / C if c else nan,
        noise_ratio=c.sigma_rho_m / C if c else nan,
        contact_state=c.state if c else "", contact_confidence=c.confidence if c else nan,
        contact_consistency=c.consistency if c else nan,
        slip=slip, slip_sigma=sigma_slip, rolling_ratio=1.0 - slip,
        stator_impulsiveness=impulsiveness(acc) if acc is not None else nan,
        stator_to_rotor=(ro["stator_runout_mm"] / ro["rotor_runout_mm"]
                         if ro["rotor_runout_mm"] > 0 else nan))


@product("regime", "window", needs=("features",))
def _regime(ctx: Context) -> dict[str, Any]:
    """Rub regime from the kinematics, with its confidence, reasons and the features behind
    it: the window's first verdict, which :mod:`rubexp.pipeline.verdict` completes (the caps
    of what the speed rests on, :data:`rubexp.signal.speed_estimate.CONFIDENCE_CAP`, of the
    record's quality and of the run's checks)."""
    f = ctx["features"]
    d = classify_regime(f)
    row: dict[str, Any] = {"regime": d.regime, "confidence": d.confidence,
                           "reasons": "; ".join(d.reasons)}
    row.update(f.columns())
    return row

"""Which line of an orbit's full spectrum is the whirl, and the harmonic family beside it.

Pure functions of spectra (:class:`rubexp.signal.spectrum.FullSpectrum`) and scalars.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rubexp._validate import RubexpError
from rubexp.analysis.kinematics import K_SIGMA, line_frequency_sigma_hz
from rubexp.signal.mains import MAINS_HZ, MAINS_TOLERANCE

__all__ = ["HARMONIC_ORDERS", "WhirlChoice", "choose_whirl", "harmonic_amplitudes_mm",
           "line_noise_mm", "stator_sense_mm", "FREE_LINE_COLUMNS", "free_line", "MAINS_HZ",
           "MAINS_TOLERANCE", "at_mains"]

#: Harmonic orders reported beside the 1X: label used in column names, order of the speed.
HARMONIC_ORDERS: tuple[tuple[str, float], ...] = (
    ("1", 1.0), ("1_3", 1 / 3), ("1_2", 0.5), ("2", 2.0), ("3", 3.0))


#: Runout lines (2X, 3X ...) passed over at most when choosing an out-of-contact whirl.
_MAX_RUNOUT_LINES = 8


@dataclass(frozen=True)
class WhirlChoice:
    """The whirl line chosen, and why."""

    peak: Any  # WhirlPeak
    reason: str




def at_mains(f_hz: float, bin_hz: float = 0.0) -> bool:
    """Whether ``|f_hz|`` is a mains frequency (within its tolerance and half a bin): the
    hum a lab's cables pick up, no motion."""
    return any(abs(abs(f_hz) - m) <= MAINS_TOLERANCE * m + 0.5 * bin_hz for m in MAINS_HZ)


def choose_whirl(spec: Any, speed_hz: float, clearance_m: float, *, min_whirl_hz: float,
                 min_clearance_fraction: float, out_of_contact: bool = False) -> WhirlChoice:
    """The whirl of a rotor orbit: its strongest line, unless that is the 1X and a
    non-synchronous line spans at least ``min_clearance_fraction`` of the clearance.

    Out of contact (``out_of_contact``: the stator is measured and the rotor never reaches
    the clearance) a line within half a bin of a whole multiple of the speed from 2X up is
    passed over. A rotor that touches nothing responds at 1X to its unbalance (and at its
    natural frequencies when disturbed); what its probes show at 2X, 3X ... is mostly their
    track's runout (mechanical and electrical), which is the same at every speed and so
    rivals the motion at slow roll. Two probes 90 degrees apart see an n-lobed track as a
    line at +-nX (n even) or as a circle at +nX or -nX (n odd, the sense alternating with n):
    a pattern turning with the shaft, not a whirl of the rotor about its centre. So is a line
    at the mains frequency (:func:`at_mains`, not a multiple of the speed) smaller than
    ``min_clearance_fraction`` of the clearance: the cables' hum.
    In contact they stay candidates: a rolling whirl at -(a/C) X falls on a multiple when a/C
    is whole.

    Parameters
    ----------
    spec : FullSpectrum
        The rotor orbit's full spectrum (spin frame).
    speed_hz : float
        Mean shaft speed (Hz).
    clearance_m : float
        Radial clearance ``C``.
    min_whirl_hz : float
        Lowest absolute frequency searched.
    min_clearance_fraction : float
        Amplitude, as a fraction of ``C``, from which a line beside a dominant 1X is the whirl
        (near the coupled resonance the unbalance response can dwarf a rolling whirl).
    """
    # the 1X line with its window main lobe (+-3 bins) and a 3 % speed tolerance
    half = 3 * spec.bin_hz + 0.03 * speed_hz
    sync_band = (speed_hz - half, speed_hz + half)
    peak = strongest = spec.dominant(f_min_hz=min_whirl_hz)
    runout: list[float] = []  # the runout lines passed over (each with its main lobe)
    hums: list[float] = []  # and the mains hum's
    while out_of_contact and speed_hz > 0 and len(runout) + len(hums) < _MAX_RUNOUT_LINES:
        n = round(abs(peak.whirl_hz) / speed_hz)
        # a track's line lies at n times the window's mean speed (known to 1e-4 or better):
        # its interpolated peak within half a bin of it; a line of the rotor's own (a free
        # whirl at a natural frequency) sits there by chance only
        shaft = n >= 2 and abs(abs(peak.whirl_hz) - n * speed_hz) <= 0.5 * spec.bin_hz
        # a cable's hum is millivolts, micrometres: a line at the mains that spans a share of
        # the clearance a whirl does is motion (a slip whirl may sit at 50 Hz)
        hum = (n != 1 and at_mains(peak.whirl_hz, spec.bin_hz)
               and peak.amplitude < min_clearance_fraction * clearance_m)
        if not (shaft or hum):
            break
        if shaft:
            runout.append(math.copysign(n * speed_hz, peak.whirl_hz))
        else:
            hums.append(float(peak.whirl_hz))
        try:
            peak = spec.dominant(f_min_hz=min_whirl_hz, exclude=[*runout, *hums])
        except RubexpError:  # nothing left but runout: the strongest line stands
            peak = strongest
            break
    passed = "" if not runout else " (track runout at {} passed over)".format(
        ", ".join(f"{f / speed_hz:+.0f}X" for f in runout))
    passed += "" if not hums else " (mains hum at {} passed over)".format(
        ", ".join(f"{f:+.4g} Hz" for f in hums))
    if speed_hz > 0 and sync_band[0] <= peak.whirl_hz <= sync_band[1]:
        other = spec.dominant(f_min_hz=min_whirl_hz, exclude=[sync_band, *runout, *hums])
        if other.amplitude >= min_clearance_fraction * clearance_m:
            return WhirlChoice(other, "non-synchronous line across the clearance beside the 1X"
                               + passed)
        return WhirlChoice(peak, "1X dominant" + passed)
    return WhirlChoice(peak, "strongest line" + passed)


def harmonic_amplitudes_mm(spec: Any, speed_hz: float, sample_rate_hz: float
                           ) -> dict[str, float]:
    """Forward and backward amplitudes (mm) of the 1X, X/3, X/2, 2X and 3X lines.

    Columns ``x<label>_forward_mm`` and ``x<label>_backward_mm``; NaN above Nyquist or
    without a speed. All lines come from one evaluation of the spectrum.
    """
    nyq = 0.5 * sample_rate_hz
    row: dict[str, float] = {}
    for label, _ in HARMONIC_ORDERS:
        row[f"x{label}_forward_mm"] = row[f"x{label}_backward_mm"] = math.nan
    orders = [(label, o) for label, o in HARMONIC_ORDERS if speed_hz > 0 and o * speed_hz < nyq]
    if not orders:
        return row
    freqs = np.array([s * o * speed_hz for _, o in orders for s in (1.0, -1.0)])
    amps = np.abs(np.atleast_1d(spec.line(freqs))) * 1e3
    for k, (label, _) in enumerate(orders):
        row[f"x{label}_forward_mm"] = float(amps[2 * k])
        row[f"x{label}_backward_mm"] = float(amps[2 * k + 1])
    return row


#: Bins beside each line (each side, past its main lobe) whose median gives its noise.
_NOISE_BINS = 16


def line_noise_mm(spec: Any, f_hz: float) -> float:
    """Standard uncertainty (mm) of a line's amplitude at ``+f_hz`` or ``-f_hz`` (the 1X at
    the shaft speed): the rms of the complex noise on one line, from the median amplitude of
    the bins beside both (``_NOISE_BINS`` on each side of each, past the main lobe and a 3 %
    tolerance on the frequency).

    A line's value is the windowed DTFT at its frequency, so it carries the noise of one bin;
    a bin of complex Gaussian noise of mean square ``s^2`` has a Rayleigh amplitude of median
    ``s sqrt(ln 2)``. Other lines among the bins (a whirl, leakage) raise the estimate: the
    uncertainty is then overstated, never understated. NaN without a frequency or bins.
    """
    f0 = abs(float(f_hz))
    if not (f0 > 0) or not math.isfinite(f0):
        return math.nan
    step = spec.bin_hz
    guard = 3 + int(math.ceil(0.03 * f0 / step))
    k = np.arange(-_NOISE_BINS - guard, _NOISE_BINS + guard + 1)
    beside = k[np.abs(k) > guard]
    f = spec.freq_hz
    picks = []
    for centre in (f0, -f0):
        i = int(np.searchsorted(f, centre))
        idx = i + beside
        picks.append(idx[(idx >= 0) & (idx < f.size)])
    idx = np.unique(np.concatenate(picks))
    half = (guard + 0.5) * step  # keep the other line's lobe out too
    idx = idx[(np.abs(f[idx] - f0) > half) & (np.abs(f[idx] + f0) > half)]
    if idx.size == 0:
        return math.nan
    return float(np.median(np.abs(spec.spectrum[idx]))) / math.sqrt(math.log(2.0)) * 1e3


def stator_sense_mm(rotor_spec: Any, stator_spec: Any, min_whirl_hz: float) -> dict[str, float]:
    """The stator's lines at the rotor orbit's strongest line ``f`` (signed, from
    ``min_whirl_hz``) and at its mirror ``-f``, with their noise (mm): the columns
    ``stator_same_sense_mm``, ``stator_other_sense_mm``, ``stator_sense_sigma_mm`` and
    ``stator_sense_hz`` (``f``) for the run's stator sense check
    (:func:`rubexp.analysis.spin.stator_sense_check`). NaN without a stator."""
    out = dict.fromkeys(("stator_sense_hz", "stator_same_sense_mm", "stator_other_sense_mm",
                         "stator_sense_sigma_mm"), math.nan)
    if stator_spec is None:
        return out
    try:
        f = float(rotor_spec.dominant(f_min_hz=min_whirl_hz).whirl_hz)
    except RubexpError:  # no line above min_whirl_hz
        return out
    same, other = np.abs(np.asarray(stator_spec.line(np.array([f, -f])))) * 1e3
    out.update(stator_sense_hz=f, stator_same_sense_mm=float(same),
               stator_other_sense_mm=float(other),
               stator_sense_sigma_mm=line_noise_mm(stator_spec, f))
    return out


def _skirt(freq_hz: np.ndarray, amp: np.ndarray, centre_hz: float) -> tuple[float, float]:
    """The band a line at ``centre_hz`` holds: from its peak bin (within 3 bins) outward
    while the amplitude falls (its main lobe, its leakage and any spread of its own, such as
    a speed that wanders within the window)."""
    k = int(np.argmin(np.abs(freq_hz - centre_hz)))
    lo, hi = max(k - 3, 0), min(k + 4, amp.size)
    k = lo + int(np.argmax(amp[lo:hi]))
    lo = hi = k
    while lo > 0 and amp[lo - 1] < amp[lo]:
        lo -= 1
    while hi < amp.size - 1 and amp[hi + 1] < amp[hi]:
        hi += 1
    step = freq_hz[1] - freq_hz[0] if freq_hz.size > 1 else 0.0
    return float(freq_hz[lo] - 0.5 * step), float(freq_hz[hi] + 0.5 * step)


#: Relative standard uncertainty of a window's mean speed, for the shaft's lines at n X.
_SPEED_PRECISION = 1e-4

#: The columns of :func:`free_line`.
FREE_LINE_COLUMNS = ("rotor_free_line_hz", "rotor_free_line_sigma_hz", "rotor_free_line_mm",
                     "rotor_free_line_mirror_mm", "rotor_free_line_sigma_mm",
                     "rotor_free_line_order")


def free_line(spec: Any, speed_hz: float, min_whirl_hz: float, speed_std_hz: float = 0.0
              ) -> dict[str, float]:
    """The rotor orbit's strongest line besides its 1X (either sense), for the run's check
    that a rotor out of contact whirls only as a free rotor can
    (:func:`rubexp.analysis.free_whirl.unexplained_whirl`).

    The 1X is passed over with its main lobe and its skirt (the bins about it that fall
    away from it), and a candidate that is no peak of its own (the edge of that skirt) gives
    none. Columns (:data:`FREE_LINE_COLUMNS`): its signed frequency and Cramer-Rao uncertainty, its
    amplitude in its own sense and at its mirror frequency, the line noise beside it (mm),
    and ``rotor_free_line_order``: ``n`` when it lies within half a bin, or ``K_SIGMA`` of its
    own and the speed's uncertainty, of ``n`` times the speed (a line the shaft carries:
    runout), else 0;
    ``speed_std_hz``: the speed's spread over the window (a ramp's).
    NaN without a speed or a line.
    """
    out = dict.fromkeys(FREE_LINE_COLUMNS, math.nan)
    if not (speed_hz > 0) or not math.isfinite(speed_hz):
        return out
    half = 3 * spec.bin_hz + 0.03 * speed_hz  # the 1X's main lobe and a 3 % tolerance
    amp = spec.amplitude
    bands = [(c - half, c + half) for c in (speed_hz, -speed_hz)]
    bands += [_skirt(spec.freq_hz, amp, c) for c in (speed_hz, -speed_hz)]
    try:
        peak = spec.dominant(f_min_hz=min_whirl_hz, exclude=bands)
    except RubexpError:
        return out
    f = float(peak.whirl_hz)
    k = int(np.argmin(np.abs(spec.freq_hz - f)))
    if amp[k] < max(amp[max(k - 1, 0)], amp[min(k + 1, amp.size - 1)]):
        return out  # the edge of an excluded skirt, not a line of its own
    own, mirror = ((peak.forward_amp, peak.backward_amp) if f >= 0 else
                   (peak.backward_amp, peak.forward_amp))
    sigma = line_noise_mm(spec, f)
    sigma_f = line_frequency_sigma_hz(float(own) * 1e3, sigma,
                                      spec.n_samples / spec.sample_rate_hz)
    n = round(abs(f) / speed_hz)
    # a line the shaft carries lies at n times the window's mean speed (known to 1e-4 or
    # better, see choose_whirl): within K of its own sigma and the speed's (with its spread
    # over the window: a ramp smears the n X line), and within half a bin, which the leakage
    # of the lines beside it can pull an estimate by (a 3X runout line 0.14 bin off in a
    # 1 s record of a fresh rig, 30 times its own sigma)
    speed_sigma = max(_SPEED_PRECISION * speed_hz, speed_std_hz)
    tol = max(0.5 * spec.bin_hz, K_SIGMA * math.hypot(sigma_f, n * speed_sigma))
    order = n if n >= 1 and abs(abs(f) - n * speed_hz) <= tol else 0
    out.update(rotor_free_line_hz=f, rotor_free_line_sigma_hz=sigma_f,
               rotor_free_line_mm=float(own) * 1e3, rotor_free_line_mirror_mm=float(mirror) * 1e3,
               rotor_free_line_sigma_mm=sigma, rotor_free_line_order=float(order))
    return out

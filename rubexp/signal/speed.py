"""Rotor speed and shaft angle from gear-tooth pulses.

Pulses are found with a Schmitt trigger (hysteresis) between robust signal levels and timed
at their centre, half way between the rising and falling crossings of the level between the
thresholds (linear interpolation between the samples around each crossing; see
:mod:`rubexp.signal.gear_pulses`). The pulses are then matched to the wheel
(:mod:`rubexp.signal.gear_decode`): each gets its tooth position, spurious pulses are
removed, lost ones filled, and a wheel's gap of missing teeth is recognised as its geometry
and used as a once-per-revolution mark. Speed is taken over one revolution, which cancels
tooth-spacing errors exactly; the shaft angle uses each tooth's share of the revolution
estimated over the record (geometry compensation), so it is smooth even with an imperfect gear.

Few samples per tooth
---------------------
A tooth rate below Nyquist is decoded down to ``1 / 0.45 = 2.22`` samples per tooth ``s``
(at the record's top speed). What changes as ``s`` falls:

* edge timing: a step edge is timed to the middle of the sample interval holding it, so each
  edge is within half a sample and each interval within one sample, ``1 / s`` of a pitch; the
  interval tests allow for this on top of their relative tolerances, and the revolution speed
  spreads it over ``teeth x s`` samples. Telling one pitch from two is decided half way, so
  one sample must stay below 0.45 of a pitch (a 5 % margin for jitter and tooth errors):
  below 2.22 samples per tooth a lost pulse and a late edge look alike, and the gear is
  refused rather than miscounted (``implausible pulses: intervals not resolved``);
* thresholds: a pulse above the upper threshold for less than one sample interval can fall
  between two samples. When the default band would let that happen the thresholds are moved
  so that at least ``1.1 / s`` of the samples lie above the upper one and below the lower one
  (each pulse and each gap then holds a sample), the band never narrower than
  ``min_hysteresis``; pulses that still fall between samples are filled and allowed
  (``expected_losses``), and when more than ``max_repair_fraction`` would fall between them
  (a pulse narrower than a sample) the gear is refused;
* aliasing: below about 2.5 samples per tooth an aliased tooth rate ``fs - f`` gives nearly
  the same samples as ``f``; only ``expected_speed_hz`` tells them apart.

Measured with the simulator's gear chain (:func:`rubexp.sim.sensors_gear.gear_signal`:
pulses of duty 0.4, 2 us jitter, 20 mV noise on 5 V, 0.5 mrad tooth errors), 60 teeth,
15 Hz rising 0.3 Hz/s over 2 s, random start angles, worst of four records
(``tests/signal/test_speed.py`` asserts the bounds: edge error rms <= 1 / sqrt(12) sample,
speed error <= 1 / (60 s), angle error rms <= 2 pi / 60 x 0.29 / s):

=================  ===========================  ===========================
samples per tooth  trapezoid (edges 0.1 pitch)  sine
                   edge rms / speed / angle     edge rms / speed / angle
=================  ===========================  ===========================
8                  0.10 / 7e-4 / 1.3 mrad       0.02 / 2e-4 / 0.2 mrad
4.4                0.11 / 1.5e-3 / 2.5 mrad     0.03 / 4e-4 / 0.5 mrad
3.1                0.16 / 2.9e-3 / 5.5 mrad     0.02 / 4e-4 / 0.6 mrad
2.5                0.22 / 5.6e-3 / 7.3 mrad     0.08 / 1.9e-3 / 2.6 mrad
2.35               0.24 / 6.1e-3 / 9.5 mrad     0.12 / 2.9e-3 / 4.8 mrad
=================  ===========================  ===========================

(edge error in samples rms, speed error the largest relative error of the per-revolution
speed, angle error rms after removing a constant.) Square pulses of duty 0.4 (no edge to
interpolate on) are decoded down to about 2.75 samples per tooth, where a pulse lasts 1.1
sample intervals; below, pulses start to fall between samples.

An unusable gear channel never raises: :class:`GearSpeed` says ``usable=False`` and why
(``reason`` starts with ``flat``, ``too few pulses``, ``aliased``, ``low-passed``,
``implausible`` or ``wheel mismatch``), and the caller falls back to
:func:`rubexp.signal.speed_estimate.estimate_speed`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rubexp._validate import RubexpError, check_number
from rubexp.signal.filters import as_signal
from rubexp.signal.gear_decode import (
    IRREGULAR_MAX,
    angle_and_speed,
    angle_per_sample,
    decode_pulses,
    pitch_reference,
    position_pitch,
    speed_per_sample,
)
from rubexp.signal.gear_pulses import expected_losses, schmitt_pulses, schmitt_thresholds
from rubexp.signal.spectrum import full_spectrum

__all__ = ["GearSpeed", "gear_speed", "speed_from_orbit", "shaft_angle_from_speed",
           "GEAR_LIMIT_DEFAULTS"]

#: Defaults of the gear's plausibility limits (``gear_speed`` keywords), from a healthy gear:
#: tooth-spacing errors up to ~2 % of a pitch (a cheap gear; 0.3 % for ISO 1328 grade 8),
#: a few us of jitter, no lost or extra pulses except the odd dropout.
GEAR_LIMIT_DEFAULTS: dict[str, float] = {
    "repair_tolerance": 0.25,
    "max_scatter": 0.05,
    "max_repair_fraction": 0.02,
    "speed_tolerance": 0.1,
}

#: Fraction of the strongest spectral line the pulse-rate line must reach. Any single-peaked
#: pulse train has its fundamental as its strongest line (``|sin(m x)| <= m |sin x|``);
#: the Hann window's scalloping loses at most 1.42 dB (a factor 0.85), aliased harmonics of a
#: 2-sample-per-tooth train a little more: half is well clear of a healthy gear.
_MIN_LINE_RATIO = 0.5



@dataclass(frozen=True)
class GearSpeed:
    """Result of :func:`gear_speed`.

    Attributes
    ----------
    pulse_times_s : ndarray
        Tooth pulse times after repair (s from the first sample).
    speed_hz : ndarray
        Instantaneous shaft speed per sample (rev/s); NaN when not ``usable``.
    shaft_angle_rad : ndarray
        Unwrapped shaft angle per sample (rad); NaN when not ``usable``. With
        ``absolute_phase`` it is 0 (mod 2 pi) at the rising edge of the wheel's reference
        tooth (the first tooth after the gap; a keyphasor's pulse), otherwise 0 at the first
        pulse.
    mean_speed_hz : float
        Mean speed over the whole pulses (rev/s); NaN when not ``usable``.
    n_pulses : int
        Pulses after repair.
    n_missing_filled : int
        Pulses inserted where one or more were lost (the wheel's gap is geometry, not
        counted).
    n_spurious_removed : int
        Extra pulses removed.
    usable : bool
        Whether the gear channel gives a trustworthy speed.
    reason : str
        Why not usable (empty when usable).
    interval_scatter : float
        Robust scatter of the measured pulse intervals about whole numbers of local pitches,
        in pitches: median of ``|dt - k p| / p`` (``p`` the revolution-average pitch).
    absolute_phase : bool
        Whether ``shaft_angle_rad`` is referenced to a once-per-revolution mark (a gap of
        missing teeth, or ``teeth = 1``), so that 1X phases of different records compare
        directly.
    tooth_positions : ndarray of int
        Tooth position of each pulse in pitches from the reference tooth.
    samples_per_tooth : float
        Median samples per pitch (the lowest sets the edge timing accuracy).
    expected_losses : float
        Pulses expected to fall between samples at this sampling and pulse width (filled,
        allowed on top of ``max_repair_fraction``).
    """

    pulse_times_s: NDArray[np.float64]
    speed_hz: NDArray[np.float64]
    shaft_angle_rad: NDArray[np.float64]
    mean_speed_hz: float
    n_pulses: int
    n_missing_filled: int
    n_spurious_removed: int
    usable: bool
    reason: str
    interval_scatter: float = float("nan")
    absolute_phase: bool = False
    tooth_positions: NDArray[np.int64] | None = None
    samples_per_tooth: float = float("nan")
    expected_losses: float = 0.0


def _unusable(n: int, reason: str, pulses: NDArray | None = None, *, filled: int = 0,
              removed: int = 0, scatter: float = float("nan"),
              spt: float = float("nan")) -> GearSpeed:
    nan = np.full(n, np.nan)
    p = np.zeros(0) if pulses is None else pulses
    return GearSpeed(p, nan, nan.copy(), float("nan"), len(p), filled, removed, False, reason,
                     scatter, samples_per_tooth=spt)


def gear_speed(gear_v: ArrayLike, sample_rate_hz: float, teeth: int = 60, *,
               missing_teeth: int = 0, hysteresis: float = 0.3,
               min_hysteresis: float = 0.05, expected_speed_hz: float | None = None,
               speed_tolerance: float = 0.1, repair_tolerance: float = 0.25,
               max_scatter: float = 0.05, max_repair_fraction: float = 0.02,
               min_pulses: int | None = None) -> GearSpeed:
    """Instantaneous speed and shaft angle from a gear-tooth pickup.

    Parameters
    ----------
    gear_v : array_like
        Gear pickup samples (any unit; one pulse per tooth, rising edges are used).
    sample_rate_hz : float
        Sample rate (Hz).
    teeth : int
        Tooth positions on the wheel (pitch ``360 / teeth`` degrees); 1 for a keyphasor.
    missing_teeth : int
        Consecutive tooth positions without a tooth (``teeth = 60, missing_teeth = 2`` is a
        60-2 wheel). The gap is the wheel's once-per-revolution mark.
    hysteresis : float
        Schmitt band as a fraction of the robust signal span (0.5 % to 99.5 % percentiles),
        centred on the mid level: thresholds at ``mid +- hysteresis * span / 2``. At few
        samples per tooth the band is moved or narrowed so that no pulse falls between them.
    min_hysteresis : float
        Narrowest band (fraction of the span): 5 % keeps noise up to 1 % of the span rms
        (a 5-sigma band) from retriggering.
    expected_speed_hz : float, optional
        A nominal speed or the proximeters' 1X; the gear speed must agree within
        ``speed_tolerance`` (relative), otherwise it is reported as aliased/low-passed. Also
        flags a tooth rate ``teeth * expected_speed_hz`` at or above Nyquist.
    speed_tolerance : float
        Relative agreement required with ``expected_speed_hz``. Default 0.1: a gear that is
        read at all is right to far better than 1 %; a wrong tooth count or an alias is off
        by far more than 10 %, and a nominal speed (a set point, motor slip) may be off by a
        few %.
    repair_tolerance : float
        How far (fraction of a pitch, beyond the one-sample edge quantisation) an interval may
        be from a whole number of pitches and still count as one, two ... pitches (a lost
        pulse) or as the halves of one (an extra pulse). Default 0.25: a healthy gear's
        intervals are within ~5 % of a pitch (tooth errors, jitter, the speed change over two
        revolutions), while 0.5 would make every interval ambiguous.
    max_scatter : float
        Largest robust scatter of the measured intervals about whole pitches (see
        ``GearSpeed.interval_scatter``) beyond the sampling's own ``0.5 / samples_per_tooth``
        (the median of ``min(f, 1 - f)`` samples for step edges). Default 0.05: 2.5 times what
        tooth-spacing errors of 2 % of a pitch give (a median ``0.67 x sqrt(2) x 2 %``), far
        below the ~0.6 of a train triggered by noise.
    max_repair_fraction : float
        Largest fraction of pulses filled or removed still usable, on top of the pulses
        expected to fall between samples; one repair is always allowed (a single dropout
        says nothing about the channel). Default 0.02: a healthy pickup loses only the odd
        pulse, a low-passed or noise-triggered one needs repairs on most revolutions.
    min_pulses : int, optional
        Fewest pulses for a usable speed; default ``min(8, 2 P + 1)`` for ``P`` pulses per
        revolution (3 for a keyphasor: two revolutions).

    Notes
    -----
    A pulse train sampled below twice its tooth rate aliases onto a regular, slower pulse
    train that no test on the gear signal alone can tell from a real one; pass
    ``expected_speed_hz`` (e.g. the nominal speed) to catch it. Low-passed pulses are
    recognised by their interval scatter, by many repairs, or by the signal's strongest
    spectral line lying away from the pulse rate.

    Returns
    -------
    GearSpeed
        Never raises for an unusable signal; see ``usable`` and ``reason``.

    Raises
    ------
    RubexpError
        On bad arguments (rate, teeth, tolerances) or a non-1-D signal.
    """
    fs = check_number(sample_rate_hz, "sample_rate_hz", positive=True)
    nt = int(check_number(teeth, "teeth", integer=True, minimum=1))
    nm = int(check_number(missing_teeth, "missing_teeth", integer=True, minimum=0,
                          maximum=nt - 1))
    hyst = check_number(hysteresis, "hysteresis", minimum=0.0, maximum=0.9)
    min_hyst = check_number(min_hysteresis, "min_hysteresis", minimum=0.0, maximum=0.9)
    tol = check_number(repair_tolerance, "repair_tolerance", positive=True, maximum=0.45)
    check_number(max_scatter, "max_scatter", positive=True)
    check_number(speed_tolerance, "speed_tolerance", positive=True)
    rep_frac = check_number(max_repair_fraction, "max_repair_fraction", nonnegative=True)
    per_rev = nt - nm
    npulse_min = (min(8, 2 * per_rev + 1) if min_pulses is None
                  else int(check_number(min_pulses, "min_pulses", integer=True, minimum=3)))
    x = np.asarray(gear_v)
    if x.ndim != 1 or not np.issubdtype(x.dtype, np.number) or np.iscomplexobj(x):
        raise RubexpError(f"has shape {x.shape} and dtype {x.dtype}", field="gear_v",
                          expected="a real 1-D array")
    n = x.shape[0]
    x = x.astype(float)
    if not np.all(np.isfinite(x)):
        return _unusable(n, "non-finite samples in the gear signal")
    exp_hz = None
    if expected_speed_hz is not None:
        exp_hz = check_number(expected_speed_hz, "expected_speed_hz", positive=True)
        if nt * exp_hz >= fs / 2:
            return _unusable(n, f"aliased: tooth rate {nt * exp_hz:.4g} Hz at or above the "
                                f"Nyquist frequency {fs / 2:.4g} Hz")
    if n < 4:
        return _unusable(n, f"too few pulses: {n} samples")
    lo_lvl, hi_lvl = np.percentile(x, [0.5, 99.5])
    span = hi_lvl - lo_lvl
    if not span > 1e-9 * max(1.0, abs(float(np.median(x)))):
        return _unusable(n, f"flat: peak-to-peak {np.ptp(x):.3g}")
    mid = 0.5 * (lo_lvl + hi_lvl)
    lo_t, hi_t = mid - hyst * span / 2, mid + hyst * span / 2
    times, dropped = schmitt_pulses(x, lo_t, hi_t, mid, fs)
    for _ in range(3):  # thresholds for the fewest samples per tooth in the record
        if times.size < npulse_min:
            break
        pitch = pitch_reference(times, per_rev, 1.0 / fs)
        spt_min = float(np.percentile(pitch, 5)) * fs
        new = schmitt_thresholds(x, lo_lvl, hi_lvl, hyst, min_hyst, spt_min)
        if new == (lo_t, hi_t):
            break
        lo_t, hi_t = new
        times, dropped = schmitt_pulses(x, lo_t, hi_t, 0.5 * (lo_t + hi_t), fs)
    if times.size < npulse_min:
        return _unusable(n, f"too few pulses: {times.size} found, need {npulse_min}", times)
    rough = pitch_reference(times, per_rev, 1.0 / fs) * fs
    spt_low = float(np.percentile(rough, 5))
    if 1.0 / spt_low > IRREGULAR_MAX:
        return _unusable(n, f"implausible pulses: intervals not resolved at {spt_low:.3g} "
                            f"samples per tooth (need more than "
                            f"{1 / IRREGULAR_MAX:.3g}: one sample of edge timing "
                            "error must stay clear of the half pitch that tells one pitch "
                            "from two)", times, spt=spt_low)
    losses = expected_losses(x, lo_t, hi_t, rough)
    if losses > rep_frac * rough.size:
        return _unusable(n, f"implausible pulses: narrower than a sample, about "
                            f"{100 * losses / rough.size:.0f} % would fall between samples at "
                            f"{np.median(rough):.2g} samples per tooth (high for "
                            f"{np.mean(x >= hi_t):.2f} and low for {np.mean(x <= lo_t):.2f} "
                            "of a pitch)", times, spt=float(np.median(rough)))
    dec = decode_pulses(times, nt, nm, repair_tolerance=tol, quantisation_s=1.0 / fs,
                        sampling_losses=losses >= 0.5)
    times, pos = dec.times_s, dec.positions
    filled, removed = dec.n_filled, dec.n_removed + dropped
    if times.size < npulse_min:
        return _unusable(n, f"too few pulses: {times.size} left after repair, need "
                            f"{npulse_min}", times, filled=filled, removed=removed)
    pitch = position_pitch(times, pos, nt)  # per interval
    spt = float(np.median(pitch)) * fs
    meas = dec.measured
    mt, mp = times[meas], pos[meas]
    k = np.diff(mp)
    p_mid = np.interp(0.5 * (mt[1:] + mt[:-1]), 0.5 * (times[1:] + times[:-1]), pitch)
    resid = np.abs(np.diff(mt) - k * p_mid) / p_mid
    scatter = float(np.median(resid)) if k.size else 0.0
    # intervals further than the tolerance from whole pitches: irregular; this close to half
    # way between two counts they may also have been miscounted
    irregular = int(np.count_nonzero(resid > min(tol + 1 / spt, IRREGULAR_MAX)))
    allowed_scatter = max_scatter + 0.5 / spt
    if scatter > allowed_scatter:
        return _unusable(n, f"implausible interval scatter {100 * scatter:.0f} % of a pitch, "
                            f"limit {100 * allowed_scatter:.0f} % (low-passed or noisy "
                            "pulses)", times, filled=filled, removed=removed,
                         scatter=scatter, spt=spt)
    if dec.problem:
        return _unusable(n, f"wheel mismatch: {dec.problem} (rig: {nt} teeth, "
                            f"{nm} missing)", times, filled=filled, removed=removed,
                         scatter=scatter, spt=spt)
    n_rep = filled + removed + irregular
    limit = max(1.0, rep_frac * len(times) + losses + 3 * math.sqrt(losses))
    if n_rep > limit:
        what = f"{filled + removed} of {len(times)} repaired" + (
            f", {irregular} intervals not a whole number of pitches" if irregular else "")
        return _unusable(n, f"implausible pulses: {what}, limit {limit:.0f} (low-passed or "
                            "noisy pulses)", times, filled=filled, removed=removed,
                         scatter=scatter, spt=spt)
    rate_lo, rate_hi = 1.0 / float(np.max(pitch)), 1.0 / float(np.min(pitch))
    line = _line_check(x, fs, rate_lo, rate_hi)
    if line:
        return _unusable(n, line, times, filled=filled, removed=removed, scatter=scatter,
                         spt=spt)
    mean_speed = float((pos[-1] - pos[0]) / nt / (times[-1] - times[0]))
    if exp_hz is not None and abs(mean_speed / exp_hz - 1) > speed_tolerance:
        kind = "low-passed" if mean_speed < exp_hz else "aliased"
        return _unusable(n, f"{kind}: gear gives {mean_speed:.4g} Hz against the expected "
                            f"{exp_hz:.4g} Hz", times, filled=filled, removed=removed,
                         scatter=scatter, spt=spt)
    t = np.arange(n) / fs
    angle_p, speed_t, speed_v = angle_and_speed(times, pos, meas, nt)
    angle = angle_per_sample(t, times, angle_p)
    speed = speed_per_sample(t, speed_t, speed_v)
    return GearSpeed(times, speed, angle, mean_speed, len(times), filled, removed, True, "",
                     scatter, dec.absolute, pos, spt, losses)


def _line_check(x: NDArray, fs: float, rate_lo: float, rate_hi: float) -> str:
    """Empty when the pulse-rate line is at least half the strongest line, else the reason."""
    m = 1 << int(math.ceil(math.log2(2 * x.size)))  # zero padded: scalloping < 0.4 dB
    spec = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(x.size), m))
    freq = np.fft.rfftfreq(m, 1.0 / fs)
    search = freq >= 0.2 * rate_lo
    band = (freq >= 0.9 * rate_lo) & (freq <= 1.1 * rate_hi)
    if not band.any():
        return ""
    a_all = float(np.max(spec[search]))
    a_band = float(np.max(spec[band]))
    if a_band >= _MIN_LINE_RATIO * a_all:
        return ""
    peak = float(freq[search][int(np.argmax(spec[search]))])
    return (f"low-passed or distorted pulses: strongest spectral line at {peak:.4g} Hz, the "
            f"pulse-rate line ({rate_lo:.4g}-{rate_hi:.4g} Hz) only "
            f"{100 * a_band / a_all:.0f} % of it")


def speed_from_orbit(z: ArrayLike, sample_rate_hz: float, f_lo_hz: float,
                     f_hi_hz: float) -> float:
    """Shaft speed (Hz) from the proximeters' forward 1X line in ``[f_lo_hz, f_hi_hz]``.

    The largest forward line of the full spectrum of ``z = x + i y`` in the band, with
    sub-bin interpolation. The band is cut at the record's Nyquist frequency. This takes the
    strongest line whatever it is; :func:`rubexp.signal.speed_estimate.estimate_speed` is the
    fallback that only uses a line standing clearly above the noise.

    Raises
    ------
    RubexpError
        When the band is empty or lies wholly above the record's Nyquist frequency, or on bad
        samples; the message speaks of the record's speed search, not of these arguments.
    """
    fs = check_number(sample_rate_hz, "sample rate", positive=True)
    lo = check_number(f_lo_hz, "orbit 1X search band start", positive=True)
    hi = check_number(f_hi_hz, "orbit 1X search band end", positive=True)
    nyq = fs / 2
    if lo >= hi:
        raise RubexpError(f"the search band for the orbit's 1X line, {lo:g}-{hi:g} Hz, is empty",
                          expected="a band start below its end")
    if lo >= nyq:
        raise RubexpError(f"the search band for the orbit's 1X line, {lo:g}-{hi:g} Hz, lies "
                          f"above the Nyquist frequency {nyq:g} Hz of a record sampled at "
                          f"{fs:g} Hz", expected="a shaft speed below half the sample rate")
    hi = min(hi, nyq)
    spec = full_spectrum(z, fs)
    return spec.dominant(f_min_hz=lo, f_max_hz=hi, exclude=[(-hi, -lo)]).whirl_hz


def shaft_angle_from_speed(speed_hz: float | ArrayLike, sample_rate_hz: float,
                           n_samples: int) -> NDArray[np.float64]:
    """Shaft angle per sample (rad, 0 at the first sample) from a constant or per-sample speed.

    Trapezoidal integration of ``2 pi speed_hz``; used with :func:`speed_from_orbit` when
    the gear is unusable (1X phase then refers to the first sample, not to a tooth).
    """
    fs = check_number(sample_rate_hz, "sample_rate_hz", positive=True)
    n = int(check_number(n_samples, "n_samples", integer=True, minimum=1))
    s = np.broadcast_to(as_signal(speed_hz, "speed_hz"), (n,)).astype(float)
    inc = np.concatenate(([0.0], 0.5 * (s[1:] + s[:-1]) / fs))
    return 2 * np.pi * np.cumsum(inc)

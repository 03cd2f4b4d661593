"""Rotor speed and shaft angle from gear-tooth pulses, with the proximeter 1X as fallback.

Pulses are found with a Schmitt trigger (hysteresis) between robust signal levels; each
rising edge is timed where the signal crosses the mid level, by linear interpolation between
the two samples around it. Intervals are checked against a running median of the intervals:
a pulse that splits one tooth interval into two short ones is spurious and removed; an
interval close to ``k`` medians (``k >= 2``) lost ``k - 1`` pulses, which are filled evenly.
Speed is taken over one revolution (``teeth`` intervals), which cancels tooth-spacing errors
exactly; the shaft angle uses the tooth spacing estimated from whole revolutions (geometry
compensation), so it is smooth even with an imperfect gear.

An unusable gear channel never raises: :class:`GearSpeed` says ``usable=False`` and why
(``reason`` starts with ``flat``, ``too few pulses``, ``aliased``, ``low-passed`` or
``implausible``), and the caller falls back to :func:`speed_from_orbit`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator
from scipy.ndimage import median_filter

from rubexp._validate import RubexpError, check_number
from rubexp.signal.filters import as_signal
from rubexp.signal.spectrum import full_spectrum

__all__ = ["GearSpeed", "gear_speed", "speed_from_orbit", "shaft_angle_from_speed"]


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
        Unwrapped shaft angle per sample (rad), 0 at the first pulse; NaN when not ``usable``.
    mean_speed_hz : float
        Mean speed over the whole pulses (rev/s); NaN when not ``usable``.
    n_pulses : int
        Pulses after repair.
    n_missing_filled : int
        Pulses inserted where one or more were missing.
    n_spurious_removed : int
        Extra pulses removed.
    usable : bool
        Whether the gear channel gives a trustworthy speed.
    reason : str
        Why not usable (empty when usable).
    interval_scatter : float
        Robust relative scatter of the repaired tooth intervals: median of
        ``|dt / running median - 1|`` (running median over two revolutions).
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


def _unusable(n: int, reason: str, pulses: NDArray | None = None, *, filled: int = 0,
              removed: int = 0, scatter: float = float("nan")) -> GearSpeed:
    nan = np.full(n, np.nan)
    p = np.zeros(0) if pulses is None else pulses
    return GearSpeed(p, nan, nan.copy(), float("nan"), len(p), filled, removed, False, reason,
                     scatter)


def _schmitt_edges(x: NDArray, low: float, high: float, mid: float, fs: float) -> NDArray:
    """Rising-edge times (s): low->high transitions of a Schmitt trigger, timed at ``mid``."""
    state = np.full(x.shape, np.nan)
    state[x >= high] = 1.0
    state[x <= low] = 0.0
    known = np.flatnonzero(~np.isnan(state))
    if known.size == 0:
        return np.zeros(0)
    # forward-fill the state between threshold crossings (hysteresis)
    idx = np.maximum.accumulate(np.where(~np.isnan(state), np.arange(len(x)), 0))
    filled = state[idx]
    filled[: known[0]] = state[known[0]]
    rise = np.flatnonzero((filled[1:] == 1.0) & (filled[:-1] == 0.0)) + 1
    if rise.size == 0:
        return np.zeros(0)
    below = np.flatnonzero(x < mid)
    j = below[np.searchsorted(below, rise) - 1]  # last sample below mid before each edge
    x0, x1 = x[j], x[j + 1]
    frac = (mid - x0) / (x1 - x0)
    return (j + frac) / fs


def _repair(times: NDArray, median_window: int, tol: float) -> tuple[NDArray, int, int]:
    """Remove spurious pulses and fill missing ones against a running median interval."""
    removed = 0
    for _ in range(10):
        dt = np.diff(times)
        if dt.size < 3:
            break
        med = median_filter(dt, size=min(median_window, dt.size) | 1, mode="nearest")
        # pulse i (1..n-2) is spurious when it splits one median interval into two short ones
        pair = dt[:-1] + dt[1:]
        cand = (np.abs(pair / med[:-1] - 1) < tol) & (np.minimum(dt[:-1], dt[1:]) < (1 - tol)
                                                       * med[:-1])
        bad = np.flatnonzero(cand) + 1
        if bad.size == 0:
            break
        bad = bad[np.concatenate(([True], np.diff(bad) > 1))]  # never two neighbours at once
        times = np.delete(times, bad)
        removed += bad.size
    dt = np.diff(times)
    filled = 0
    if dt.size >= 3:
        med = median_filter(dt, size=min(median_window, dt.size) | 1, mode="nearest")
        ratio = dt / med
        k = np.rint(ratio).astype(int)
        gaps = np.flatnonzero((k >= 2) & (np.abs(ratio - k) < tol * k))
        if gaps.size:
            pieces = [times[: gaps[0] + 1]]
            for gi, g in enumerate(gaps):
                pieces.append(times[g] + dt[g] * np.arange(1, k[g]) / k[g])
                end = gaps[gi + 1] + 1 if gi + 1 < gaps.size else len(times)
                pieces.append(times[g + 1: end])
                filled += int(k[g] - 1)
            times = np.concatenate(pieces)
    return times, filled, removed


def gear_speed(gear_v: ArrayLike, sample_rate_hz: float, teeth: int = 60, *,
               hysteresis: float = 0.3, expected_speed_hz: float | None = None,
               speed_tolerance: float = 0.1, repair_tolerance: float = 0.25,
               max_scatter: float = 0.08, max_repair_fraction: float = 0.02,
               min_pulses: int = 8) -> GearSpeed:
    """Instantaneous speed and shaft angle from a gear-tooth pickup.

    Parameters
    ----------
    gear_v : array_like
        Gear pickup samples (any unit; one pulse per tooth, rising edges are used).
    sample_rate_hz : float
        Sample rate (Hz).
    teeth : int
        Teeth on the gear (pulses per revolution).
    hysteresis : float
        Schmitt band as a fraction of the robust signal span (0.5 % to 99.5 % percentiles),
        centred on the mid level: thresholds at ``mid +- hysteresis * span / 2``.
    expected_speed_hz : float, optional
        A nominal speed or the proximeters' 1X; the gear speed must agree within
        ``speed_tolerance`` (relative), otherwise it is reported as aliased/low-passed. Also
        flags a tooth rate ``teeth * expected_speed_hz`` at or above Nyquist.
    speed_tolerance : float
        Relative agreement required with ``expected_speed_hz``.
    repair_tolerance : float
        Relative tolerance on interval ratios for the missing/spurious pulse repair.
    max_scatter : float
        Largest robust relative scatter of the repaired intervals still usable (see
        ``GearSpeed.interval_scatter``).
    max_repair_fraction : float
        Largest fraction of pulses filled or removed still usable.
    min_pulses : int
        Fewest pulses for a usable speed.

    Notes
    -----
    A pulse train sampled below twice its tooth rate can alias onto a regular, slower pulse
    train that no test on the gear signal alone can tell from a real one; pass
    ``expected_speed_hz`` (e.g. from :func:`speed_from_orbit`) to catch it. Low-passed
    pulses are recognised by their interval scatter, by many repairs, or by the signal's
    spectral peak lying away from the pulse rate.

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
    hyst = check_number(hysteresis, "hysteresis", minimum=0.0, maximum=0.9)
    tol = check_number(repair_tolerance, "repair_tolerance", positive=True, maximum=0.45)
    check_number(max_scatter, "max_scatter", positive=True)
    npulse_min = int(check_number(min_pulses, "min_pulses", integer=True, minimum=3))
    x = np.asarray(gear_v)
    if x.ndim != 1 or not np.issubdtype(x.dtype, np.number) or np.iscomplexobj(x):
        raise RubexpError(f"has shape {x.shape} and dtype {x.dtype}", field="gear_v",
                          expected="a real 1-D array")
    n = x.shape[0]
    x = x.astype(float)
    if not np.all(np.isfinite(x)):
        return _unusable(n, "non-finite samples in the gear signal")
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
    times = _schmitt_edges(x, mid - hyst * span / 2, mid + hyst * span / 2, mid, fs)
    if times.size < npulse_min:
        return _unusable(n, f"too few pulses: {times.size} found, need {npulse_min}", times)
    dt_raw = np.median(np.diff(times))
    if dt_raw * fs < 2.5:
        return _unusable(n, f"aliased: pulses only {dt_raw * fs:.2g} samples apart (tooth rate "
                            f"near or above Nyquist {fs / 2:.4g} Hz)", times)
    times, filled, removed = _repair(times, 2 * nt + 1, tol)
    dt = np.diff(times)
    med = median_filter(dt, size=min(2 * nt + 1, dt.size) | 1, mode="nearest")
    scatter = float(np.median(np.abs(dt / med - 1)))
    if scatter > max_scatter:
        return _unusable(n, f"implausible interval scatter {100 * scatter:.0f} % (low-passed "
                            "or noisy pulses)", times, filled=filled, removed=removed,
                         scatter=scatter)
    n_rep = filled + removed
    if n_rep > check_number(max_repair_fraction, "max_repair_fraction", nonnegative=True) \
            * len(times):
        return _unusable(n, f"implausible pulses: {n_rep} of {len(times)} repaired (low-passed "
                            "or noisy pulses)", times, filled=filled, removed=removed,
                         scatter=scatter)
    pulse_rate = 1.0 / float(np.median(dt))
    peak_hz = _spectral_peak_hz(x, fs, 0.2 * pulse_rate)
    # the spectral peak must lie within the range of pulse rates the record swept (a steady
    # record: its one rate; a run-up or coast-down: anywhere between its end rates)
    rate_lo, rate_hi = 1.0 / float(np.max(med)), 1.0 / float(np.min(med))
    if not 0.9 * rate_lo <= peak_hz <= 1.1 * rate_hi:
        return _unusable(n, f"low-passed or distorted pulses: spectral peak at {peak_hz:.4g} Hz, "
                            f"pulse rate {pulse_rate:.4g} Hz", times, filled=filled,
                         removed=removed, scatter=scatter)
    t = np.arange(n) / fs
    angle_p, speed_t, speed_v = _angle_and_speed(times, nt)
    mean_speed = float((len(times) - 1) / nt / (times[-1] - times[0]))
    if expected_speed_hz is not None and abs(mean_speed / exp_hz - 1) > speed_tolerance:
        kind = "low-passed" if mean_speed < exp_hz else "aliased"
        return _unusable(n, f"{kind}: gear gives {mean_speed:.4g} Hz against the expected "
                            f"{exp_hz:.4g} Hz", times, filled=filled, removed=removed,
                         scatter=scatter)
    angle = _angle_per_sample(t, times, angle_p)
    speed = np.interp(t, speed_t, speed_v)
    return GearSpeed(times, speed, angle, mean_speed, len(times), filled, removed, True, "",
                     scatter)


def _spectral_peak_hz(x: NDArray, fs: float, f_min_hz: float) -> float:
    """Frequency of the largest spectral line of a real signal above ``f_min_hz``."""
    spec = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(len(x))))
    freq = np.fft.rfftfreq(len(x), 1.0 / fs)
    spec[freq < f_min_hz] = 0.0
    return float(freq[int(np.argmax(spec))])


def _angle_and_speed(times: NDArray, teeth: int) -> tuple[NDArray, NDArray, NDArray]:
    """Pulse angles (tooth-geometry compensated) and speed samples (time, rev/s)."""
    k = np.arange(len(times))
    angle = 2 * np.pi * k / teeth
    n_rev = (len(times) - 1) // teeth
    if n_rev >= 2:
        # tooth spacing as a fraction of the local revolution time, averaged over revolutions
        dt = np.diff(times)
        rev_t = times[teeth:] - times[:-teeth]  # one-revolution durations
        frac = np.full(len(dt), np.nan)
        # the revolution that best centres interval i starts teeth//2 intervals earlier
        start = np.clip(np.arange(len(dt)) - teeth // 2, 0, len(rev_t) - 1)
        frac = dt / rev_t[start]
        tooth = np.arange(len(dt)) % teeth
        spacing = np.bincount(tooth, frac, teeth) / np.bincount(tooth, minlength=teeth)
        spacing /= spacing.sum()
        angle = np.concatenate(([0.0], np.cumsum(2 * np.pi * spacing[tooth])))
    if len(times) > teeth:
        speed_t = 0.5 * (times[teeth:] + times[:-teeth])
        speed_v = 1.0 / (times[teeth:] - times[:-teeth])
    else:
        speed_t = 0.5 * (times[1:] + times[:-1])
        speed_v = 1.0 / (teeth * np.diff(times))
        speed_v = np.full_like(speed_v, np.median(speed_v))
    return angle, speed_t, speed_v


def _angle_per_sample(t: NDArray, times: NDArray, angle_p: NDArray) -> NDArray:
    """Shaft angle per sample: monotone cubic through the pulses, linear beyond them."""
    interp = PchipInterpolator(times, angle_p, extrapolate=False)
    out = interp(t)
    w0 = (angle_p[1] - angle_p[0]) / (times[1] - times[0])
    w1 = (angle_p[-1] - angle_p[-2]) / (times[-1] - times[-2])
    before, after = t < times[0], t > times[-1]
    out[before] = angle_p[0] + w0 * (t[before] - times[0])
    out[after] = angle_p[-1] + w1 * (t[after] - times[-1])
    return out


def speed_from_orbit(z: ArrayLike, sample_rate_hz: float, f_lo_hz: float,
                     f_hi_hz: float) -> float:
    """Shaft speed (Hz) from the proximeters' forward 1X line in ``[f_lo_hz, f_hi_hz]``.

    The fallback when the gear channel is unusable: the largest forward line of the full
    spectrum of ``z = x + i y`` in the band, with sub-bin interpolation.

    Raises
    ------
    RubexpError
        On a bad band (``0 < f_lo_hz < f_hi_hz <= Nyquist``) or bad samples.
    """
    fs = check_number(sample_rate_hz, "sample_rate_hz", positive=True)
    lo = check_number(f_lo_hz, "f_lo_hz", positive=True)
    hi = check_number(f_hi_hz, "f_hi_hz", positive=True, maximum=fs / 2)
    if lo >= hi:
        raise RubexpError(f"{lo:g} Hz is not below f_hi_hz = {hi:g} Hz", field="f_lo_hz")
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

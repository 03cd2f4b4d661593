"""The record's shaft speed: the gear, else a 1X line that is really there, else the nominal.

:func:`estimate_speed` never guesses. In order:

1. the gear, when :func:`rubexp.signal.speed.gear_speed` found it usable;
2. the orbit's forward 1X line, only when it stands clearly above the local noise floor of
   the full spectrum and, when the record states a nominal speed, lies within 5 % of it;
3. the nominal speed itself (``source = "nominal"``, confidence capped);
4. otherwise a :class:`~rubexp._validate.RecordError` whose message starts with
   ``no speed:`` and says why.

The detection threshold comes from the statistics of a noise-only full spectrum, not from a
tuned factor. With a window, each bin of the full spectrum of Gaussian noise is complex
Gaussian, so its power ``|Z|^2`` is exponential with the local noise power as mean. The floor
is the median of reference bins either side of the candidate (every second bin, outside the
Hann main lobe, so that they are nearly independent; the median ignores other lines among
them): an ordered-statistic CFAR detector, whose false-alarm probability for the ``k``-th
smallest of ``m`` reference cells and a threshold ``T`` on the ratio is exactly
``prod_{i<k} (m - i) / (m - i + T)``. ``T`` is set so that noise alone crosses it in any of
the ``n`` bins searched with probability ``false_alarm`` (per bin ``1 - (1 - p)^(1/n)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rubexp._validate import RecordError, check_number
from rubexp.signal.spectrum import full_spectrum
from rubexp.signal.speed import GearSpeed

__all__ = ["SpeedEstimate", "SPEED_SOURCES", "CONFIDENCE_CAP", "estimate_speed",
           "line_threshold", "OrbitLine", "orbit_1x_line"]

#: Where a speed came from.
SPEED_SOURCES: tuple[str, ...] = ("gear", "orbit_1x", "nominal")

#: Largest confidence a regime call may carry, by speed source. The gear measures the speed
#: (to ~1e-4). An orbit 1X line confirmed by the nominal speed is measured too (to a fraction
#: of a bin) and known to be the 1X. An unconfirmed orbit line (no nominal speed) may be a
#: forward whirl rather than the 1X, and a nominal speed is a set point, not a measurement
#: (motor slip and controller error reach a few %): both are worse than the ~1 % to which
#: the kinematic regime tests compare the whirl with the speed, so a regime call resting on
#: them is no better than even odds on those tests: 0.5.
CONFIDENCE_CAP: dict[str, float] = {"gear": 1.0, "orbit_1x": 1.0, "orbit_1x_unconfirmed": 0.5,
                                    "nominal": 0.5}

#: Bins either side of a candidate line kept out of its noise floor (the Hann main lobe is
#: +-2 bins) and the reference bins taken either side (every second bin).
_GUARD_BINS = 3
_REF_CELLS_PER_SIDE = 16


@dataclass(frozen=True)
class SpeedEstimate:
    """The speed a record is processed with (see :func:`estimate_speed`).

    Attributes
    ----------
    speed_hz : ndarray
        Shaft speed per sample (rev/s): the gear's instantaneous speed, or a constant.
    mean_speed_hz : float
        Its mean.
    source : {"gear", "orbit_1x", "nominal"}
        Where it came from.
    reason : str
        Why this source and not a better one (empty for the gear).
    confidence_cap : float
        Largest confidence a result resting on this speed may carry (see
        :data:`CONFIDENCE_CAP`).
    line_to_floor : float
        Power of the orbit's strongest forward line in the searched band over its local
        noise floor (NaN when the orbit was not searched).
    threshold : float
        The detection threshold on ``line_to_floor`` (NaN when not searched).
    """

    speed_hz: NDArray[np.float64]
    mean_speed_hz: float
    source: str
    reason: str
    confidence_cap: float
    line_to_floor: float = float("nan")
    threshold: float = float("nan")


def line_threshold(n_ref: int, rank: int, false_alarm: float, n_bins: int = 1) -> float:
    """Threshold ``T`` on ``power / floor`` for an ordered-statistic CFAR detector.

    Parameters
    ----------
    n_ref : int
        Reference cells ``m`` (independent, exponential under noise).
    rank : int
        The floor is the ``rank``-th smallest reference cell (1-based).
    false_alarm : float
        Probability that noise alone crosses ``T`` in any of ``n_bins`` bins.
    n_bins : int
        Bins searched.

    Returns
    -------
    float
        ``T`` with ``prod_{i<rank} (m - i) / (m - i + T) = 1 - (1 - false_alarm)^(1/n_bins)``.
    """
    m = int(check_number(n_ref, "n_ref", integer=True, minimum=1))
    k = int(check_number(rank, "rank", integer=True, minimum=1, maximum=m))
    p = check_number(false_alarm, "false_alarm", positive=True, maximum=0.5)
    nb = int(check_number(n_bins, "n_bins", integer=True, minimum=1))
    p_cell = -math.expm1(math.log1p(-p) / nb)
    i = np.arange(k)

    def log_pfa(t: float) -> float:
        return float(np.sum(np.log(m - i) - np.log(m - i + t)))

    lo, hi = 0.0, 1.0
    while log_pfa(hi) > math.log(p_cell):
        hi *= 2
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if log_pfa(mid) > math.log(p_cell):
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-9 * hi:
            break
    return hi


@dataclass(frozen=True)
class OrbitLine:
    """The strongest forward line of an orbit in a band, against its local noise floor."""

    frequency_hz: float
    line_to_floor: float
    threshold: float
    detected: bool
    n_bins: int


def orbit_1x_line(z: ArrayLike, sample_rate_hz: float, f_lo_hz: float, f_hi_hz: float, *,
                  false_alarm: float = 1e-3) -> OrbitLine | None:
    """The strongest forward line of ``z`` in ``[f_lo_hz, f_hi_hz]`` and whether it is real.

    The line must be a local maximum of the spectrum (not the skirt of a line outside the
    band) and its power must exceed the ordered-statistic CFAR threshold (module notes).
    None when the band holds no bin of the spectrum.
    """
    fs = float(sample_rate_hz)
    spec = full_spectrum(z, fs, window="hann")
    df = spec.bin_hz
    nyq = fs / 2
    lo, hi = max(f_lo_hz, 3 * df), min(f_hi_hz, nyq - (_GUARD_BINS + 1) * df)
    f = spec.freq_hz
    power = np.abs(spec.spectrum) ** 2
    band = np.flatnonzero((f >= lo) & (f <= hi))
    if band.size == 0:
        return None
    c = int(band[np.argmax(power[band])])
    local_max = power[c] >= power[c - 1] and power[c] >= power[c + 1]
    offs = _GUARD_BINS + 1 + 2 * np.arange(_REF_CELLS_PER_SIDE)
    ref = np.concatenate((c - offs, c + offs))
    ref = ref[(ref >= 0) & (ref < f.size)]
    ref = ref[(f[ref] >= 2 * df) & (f[ref] < nyq)]  # forward side, clear of DC leakage
    if ref.size < 4:
        return None
    cells = np.sort(power[ref])
    rank = ref.size // 2 + 1
    floor = float(cells[rank - 1])
    thr = line_threshold(ref.size, rank, false_alarm, band.size)
    ratio = float(power[c] / floor) if floor > 0 else math.inf
    freq = float(f[c])
    if local_max and 0 < c < f.size - 1:
        # sub-bin position: Jacobsen on the complex Hann spectrum (exact for a tone)
        a, b, d = spec.spectrum[c - 1], spec.spectrum[c], spec.spectrum[c + 1]
        den = 2 * b - a - d
        if den != 0:
            freq += float(np.clip(2 * np.real((a - d) / den), -0.5, 0.5)) * df
    return OrbitLine(freq, ratio, thr, bool(local_max and ratio > thr), int(band.size))


def estimate_speed(gear: GearSpeed | None, orbit_z: ArrayLike | None, sample_rate_hz: float,
                   nominal_speed_hz: float | None = None, *, n_samples: int | None = None,
                   false_alarm: float = 1e-3, nominal_tolerance: float = 0.05,
                   max_speed_hz: float | None = None) -> SpeedEstimate:
    """The record's speed: gear, else a real orbit 1X line, else the nominal; never a guess.

    Parameters
    ----------
    gear : GearSpeed or None
        The gear's result (:func:`rubexp.signal.speed.gear_speed`); None without a gear.
    orbit_z : array_like or None
        Rotor orbit ``x + i y`` in the spin frame (forward = positive frequency).
    sample_rate_hz : float
        Sample rate (Hz).
    nominal_speed_hz : float, optional
        The record's stated speed; None (or 0) when it states none.
    n_samples : int, optional
        Samples in the record (default: the gear's or the orbit's length).
    false_alarm : float
        Probability that an orbit holding only noise shows a 1X line (default 1e-3: one
        such record in a thousand).
    nominal_tolerance : float
        How far (relative) the orbit's 1X may lie from the nominal speed (default 5 %).
    max_speed_hz : float, optional
        Highest speed searched without a nominal (default: Nyquist).

    Returns
    -------
    SpeedEstimate

    Raises
    ------
    RecordError
        ``no speed: ...`` when the gear is unusable, the orbit holds no forward line clearly
        above its noise, and no nominal speed is stated.
    """
    fs = check_number(sample_rate_hz, "sample_rate_hz", positive=True)
    check_number(false_alarm, "false_alarm", positive=True, maximum=0.5)
    tol = check_number(nominal_tolerance, "nominal_tolerance", positive=True, maximum=0.5)
    nominal = None
    if nominal_speed_hz is not None and nominal_speed_hz != 0:
        nominal = check_number(nominal_speed_hz, "nominal_speed_hz", positive=True)
    if n_samples is None:
        if gear is not None:
            n_samples = len(gear.speed_hz)
        elif orbit_z is not None:
            n_samples = len(np.asarray(orbit_z))
        else:
            raise RecordError("no speed: neither a gear nor an orbit to measure it from")
    n = int(check_number(n_samples, "n_samples", integer=True, minimum=1))
    if gear is not None and gear.usable:
        sp = np.asarray(gear.speed_hz, dtype=float)
        return SpeedEstimate(sp, float(gear.mean_speed_hz), "gear", "", CONFIDENCE_CAP["gear"])
    why_gear = "no gear channel" if gear is None else f"gear unusable ({gear.reason})"
    line: OrbitLine | None = None
    why_orbit = "no orbit"
    if orbit_z is not None:
        z = np.asarray(orbit_z)
        dur = z.shape[0] / fs
        if nominal is not None:
            lo, hi = nominal * (1 - tol), nominal * (1 + tol)
            where = f"within {100 * tol:.0f} % of the nominal {nominal:.4g} Hz"
        else:
            lo, hi = 2.0 / dur, fs / 2 if max_speed_hz is None else float(max_speed_hz)
            where = f"between {lo:.3g} and {min(hi, fs / 2):.4g} Hz"
        if lo >= fs / 2:
            why_orbit = (f"the 1X {where} lies above the Nyquist frequency {fs / 2:.4g} Hz "
                         "of the orbit")
        else:
            line = orbit_1x_line(z, fs, lo, hi, false_alarm=false_alarm)
            if line is None:
                why_orbit = f"the orbit's spectrum has no bin {where}"
            elif line.detected and lo <= line.frequency_hz <= hi:
                cap = CONFIDENCE_CAP["orbit_1x" if nominal is not None
                                     else "orbit_1x_unconfirmed"]
                confirm = (f"within {100 * tol:.0f} % of the nominal {nominal:.4g} Hz"
                           if nominal is not None else
                           "not confirmed as the 1X: the record states no nominal speed")
                return SpeedEstimate(
                    np.full(n, line.frequency_hz), line.frequency_hz, "orbit_1x",
                    f"{why_gear}; the orbit's forward 1X line at {line.frequency_hz:.4g} Hz "
                    f"({line.line_to_floor:.3g} x its noise floor, threshold "
                    f"{line.threshold:.3g} x), {confirm}", cap, line.line_to_floor,
                    line.threshold)
            else:
                why_orbit = (f"no forward line of the orbit stands above its noise {where} "
                             f"(strongest {line.line_to_floor:.3g} x the noise floor, "
                             f"threshold {line.threshold:.3g} x for a false-alarm probability "
                             f"of {false_alarm:g})")
    ratio = line.line_to_floor if line is not None else float("nan")
    thr = line.threshold if line is not None else float("nan")
    if nominal is not None:
        return SpeedEstimate(np.full(n, nominal), nominal, "nominal",
                             f"{why_gear}; {why_orbit}; the nominal speed is used",
                             CONFIDENCE_CAP["nominal"], ratio, thr)
    raise RecordError(f"no speed: {why_gear}, {why_orbit}, and the record states no "
                      "nominal speed")

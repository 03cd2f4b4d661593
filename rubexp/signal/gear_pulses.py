"""Gear pulses from samples: Schmitt trigger, thresholds for few samples per tooth, timing.

See :mod:`rubexp.signal.speed` for how the pulse times are used and the accuracy measured.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import median_filter

from rubexp.signal.gear_decode import IRREGULAR_MAX

__all__ = ["schmitt_pulses", "schmitt_thresholds", "sampling_losses", "expected_losses"]


def schmitt_pulses(x: NDArray, low: float, high: float, level: float, fs: float
                    ) -> tuple[NDArray, int]:
    """Pulse times (s): the middle of each pulse's rising and falling crossings of ``level``.

    A Schmitt trigger (high at ``x >= high``, low at ``x <= low``, its state held in between)
    finds the pulses; each edge is timed where the signal crosses ``level``, by linear
    interpolation between the two samples around it. The middle of a pulse does not move with
    ``level`` on a symmetric pulse, and the interpolation biases of its two edges cancel
    (``level - 0.5`` sample on a rising step, ``0.5 - level`` on a falling one), so pulse
    times keep one reference whatever thresholds the sampling asks for. A pulse cut by the
    record's start or end is left out. Widths, in local pitches, tell two more cases apart
    (tolerance: one sample for the two edges' quantisation plus 5 robust standard deviations
    of the widths, under half a pitch): a pulse
    a pitch wider than the median is two pulses merged (the gap between them fell between
    samples), timed from its two edges and the median half width; any other pulse wider than
    the median by more is corrupted (a glitch merged into it) and dropped, its tooth then
    filled.

    Returns
    -------
    times : ndarray
        Pulse times (s).
    dropped : int
        Corrupted pulses dropped.
    """
    state = np.full(x.shape, np.nan)
    state[x >= high] = 1.0
    state[x <= low] = 0.0
    known = np.flatnonzero(~np.isnan(state))
    if known.size == 0:
        return np.zeros(0), 0
    # forward-fill the state between threshold crossings (hysteresis)
    idx = np.maximum.accumulate(np.where(~np.isnan(state), np.arange(len(x)), 0))
    filled = state[idx]
    filled[: known[0]] = state[known[0]]
    rise = np.flatnonzero((filled[1:] == 1.0) & (filled[:-1] == 0.0)) + 1
    fall = np.flatnonzero((filled[1:] == 0.0) & (filled[:-1] == 1.0)) + 1
    fall = fall[fall > rise[0]] if rise.size else fall
    rise = rise[: fall.size]  # rises and falls alternate: pair each rise with the next fall
    if rise.size == 0:
        return np.zeros(0), 0
    below = np.flatnonzero(x < level)
    above = np.flatnonzero(x >= level)
    jb = np.searchsorted(below, rise) - 1  # last sample below level before each rise
    ma = np.searchsorted(above, fall) - 1  # last sample at or above before each fall
    ok = (jb >= 0) & (ma >= 0)  # a rise already under way at the first sample is cut
    if not ok.all():
        rise, fall, jb, ma = rise[ok], fall[ok], jb[ok], ma[ok]
        if rise.size == 0:
            return np.zeros(0), 0
    j, m = below[jb], above[ma]
    t_up = j + (level - x[j]) / (x[j + 1] - x[j])
    t_down = m + (x[m] - level) / (x[m] - x[m + 1])
    width = t_down - t_up
    centre = 0.5 * (t_up + t_down)
    if width.size < 4:
        return centre / fs, 0
    # widths in pitches (a speed ramp changes both alike); the local pitch from the rises
    step = np.diff(t_up)
    pitch = median_filter(np.concatenate((step, step[-1:])), size=15, mode="nearest")
    rel = width / pitch
    dev = rel - float(np.median(rel))
    # the two edges' quantisation (one sample), plus 5 robust standard deviations of the
    # widths (noise on slow edges, tooth-to-tooth width differences), at least 2 % of a
    # pitch; never half a pitch, beyond which a width no longer tells one pulse from two
    sigma = 1.4826 * float(np.median(np.abs(dev)))
    tol = np.minimum(1.0 / pitch + max(5 * sigma, 0.02), IRREGULAR_MAX)
    two = np.abs(dev - 1) <= tol
    bad = (dev > tol) & ~two
    half = 0.5 * (width - pitch * dev)  # the usual half width, in samples
    times = np.concatenate((centre[~two & ~bad], (t_up + half)[two], (t_down - half)[two]))
    return np.sort(times) / fs, int(np.count_nonzero(bad))


def sampling_losses(frac_above: NDArray, frac_below: NDArray, spt: float, margin: float
                    ) -> NDArray:
    """Expected share of pulses lost between samples: a pulse above the upper threshold for
    ``w`` of a pitch holds no sample with probability ``max(0, 1 - w s)`` (same for a gap)."""
    return (np.maximum(0.0, 1 - frac_above * spt / margin)
            + np.maximum(0.0, 1 - frac_below * spt / margin))


def schmitt_thresholds(x: NDArray, lo_lvl: float, hi_lvl: float, hyst: float, min_hyst: float,
                spt_min: float) -> tuple[float, float]:
    """Schmitt thresholds: the default band, or the one that loses the fewest pulses.

    Each pulse holds a sample above the upper threshold when the pulse stays above it for at
    least one sample interval, i.e. when at least ``1 / s`` of all samples lie above it; the
    same for each gap below the lower one. The default band is kept when it passes this with
    a 10 % margin (pulse-to-pulse variation); otherwise the widest band (down to
    ``min_hysteresis``) that does, nearest the mid level; failing that the band that loses the
    fewest pulses with that margin. Thresholds stay ``min_hysteresis`` of the span inside the
    signal's extremes (away from the noise on the plateaus).
    """
    span = hi_lvl - lo_lvl
    mid = 0.5 * (lo_lvl + hi_lvl)
    xs = np.sort(x)
    n = xs.size

    def fractions(lo: NDArray, hi: NDArray) -> tuple[NDArray, NDArray]:
        return (1 - np.searchsorted(xs, hi, "left") / n, np.searchsorted(xs, lo, "right") / n)

    lo_d, hi_d = mid - hyst * span / 2, mid + hyst * span / 2
    fa, fb = fractions(np.array([lo_d]), np.array([hi_d]))
    if sampling_losses(fa, fb, spt_min, 1.1)[0] == 0:
        return lo_d, hi_d
    floor_, ceil_ = lo_lvl + min_hyst * span, hi_lvl - min_hyst * span
    widths = np.geomspace(max(hyst, min_hyst), min_hyst, 8) * span
    best: tuple[float, float, float] | None = None
    for w in widths:
        lo = np.linspace(floor_, ceil_ - w, 65)
        if lo.size == 0 or ceil_ - w < floor_:
            continue
        fa, fb = fractions(lo, lo + w)
        ok = np.flatnonzero(sampling_losses(fa, fb, spt_min, 1.1) == 0)
        if ok.size:
            i = ok[np.argmin(np.abs(lo[ok] + w / 2 - mid))]
            return float(lo[i]), float(lo[i] + w)
        loss = sampling_losses(fa, fb, spt_min, 1.1)
        i = int(np.argmin(loss + 1e-9 * np.abs(lo + w / 2 - mid) / span))
        if best is None or loss[i] < best[0]:
            best = (float(loss[i]), float(lo[i]), float(lo[i] + w))
    if best is None:
        return lo_d, hi_d
    return best[1], best[2]


def expected_losses(x: NDArray, lo_t: float, hi_t: float, spt: NDArray) -> float:
    """Pulses expected to fall between samples over the record, for intervals of ``spt``
    samples (see :func:`sampling_losses`; with its 10 % margin, so an upper estimate)."""
    fa, fb = np.array([np.mean(x >= hi_t)]), np.array([np.mean(x <= lo_t)])
    s = np.asarray(spt, dtype=float)
    return float(np.sum(np.maximum(0.0, 1 - fa * s / 1.1) + np.maximum(0.0, 1 - fb * s / 1.1)))

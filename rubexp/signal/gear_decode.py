"""Gear pulses against the wheel's geometry: tooth positions, repairs, the gap, angle and speed.

A wheel has ``teeth`` tooth positions a pitch ``2 pi / teeth`` apart; ``missing_teeth``
consecutive positions carry no tooth (a "60-2" wheel: 60 positions, 58 teeth). Each pulse is
given the tooth position it came from (an integer counted in pitches), from the ratio of its
interval to a local pitch estimate. The local pitch is taken over one revolution
(``(t[i + P] - t[i]) / teeth`` for the ``P`` pulses of a revolution), which holds for any wheel
geometry and averages the sampling quantisation of the edges over a whole revolution.

Repairs, in order:

1. a pulse is spurious when its two intervals make a whole number of pitches together but
   not apart (their counts do not add up, or one is under half a pitch); so is a pulse at
   either end less than half a pitch from its neighbour;
2. positions are counted (``k = round(interval / pitch)``);
3. with ``missing_teeth > 0`` the gap is the residue class of ``missing_teeth`` consecutive
   positions that is empty in every revolution; pulses inside it are spurious, and it is the
   once-per-revolution mark (angle 0 at the first tooth after it);
4. every other empty position lost its pulse and is filled by interpolation in position
   (a parabola through the neighbours).

A position empty in most revolutions is not a fault but geometry the rig does not describe,
and a gap that is not there is the rig's mistake too: both are reported as a mismatch, with
the ``missing_teeth`` the pulses show.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import PchipInterpolator
from scipy.ndimage import median_filter

__all__ = ["Decoded", "decode_pulses", "pitch_reference", "position_pitch", "revolutions",
           "angle_and_speed", "angle_per_sample", "speed_per_sample"]


#: Largest distance (in pitches) from a whole number of pitches an interval may have and still
#: be counted: the count is decided half way, and a healthy gear's timing errors beyond the
#: sampling (jitter, noise, tooth-spacing errors) stay within 5 % of a pitch of that.
IRREGULAR_MAX = 0.45


@dataclass(frozen=True)
class Decoded:
    """Pulse times matched to the wheel (see :func:`decode_pulses`).

    Attributes
    ----------
    times_s : ndarray
        Pulse times after repair (measured and filled), ascending.
    positions : ndarray of int
        Tooth position of each pulse in pitches from the reference tooth (``ref_position``):
        ``2 pi positions / teeth`` is the nominal shaft angle of the pulse.
    measured : ndarray of bool
        False for the filled pulses.
    ref_position : int
        Position (pitches from the first pulse) whose angle is 0 (mod 2 pi): the first tooth
        after the gap, or the first pulse when the wheel has no mark.
    absolute : bool
        Whether ``ref_position`` is a once-per-revolution mark (gap found, or one tooth).
    n_filled, n_removed : int
        Pulses filled where lost, spurious pulses removed.
    problem : str
        Non-empty when the pulse train does not match the wheel described (the reason).
    """

    times_s: NDArray[np.float64]
    positions: NDArray[np.int64]
    measured: NDArray[np.bool_]
    ref_position: int
    absolute: bool
    n_filled: int
    n_removed: int
    problem: str = ""


def pitch_reference(times: NDArray, per_rev: int, quantisation_s: float
                    ) -> NDArray[np.float64]:
    """Local pitch (s) for each interval of ``times``, before the positions are known.

    The mean of the single-pitch intervals over two revolutions: an interval is single when
    it is within half a local pitch (plus half a sample) of it (a single pitch is within one sample
    of ``p``, a double at least ``2 p - 1`` samples; the two separate above 2 samples per
    tooth). A median alone would be biased by the sampling (intervals of 2 or 3 samples
    give a median of 2 for a pitch of 2.2); the mean is not, and ignores lost and gap
    intervals. Needs most intervals single (``per_rev >= 3`` on a wheel with a gap).
    """
    dt = np.diff(times)
    w = max(2 * per_rev + 1, 15) | 1  # two revolutions, 15 pulses at least
    p = median_filter(dt, size=w, mode="nearest")
    for _ in range(2):
        single = ((dt <= 1.5 * p + 0.5 * quantisation_s)
                  & (dt >= 0.5 * p - 0.5 * quantisation_s))
        num, den = _window_sum(np.where(single, dt, 0.0), w), _window_sum(single * 1.0, w)
        p = np.where(den >= 1, num / np.maximum(den, 1), p)
    return p


def _window_sum(a: NDArray, w: int) -> NDArray[np.float64]:
    """Sum over a centred window of ``w`` samples, truncated at the ends (no padding)."""
    c = np.concatenate(([0.0], np.cumsum(a)))
    i = np.arange(a.size)
    lo, hi = np.clip(i - w // 2, 0, a.size), np.clip(i + w // 2 + 1, 0, a.size)
    return c[hi] - c[lo]


def position_pitch(times: NDArray, positions: NDArray, teeth: int) -> NDArray[np.float64]:
    """Local pitch (s) for each interval once positions are known: the revolution centred on
    it (time over positions between the pulses nearest half a revolution either side; six
    pitches at least; the whole record when shorter). Exact for any gap; sampling error
    ~1 / (teeth s)."""
    mid = 0.5 * (positions[1:] + positions[:-1])
    half = 0.5 * max(teeth, 6)  # a keyphasor's pitch is judged over six revolutions
    j0 = np.clip(np.searchsorted(positions, mid - half, "right") - 1, 0, None)
    j1 = np.clip(np.searchsorted(positions, mid + half, "left"), None, positions.size - 1)
    # never less than the interval itself
    j0 = np.minimum(j0, np.arange(mid.size))
    j1 = np.maximum(j1, np.arange(mid.size) + 1)
    return (times[j1] - times[j0]) / (positions[j1] - positions[j0])


def _near(r: NDArray, tol: NDArray) -> NDArray[np.bool_]:
    return np.abs(r - np.rint(r)) <= tol


def _remove_spurious(times: NDArray, per_rev: int, tol_rel: float, quant_s: float
                     ) -> tuple[NDArray, int]:
    removed = 0
    for _ in range(10):
        dt = np.diff(times)
        if dt.size < 3:
            break
        ref = pitch_reference(times, per_rev, quant_s)
        r = dt / ref
        tol = np.minimum(tol_rel + quant_s / ref, IRREGULAR_MAX)
        a, b = r[:-1], r[1:]
        ka, kb, kab = np.rint(a), np.rint(b), np.rint(a + b)
        merged_ok = _near(a + b, np.maximum(tol[:-1], tol[1:])) & (kab >= 1)
        # the pulse between breaks the count (two pulses counted in one pitch), leaves less
        # than half a pitch on one side, or leaves two intervals that are both not whole
        odd = ((ka + kb != kab) | (ka == 0) | (kb == 0)
               | (~_near(a, tol[:-1]) & ~_near(b, tol[1:])))
        cand = np.flatnonzero(merged_ok & odd)
        if cand.size == 0:
            break
        # never two neighbours at once: of neighbouring candidates, the one whose removal
        # leaves the interval closest to whole pitches
        resid = np.abs(a + b - kab)[cand]
        taken = np.zeros(r.size + 1, dtype=bool)
        for i in cand[np.argsort(resid, kind="stable")]:
            if not (taken[i] or taken[i + 2]):
                taken[i + 1] = True
        bad = np.flatnonzero(taken)
        times = np.delete(times, bad)
        removed += bad.size
    # either end: an interval shorter than half a pitch is a glitch (removed, counted); one
    # that is not a whole number of pitches ends in a pulse the record cut (dropped)
    for _ in range(4):
        if times.size < 4:
            break
        ref = pitch_reference(times, per_rev, quant_s)
        r = np.diff(times) / ref
        tol = np.minimum(tol_rel + quant_s / ref, IRREGULAR_MAX)
        if r[0] < 0.5 or r[-1] < 0.5:
            times, removed = (times[1:], removed + 1) if r[0] < 0.5 else (times[:-1],
                                                                           removed + 1)
        elif not _near(r[:1], tol[:1])[0]:
            times = times[1:]
        elif not _near(r[-1:], tol[-1:])[0]:
            times = times[:-1]
        else:
            break
    return times, removed


def _systematic(missing_rel: NDArray, span: int, teeth: int) -> NDArray[np.int64]:
    """Residues (mod teeth) empty in at least two revolutions and in most of those seen."""
    if missing_rel.size == 0 or teeth < 2:
        return np.zeros(0, dtype=np.int64)
    occ = np.bincount(np.arange(span + 1) % teeth, minlength=teeth)
    miss = np.bincount(missing_rel % teeth, minlength=teeth)
    return np.flatnonzero((miss >= 2) & (miss > 0.5 * occ)).astype(np.int64)


def _block_width(residues: NDArray, teeth: int) -> int:
    """Longest run of consecutive residues (cyclic)."""
    present = np.zeros(teeth, dtype=bool)
    present[residues] = True
    if present.all():
        return teeth
    best = run = 0
    for v in np.concatenate((present, present)):
        run = run + 1 if v else 0
        best = max(best, run)
    return min(best, teeth)


def decode_pulses(times: NDArray, teeth: int, missing_teeth: int, *, repair_tolerance: float,
                  quantisation_s: float, sampling_losses: bool = False) -> Decoded:
    """Match pulse times to the wheel's tooth positions and repair them.

    Parameters
    ----------
    times : ndarray
        Pulse times (s), ascending, at least 3.
    teeth, missing_teeth : int
        Tooth positions per revolution and consecutive positions without a tooth.
    repair_tolerance : float
        Relative tolerance on an interval being a whole number of pitches, beyond the edge
        timing quantisation.
    quantisation_s : float
        Bound on an interval's timing error from sampling (s): one sample interval (each
        edge within half a sample for a step edge).
    sampling_losses : bool
        Whether pulses are expected to fall between samples; their places then recur every
        revolution at a steady speed, so recurring empty positions are not taken for
        geometry the rig does not describe.

    Returns
    -------
    Decoded
    """
    per_rev = teeth - missing_teeth
    times, removed = _remove_spurious(times, per_rev, repair_tolerance, quantisation_s)
    dt = np.diff(times)
    ref = pitch_reference(times, per_rev, quantisation_s)
    k = np.maximum(np.rint(dt / ref), 1).astype(np.int64)
    pos = np.concatenate(([0], np.cumsum(k)))
    for _ in range(3):  # recount against the revolution pitch
        k2 = np.maximum(np.rint(dt / position_pitch(times, pos, teeth)), 1).astype(np.int64)
        if np.array_equal(k2, k):
            break
        k = k2
        pos = np.concatenate(([0], np.cumsum(k)))
    span = int(pos[-1])
    present = np.zeros(span + 1, dtype=bool)
    present[pos] = True
    missing = np.flatnonzero(~present)
    ref_pos, absolute, problem = 0, teeth == 1, ""
    gap = np.zeros(span + 1, dtype=bool)  # positions that are the wheel's gap
    if missing_teeth > 0:
        hist = np.bincount(missing % teeth, minlength=teeth)
        score = np.array([hist[(c + np.arange(missing_teeth)) % teeth].sum()
                          for c in range(teeth)])
        c = int(np.argmax(score))
        rel = (np.arange(span + 1) - c) % teeth
        gap = rel < missing_teeth
        starts = np.arange(c, span + 1, teeth)
        full = starts[starts + missing_teeth - 1 <= span]  # gap windows wholly in the record
        empty = [not present[s: s + missing_teeth].any() for s in full]
        if full.size:
            if sum(empty) <= 0.5 * full.size:
                problem = (f"no gap of {missing_teeth} missing teeth once per revolution "
                           f"({full.size} revolutions seen)")
                seen = _systematic(missing, span, teeth)
                w = _block_width(seen, teeth) if seen.size else 0
                if w and w == seen.size:
                    problem += (f": the wheel has a gap of {w} (set [gear] missing_teeth = {w} "
                                "in rig.toml)")
                elif missing.size == 0:
                    problem += (": no tooth position is ever empty (a wheel without a gap: "
                                "[gear] missing_teeth = 0)")
            else:
                # the first tooth after a gap, at or before the first pulse
                ref_pos = (c + missing_teeth) % teeth
                ref_pos -= teeth if ref_pos > 0 else 0
                absolute = True
                # a tie: another placement of the gap as well supported cannot be told apart
                if np.count_nonzero(score == score[c]) > 1:
                    absolute = False
        in_gap = np.flatnonzero(gap[pos])
        if not problem and in_gap.size:  # glitches where the wheel has no tooth
            keep = ~gap[pos]
            times, pos = times[keep], pos[keep]
            removed += int(in_gap.size)
            present[:] = False
            present[pos] = True
            missing = np.flatnonzero(~present)
    lost = missing[~gap[missing]]
    sysres = np.zeros(0, dtype=np.int64) if sampling_losses else _systematic(lost, span, teeth)
    # geometry, not faults: one block of positions, empty in most revolutions, that accounts
    # for most of the lost pulses (a noise-triggered train loses pulses everywhere)
    w = _block_width(sysres, teeth) if sysres.size else 0
    explained = np.isin(lost % teeth, sysres).mean() if lost.size else 0.0
    if not problem and sysres.size and w == sysres.size and explained >= 0.8:
        if missing_teeth == 0:
            problem = (f"{w} consecutive tooth position(s) empty in every revolution: a wheel "
                       f"with missing teeth (set [gear] missing_teeth = {w} in rig.toml)")
        else:
            problem = (f"{w} tooth position(s) besides the gap of {missing_teeth} empty in "
                       "every revolution: the wheel has more missing teeth")
    measured = np.ones(pos.size, dtype=bool)
    if lost.size:
        fill_t = _fill_times(lost, pos, times)
        order = np.argsort(np.concatenate((pos, lost)), kind="stable")
        times = np.concatenate((times, fill_t))[order]
        measured = np.concatenate((measured, np.zeros(lost.size, dtype=bool)))[order]
        pos = np.concatenate((pos, lost))[order]
    if not absolute:
        ref_pos = int(pos[0])
    return Decoded(times, (pos - ref_pos).astype(np.int64), measured, ref_pos, absolute,
                   int(lost.size), int(removed), problem)


def _fill_times(lost: NDArray, pos: NDArray, times: NDArray) -> NDArray[np.float64]:
    """Times of lost pulses: a parabola in position through the three measured pulses either
    side (a speed ramp is followed; the line through the neighbours when fewer)."""
    out = np.interp(lost, pos, times)
    if pos.size < 4:
        return out
    j = np.searchsorted(pos, lost)
    for i, (p, jj) in enumerate(zip(lost, j, strict=True)):
        sl = slice(max(jj - 3, 0), min(jj + 3, pos.size))
        x = pos[sl] - p
        if x.size >= 4 and x.min() < 0 < x.max():
            out[i] = np.polyval(np.polyfit(x.astype(float), times[sl], 2), 0.0)
    return out


def revolutions(times: NDArray, positions: NDArray, teeth: int
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Start positions and durations (s) of every whole revolution between two pulses."""
    j = np.searchsorted(positions, positions + teeth)
    ok = j < positions.size
    ok[ok] = positions[j[ok]] == positions[ok] + teeth
    return positions[ok].astype(float), times[j[ok]] - times[ok]


def angle_and_speed(times: NDArray, positions: NDArray, measured: NDArray, teeth: int
                    ) -> tuple[NDArray, NDArray, NDArray]:
    """Pulse angles (rad, geometry compensated) and speed samples (time s, rev/s).

    ``positions`` are relative to the reference tooth (angle 0 there). With two revolutions
    or more the angle of each tooth is its mean share of the revolution time (tooth-spacing
    errors compensated); otherwise the nominal pitch. Speed is one revolution over its
    duration, at its middle; on a record shorter than a revolution, the mean over the record.
    """
    rev_pos, rev_t = revolutions(times, positions, teeth)
    rev_idx = np.floor_divide(positions, teeth)
    res = positions - rev_idx * teeth
    angle = 2 * np.pi * positions / teeth
    span_rev = (positions[-1] - positions[0]) / teeth
    if span_rev >= 2 and rev_t.size and teeth > 1:
        dt = np.diff(times)
        k = np.diff(positions)
        centre = positions[:-1] + 0.5 * k - 0.5 * teeth
        rv = rev_t[np.clip(np.searchsorted(rev_pos, centre), 0, rev_t.size - 1)]
        frac = dt / rv
        both = measured[:-1] & measured[1:]
        start = res[:-1]
        w = both.astype(float)
        num = np.bincount(start, frac * w, teeth)
        den = np.bincount(start, w, teeth)
        # a tooth seen only through filled intervals keeps its nominal share (k pitches)
        seen = np.bincount(start, minlength=teeth) > 0
        k_mean = np.bincount(start, k.astype(float), teeth) / np.maximum(
            np.bincount(start, minlength=teeth), 1)
        share = np.where(den > 0, num / np.maximum(den, 1e-300), k_mean / teeth)
        share = np.where(seen, share, 0.0)
        share /= share.sum()
        phi = np.concatenate(([0.0], np.cumsum(2 * np.pi * share)))[:teeth]
        angle = 2 * np.pi * rev_idx + phi[res]
    if rev_t.size:
        j = np.searchsorted(positions, rev_pos + teeth)
        i = np.searchsorted(positions, rev_pos)
        speed_t = 0.5 * (times[i] + times[j])
        speed_v = 1.0 / rev_t
    else:
        mean = (positions[-1] - positions[0]) / teeth / (times[-1] - times[0])
        speed_t = 0.5 * (times[1:] + times[:-1])
        speed_v = np.full(speed_t.size, mean)
    return angle, speed_t, speed_v


def speed_per_sample(t: NDArray, speed_t: NDArray, speed_v: NDArray) -> NDArray[np.float64]:
    """Speed at the sample times: linear between the revolution speeds, and beyond the first
    and last the straight line fitted to the speeds of the revolution nearest that end (three
    at least), so that a ramp keeps its slope over the half revolution at each end."""
    out = np.interp(t, speed_t, speed_v)
    if speed_t.size < 3:
        return out
    span = 1.0 / float(np.median(speed_v))  # one revolution (s)
    for end in (0, -1):
        near = np.abs(speed_t - speed_t[end]) <= span
        if np.count_nonzero(near) < 3:
            near = np.zeros(speed_t.size, dtype=bool)
            near[slice(0, 3) if end == 0 else slice(-3, None)] = True
        slope, icpt = np.polyfit(speed_t[near] - speed_t[end], speed_v[near], 1)
        beyond = t < speed_t[0] if end == 0 else t > speed_t[-1]
        out[beyond] = icpt + slope * (t[beyond] - speed_t[end])
    return out


def angle_per_sample(t: NDArray, times: NDArray, angle_p: NDArray) -> NDArray:
    """Shaft angle per sample: monotone cubic through the pulses, linear beyond them."""
    interp = PchipInterpolator(times, angle_p, extrapolate=False)
    out = interp(t)
    w0 = (angle_p[1] - angle_p[0]) / (times[1] - times[0])
    w1 = (angle_p[-1] - angle_p[-2]) / (times[-1] - times[-2])
    before, after = t < times[0], t > times[-1]
    out[before] = angle_p[0] + w0 * (t[before] - times[0])
    out[after] = angle_p[-1] + w1 * (t[after] - times[-1])
    return out

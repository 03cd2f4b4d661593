"""The gear pickup: a pulse per tooth, made from the shaft angle at the sample instants.

The pickup (an eddy-current detector facing a toothed gear on the shaft) is not behind the
100 Hz low-pass: ``teeth x speed`` (1200 pulses/s at 20 Hz with 60 teeth) lies far above it.
Its signal is a pulse centred on each tooth passing the detector. What the model adds to a
perfect gear, and what processing must cope with:

- the wheel: ``teeth`` positions a pitch ``2 pi / teeth`` apart, of which the last
  ``missing_teeth`` carry no tooth (a "60-2" wheel), so tooth 0, at shaft angle 0, is the
  first tooth after the gap; ``teeth = 1`` is a keyphasor (one pulse per revolution);
- tooth-spacing errors: fixed angular errors per tooth (the same gear in every record);
- jitter: a random timing shift of each pulse (trigger noise), in seconds rms;
- a missing pulse (a tooth the detector did not see) or an extra pulse (a short glitch half
  way between two teeth, half a pulse wide but never narrower than 1.2 sample intervals, so
  it is always sampled; at fewer than ~8 samples per tooth it can merge with a neighbouring
  pulse), placed at random tooth passes away from the record ends;
- additive electrical noise (white; the channel is not filtered).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["PULSE_SHAPES", "GearPulses", "tooth_errors_rad", "gear_signal", "pulse_shape"]

#: Pulse shapes of the gear pickup.
PULSE_SHAPES: tuple[str, ...] = ("trapezoid", "square", "sine")


@dataclass(frozen=True)
class GearPulses:
    """The gear channel of one record and what was done to it.

    Attributes
    ----------
    volts : ndarray
        Pickup output at the sample instants (before noise and ADC).
    n_teeth_passed : int
        Tooth passes whose pulse centre lies inside the record (real teeth only).
    missing_times_s, extra_times_s : ndarray
        Record times of the pulses removed and of the glitches added.
    """

    volts: np.ndarray
    n_teeth_passed: int
    missing_times_s: np.ndarray
    extra_times_s: np.ndarray


def tooth_errors_rad(teeth: int, rms_rad: float, seed: int) -> np.ndarray:
    """Fixed tooth-spacing errors of one gear: tooth ``k`` sits at ``2 pi k / teeth + e_k``.

    Drawn once from ``seed`` (so every record of a rig sees the same gear), mean removed (a
    common shift is only a rotation of the gear on the shaft).
    """
    if rms_rad == 0:
        return np.zeros(teeth)
    e = np.random.default_rng(seed).normal(0.0, rms_rad, teeth)
    return e - e.mean()


def pulse_shape(s: np.ndarray, shape: str, duty: float, edge: float) -> np.ndarray:
    """One pulse on the tooth coordinate ``s`` (teeth from the pulse centre), peak 1.

    ``square``: 1 for ``|s| < duty/2``; ``trapezoid``: the same with linear edges ``edge`` teeth
    wide centred on ``|s| = duty/2``; ``sine``: ``(1 + cos 2 pi s) / 2`` (duty ignored).
    """
    a = np.abs(s)
    if shape == "square":
        return (a < duty / 2).astype(float)
    if shape == "trapezoid":
        return np.clip((duty / 2 - a) / edge + 0.5, 0.0, 1.0)
    if shape == "sine":
        return np.where(a < 0.5, 0.5 * (1 + np.cos(2 * np.pi * s)), 0.0)
    raise ValueError(f"unknown pulse shape {shape!r}")


def _glitch_width(u: np.ndarray, duty: float, edge: float) -> float:
    """Width (teeth) of an extra pulse: half a pulse, but at least 1.2 sample intervals so it
    is never lost between two samples, and at most 60 % of the gap between two pulses."""
    teeth_per_sample = float(np.median(np.abs(np.diff(u)))) if u.size > 1 else 0.0
    return min(max(duty / 2, 1.2 * teeth_per_sample), 0.6 * (1 - duty - edge))


def gear_signal(
    time_s: np.ndarray,
    shaft_angle_rad: np.ndarray,
    speed_hz: np.ndarray,
    *,
    teeth: int,
    errors_rad: np.ndarray,
    amplitude_v: float,
    shape: str,
    duty: float,
    edge: float,
    jitter_s: float,
    missing: int,
    extra: int,
    rng: np.random.Generator,
    missing_teeth: int = 0,
) -> GearPulses:
    """The gear pickup's output at the sample instants.

    Parameters
    ----------
    time_s : ndarray
        Record times of the samples.
    shaft_angle_rad, speed_hz : ndarray
        Shaft angle and speed at those instants.
    teeth : int
        Tooth positions on the wheel (pitch ``2 pi / teeth``).
    errors_rad : ndarray, shape (teeth,)
        Tooth-spacing errors (see :func:`tooth_errors_rad`).
    amplitude_v : float
        Pulse height.
    shape, duty, edge
        Pulse form (see :func:`pulse_shape`); duty and edge in tooth spacings.
    jitter_s : float
        Rms timing jitter of each pulse.
    missing, extra : int
        Pulses to remove and glitches to add.
    rng : numpy Generator
        Source of the jitter and of where pulses go missing.
    missing_teeth : int
        Consecutive positions without a tooth (positions ``teeth - missing_teeth`` to
        ``teeth - 1``): the wheel's gap, a once-per-revolution mark.

    Returns
    -------
    GearPulses
    """
    u = teeth * np.asarray(shaft_angle_rad, dtype=float) / (2 * math.pi)  # tooth coordinate
    k = np.rint(u).astype(np.int64)  # the tooth pass each sample belongs to
    k0, k1 = int(k.min()), int(k.max())
    passes = np.arange(k0, k1 + 1)
    # per-pass centre shift in tooth spacings: the gear's fixed error plus the jitter
    shift = errors_rad[np.mod(passes, teeth)] * teeth / (2 * math.pi)
    if jitter_s > 0:
        f_mean = max(float(np.mean(np.abs(speed_hz))), 1e-9)
        shift = shift + rng.normal(0.0, jitter_s * f_mean * teeth, passes.size)
    s = u - (k + shift[k - k0])
    volts = amplitude_v * pulse_shape(s, shape, duty, edge)
    if not 0 <= missing_teeth < teeth:
        raise ValueError(f"missing_teeth = {missing_teeth} with {teeth} teeth")
    real = np.mod(passes, teeth) < teeth - missing_teeth  # passes of a real tooth
    if missing_teeth:
        volts[~real[k - k0]] = 0.0

    # tooth passes with their centre strictly inside the record, away from the ends
    inside = passes[real & (passes > u[0] + 2) & (passes < u[-1] - 2)]
    n_passed = int(np.count_nonzero(real & (passes + shift >= u[0])
                                    & (passes + shift <= u[-1])))
    missing_times = np.zeros(0)
    extra_times = np.zeros(0)
    if (missing or extra) and inside.size < missing + extra:
        raise ValueError(f"record too short for {missing} missing and {extra} extra pulses")
    if missing or extra:
        chosen = rng.choice(inside, size=missing + extra, replace=False)
        for j, kk in enumerate(chosen):
            centre = kk + shift[kk - k0]
            if j < missing:
                volts[k == kk] = 0.0
                missing_times = np.append(missing_times, np.interp(centre, u, time_s))
            else:  # a short glitch half way to the next tooth
                c = centre + 0.5
                near = np.abs(u - c) < 0.5
                volts[near] = np.maximum(volts[near], amplitude_v * pulse_shape(
                    u[near] - c, shape, _glitch_width(u, duty, edge), edge / 2))
                extra_times = np.append(extra_times, np.interp(c, u, time_s))
    return GearPulses(volts, n_passed, np.sort(missing_times), np.sort(extra_times))

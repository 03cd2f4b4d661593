"""Synthetic gear pickup: smooth tooth pulses with tooth-spacing errors, noise and faults."""

import numpy as np


def gear_signal(fs=20000.0, dur=3.0, f0=20.0, ramp=0.0, teeth=60, tooth_err=0.02, noise=0.02,
                offset=0.0, missing=(), extra=(), seed=0):
    """Return (t, volts, true speed per sample, true shaft angle per sample).

    Tooth j's rising edge sits at shaft angle 2 pi (j + pi/2/(2 pi) - delta_j) / teeth with
    delta_j uniform in +-tooth_err (fraction of a tooth pitch). ``missing`` teeth are
    flattened; ``extra`` teeth get a spurious spike in their low part.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(int(fs * dur)) / fs
    theta = 2 * np.pi * (f0 * t + 0.5 * ramp * t**2)
    psi = teeth * theta
    j = np.floor(psi / (2 * np.pi)).astype(int)
    delta = rng.uniform(-1, 1, teeth) * tooth_err * 2 * np.pi
    v = -np.tanh(4 * np.cos(psi + delta[j % teeth]))
    for m in missing:
        v[j == m] = -np.tanh(4)
    for e in extra:
        idx = np.flatnonzero(j == e)
        ph = (psi[idx] + delta[e % teeth]) % (2 * np.pi)
        v[idx[(ph > 5.6) & (ph < 5.9)]] = 1.0
    v = v + offset + noise * rng.standard_normal(t.size)
    return t, v, f0 + ramp * t, theta


def sim_gear(spt, *, shape="trapezoid", f0=15.0, ramp=0.0, dur=2.0, teeth=60, missing_teeth=0,
             jitter_s=2e-6, noise_v=0.02, tooth_err_rad=5e-4, missing=0, extra=0, seed=0,
             angle0=None, duty=0.4, edge=0.1):
    """The simulator's gear chain (:func:`rubexp.sim.sensors_gear.gear_signal`) sampled at
    ``spt`` samples per pitch at the start speed ``f0`` (Hz), speed ``f0 + ramp t``, a random
    start angle, Gaussian jitter and noise (5 V pulses).

    Returns (fs, t, volts, true speed per sample, true shaft angle per sample, GearPulses).
    """
    from rubexp.sim.sensors_gear import gear_signal as sim_signal
    from rubexp.sim.sensors_gear import tooth_errors_rad

    rng = np.random.default_rng(seed)
    fs = spt * teeth * f0
    t = np.arange(int(dur * fs)) / fs
    a0 = rng.uniform(0, 2 * np.pi) if angle0 is None else angle0
    theta = a0 + 2 * np.pi * (f0 * t + 0.5 * ramp * t**2)
    speed = f0 + ramp * t
    errors = tooth_errors_rad(teeth, tooth_err_rad, 1)
    p = sim_signal(t, theta, speed, teeth=teeth, errors_rad=errors, amplitude_v=5.0, shape=shape,
                   duty=duty, edge=edge, jitter_s=jitter_s,
                   missing=missing, extra=extra, rng=rng, missing_teeth=missing_teeth)
    v = p.volts + rng.normal(0.0, noise_v, t.size)
    return fs, t, v, speed, theta, p

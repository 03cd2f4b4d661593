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

"""The stator's noise floor: the runout that the accelerometers' noise alone gives after the
double integration (pure functions).

A stator that does not move still shows an orbit: its accelerometers' noise, integrated twice
with the high-pass of :mod:`rubexp.signal.integrate`, is a slow random displacement (case 1:
0.19 mm at 2 Hz). :func:`acc_noise_density` estimates the noise from a window,
:func:`run_noise_density` from a run's windows (where some move only by noise),
:func:`noise_floor_m` gives the expected runout of that noise and
:func:`noise_runout_bound_m` the runout it stays below in 95 % of windows: the floor below
which a measured stator runout is noise, not motion.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from rubexp._validate import check_number

__all__ = ["acc_noise_density", "run_noise_density", "noise_floor_m", "noise_runout_bound_m",
           "settled_bound_m", "compute_unit_bound"]


def acc_noise_density(acc_m_s2: ArrayLike, sample_rate_hz: float, highpass_hz: float,
                      lowpass_hz: float) -> float:
    """Noise density of a (complex) acceleration, two-sided, ``(m/s^2)^2 / Hz``.

    The median of the Hann-windowed periodogram over ``highpass / 2 .. lowpass / 2`` (a few
    lines and their leakage occupy a small share of those bins; the periodogram of noise is
    exponentially distributed, so its median is ``ln 2`` times its mean). Broadband motion
    (impacts, stick-slip) raises it: the sensor's own noise is the lower envelope over a run
    (:func:`run_noise_density`).
    """
    fs = check_number(sample_rate_hz, "sample_rate_hz", positive=True)
    hp = check_number(highpass_hz, "highpass_hz", positive=True)
    lp = check_number(lowpass_hz, "lowpass_hz", positive=True)
    a = np.asarray(acc_m_s2, dtype=np.complex128)
    if a.ndim != 1 or a.size < 16:
        return math.nan
    a = a - a.mean()
    w = np.hanning(a.size)
    psd = np.abs(np.fft.fft(a * w)) ** 2 / (fs * np.sum(w**2))
    freq = np.fft.fftfreq(a.size, 1.0 / fs)
    band = (np.abs(freq) >= 0.5 * hp) & (np.abs(freq) <= 0.5 * lp)
    if np.count_nonzero(band) < 8:
        return math.nan
    return float(np.median(psd[band])) / math.log(2.0)


def run_noise_density(densities: Sequence[float]) -> float:
    """The accelerometers' noise density over a run: the lower decile of its windows'
    :func:`acc_noise_density`. The sensors' noise is in every record and motion only adds to
    it (a strong line's leakage, impacts), so the quiet windows give it; a tenth of the
    windows without broadband motion suffices (case 1: its 10 no-rub windows of 74 scatter
    by +-12 % about 3.7e-6 (m/s^2)^2/Hz, the decile is 3.9e-6). NaN without any."""
    x = np.asarray([d for d in densities if d is not None and math.isfinite(d) and d > 0])
    return float(np.percentile(x, 10)) if x.size else math.nan


def noise_floor_m(density: float, highpass_hz: float, lowpass_hz: float, *,
                  quantile: float = 0.99) -> float:
    """The stator runout that acceleration noise of ``density`` gives after integration (m).

    Through the integration's gain ``G(f) / (2 pi f)^2`` (:func:`rubexp.signal.integrate.
    integration_gain`, both signs of frequency) the noise has displacement variance ``s^2``;
    a circular Gaussian orbit of that variance has the ``quantile`` radius
    ``s sqrt(-ln(1 - q))`` (2.15 s at 0.99), the statistic of ``stator_runout_mm``. A
    measured stator runout below it is the accelerometers' noise, not motion.
    """
    from rubexp.signal.integrate import integration_gain

    if not (math.isfinite(density) and density >= 0):
        return math.nan
    hp = check_number(highpass_hz, "highpass_hz", positive=True)
    lp = check_number(lowpass_hz, "lowpass_hz", positive=True)
    q = check_number(quantile, "quantile", positive=True, maximum=0.999999)
    f = np.linspace(0.5 * hp, 1.25 * lp, 4000)
    h = integration_gain(f, hp, lp) / (2 * math.pi * f) ** 2
    var = 2 * density * float(np.sum(h**2) * (f[1] - f[0]))
    return math.sqrt(var) * math.sqrt(-math.log1p(-q))


def noise_runout_bound_m(n_samples: int, sample_rate_hz: float, window: tuple[int, int],
                         highpass_hz: float, lowpass_hz: float, *, density: float = 1.0,
                         quantile: float = 0.99, confidence: float = 0.95,
                         n_realisations: int = 400, seed: int = 12) -> float:
    """The stator runout that noise alone stays below in ``confidence`` of the windows (m).

    A window's runout of pure noise scatters about :func:`noise_floor_m` (its 0.99 radius
    over a window holds only a few cycles of the integrated noise, which lies near the
    high-pass, and the window's mean is removed): a 2 Hz window of case 1 gives 0.19 mm
    against an expected 0.15. So the bound is simulated: ``n_realisations`` records of white
    noise of ``density`` (two-sided, complex) as long as the record, integrated as the stator
    is (:func:`rubexp.signal.integrate.double_integrate`, the same high-pass), the window
    ``lo:hi`` taken with its mean removed and its ``quantile`` radius measured, and the
    ``confidence`` quantile of those returned. The pipeline's path (lines fitted and
    integrated exactly, the rest in the frequency domain) gives the same 95 % quantile on
    pure noise within 3 %. ``n_realisations`` sets the bound's own scatter: the 95 % quantile
    of 40 scatters by 6 % rms from seed to seed (its seed once put a 2 Hz bound 18 % low),
    of 400 by 3 %. The noise is simulated at
    ``2.5 x`` the band that matters, ``min(lowpass, 20 x highpass)`` (above it the integrated
    noise has less than 1e-4 of its variance) and all realisations in one FFT call, so a
    bound costs a few milliseconds; the seed is fixed, so it is reproducible.
    """
    from rubexp.signal.integrate import integrate_rows

    fs = check_number(sample_rate_hz, "sample_rate_hz", positive=True)
    hp = check_number(highpass_hz, "highpass_hz", positive=True)
    lp = check_number(lowpass_hz, "lowpass_hz", positive=True)
    band = min(lp, 20.0 * hp)
    fs_sim = min(fs, 2.5 * band)
    scale = fs_sim / fs
    n = max(int(round(n_samples * scale)), 8)
    lo, hi = int(round(window[0] * scale)), int(round(window[1] * scale))
    hi = min(max(hi, lo + 4), n)
    if n / fs_sim < 1.0 / hp:
        return math.nan
    rng = np.random.default_rng(seed)
    sd = math.sqrt(density * fs_sim / 2.0)
    shape = (int(n_realisations), n)
    a = sd * (rng.standard_normal(shape) + 1j * rng.standard_normal(shape))
    z = integrate_rows(a, fs_sim, hp, band if band < 0.5 * fs_sim else None)[:, lo:hi]
    radii = np.quantile(np.abs(z - z.mean(axis=1, keepdims=True)), quantile, axis=1)
    return float(np.quantile(radii, confidence))


#: Grid step (ratio) of :func:`settled_bound_m`'s window lengths and band ratios.
GRID_STEP = 1.08
#: Periods of the high-pass before and after a settled window (the stretch leaves out three
#: at each end of the record: :func:`rubexp.pipeline.products.stator.settling_samples`).
SETTLED_PERIODS = 3.0


@functools.lru_cache(maxsize=2048)
def _unit_bound(k_periods: int, k_band: int) -> float:
    """:func:`compute_unit_bound`, from the shipped table when it holds the point
    (:mod:`rubexp.analysis.noise_table`: the same value, computed when rubexp was built)."""
    from rubexp.analysis.noise_table import lookup

    got = lookup(k_periods, k_band)
    return compute_unit_bound(k_periods, k_band) if got is None else got


def compute_unit_bound(k_periods: int, k_band: int) -> float:
    """:func:`noise_runout_bound_m` of unit density at a 1 Hz high-pass, for a window of
    ``GRID_STEP ** k_periods`` periods settled on both sides and a band of
    ``min(20, 2 GRID_STEP ** k_band)`` high-passes (a grid point of
    :func:`settled_bound_m`)."""
    periods = GRID_STEP ** k_periods
    band = 20.0 if k_band < 0 else min(20.0, 2.0 * GRID_STEP ** k_band)
    fs = 2.5 * band
    pad = int(math.ceil(SETTLED_PERIODS * fs))
    n_w = max(int(round(periods * fs)), 4)
    # a short window's bound scatters more (3.4 % at 0.8 periods with 400 realisations,
    # 1.5 % at 8): more realisations there keep every grid point near 1.5 %
    n_real = int(400 * max(1.0, 4.0 / periods))
    return noise_runout_bound_m(n_w + 2 * pad, fs, (pad, pad + n_w), 1.0, band,
                                n_realisations=n_real)


def settled_bound_m(window_s: float, highpass_hz: float, lowpass_hz: float, *,
                    density: float = 1.0) -> float:
    """:func:`noise_runout_bound_m` of a window that lies settled inside its record, from a
    grid (scale-free, so computed once per process and shared by every record).

    In units of the high-pass the bound depends only on the window's length in high-pass
    periods and on the band, ``min(lowpass, 20 highpass) / highpass``, and it scales as
    ``sqrt(density) highpass^-1.5`` (the integrated noise's variance is ``density`` times
    the integral of ``(G / (2 pi f)^2)^2``). The grid steps by :data:`GRID_STEP` (8 %) in
    both and is interpolated in their logarithms: the bound changes by under 1 % per step,
    a third of its own scatter. A window of more than 500 periods is simulated directly.
    """
    hp = check_number(highpass_hz, "highpass_hz", positive=True)
    lp = check_number(lowpass_hz, "lowpass_hz", positive=True)
    periods = check_number(window_s, "window_s", positive=True) * hp
    band = min(lp / hp, 20.0)
    if periods > 500.0:
        fs = 2.5 * band
        pad = int(math.ceil(SETTLED_PERIODS * fs))
        n_w = int(round(periods * fs))
        unit = noise_runout_bound_m(n_w + 2 * pad, fs, (pad, pad + n_w), 1.0, band)
    else:
        x = math.log(periods) / math.log(GRID_STEP)
        k0 = math.floor(x)
        wx = x - k0
        if band >= 20.0:
            unit = (1 - wx) * _unit_bound(k0, -1) + wx * _unit_bound(k0 + 1, -1)
        else:
            y = math.log(max(band, 2.0) / 2.0) / math.log(GRID_STEP)
            j0 = math.floor(y)
            wy = y - j0
            unit = ((1 - wx) * ((1 - wy) * _unit_bound(k0, j0) + wy * _unit_bound(k0, j0 + 1))
                    + wx * ((1 - wy) * _unit_bound(k0 + 1, j0)
                            + wy * _unit_bound(k0 + 1, j0 + 1)))
    return math.sqrt(density) * hp ** -1.5 * unit

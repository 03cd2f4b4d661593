"""Displacement from acceleration by double integration without drift.

Main path, :func:`double_integrate` (frequency domain): remove the mean, extend the record at
both ends by even reflection (``npad`` samples, about two periods of ``highpass_hz``), taper
the extensions to zero with half-cosines so that the periodic extension seen by the FFT is
continuous, transform, divide by ``-(2 pi f)^2`` and apply the band gain ``G(f)``, transform
back and crop. The gain is

- 0 for ``|f| < highpass_hz / 2``; a raised cosine rising to 1 between ``highpass_hz / 2``
  and ``highpass_hz``; 1 up to ``lowpass_hz``; a raised cosine falling to 0 between
  ``lowpass_hz`` and ``min(1.25 lowpass_hz, Nyquist)``.

Edges: the even reflection keeps the acceleration continuous but puts a kink in the velocity
at each end, so the first and last ``3 / highpass_hz`` seconds of the displacement
settle (errors of the order of the amplitude in the first period, below 1 % after about
``3 / highpass_hz``, measured on tones); :func:`settling_samples` gives the count to trim.
The middle is exact.

So nothing below ``highpass_hz / 2`` survives (no drift, no DC), and lines above
``highpass_hz`` are integrated exactly. Choose ``highpass_hz`` about 0.3-0.5 of the lowest
shaft frequency of the segment and record it with the result. Complex input (``acc_x + i
acc_y``) is integrated with the two-sided FFT (the gain depends on ``|f|``), so forward and
backward whirl are kept apart.

Cross-check path, :func:`double_integrate_td` (time domain): zero-phase Butterworth
high-pass, trapezoid, mean removal and high-pass again after each integration.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import fft as _fft

from rubexp._validate import RubexpError, check_number
from rubexp.signal.filters import as_signal, highpass_zero_phase, lowpass_zero_phase

__all__ = ["double_integrate", "double_integrate_td", "integration_gain", "settling_samples",
           "reflect_tapered", "taper_ramp"]


def settling_samples(sample_rate_hz: float, highpass_hz: float) -> int:
    """Samples at each end of a double-integrated record that carry edge error (3 periods of
    ``highpass_hz``)."""
    fs = check_number(sample_rate_hz, "sample_rate_hz", positive=True)
    hp = check_number(highpass_hz, "highpass_hz", positive=True)
    return int(np.ceil(3.0 * fs / hp))


def integration_gain(freq_hz: ArrayLike, highpass_hz: float,
                     lowpass_hz: float | None = None) -> NDArray[np.float64]:
    """Band gain ``G(|f|)`` applied by :func:`double_integrate` (see the module notes)."""
    f = np.abs(np.asarray(freq_hz, dtype=float))
    g = np.ones_like(f)
    f0 = 0.5 * highpass_hz
    g[f < f0] = 0.0
    rise = (f >= f0) & (f < highpass_hz)
    g[rise] = 0.5 * (1 - np.cos(np.pi * (f[rise] - f0) / (highpass_hz - f0)))
    if lowpass_hz is not None:
        f1 = max(1.25 * lowpass_hz, np.nextafter(lowpass_hz, np.inf))
        fall = (f > lowpass_hz) & (f < f1)
        g[fall] = 0.5 * (1 + np.cos(np.pi * (f[fall] - lowpass_hz) / (f1 - lowpass_hz)))
        g[f >= f1] = 0.0
    return g


def _check(acc: ArrayLike, sample_rate_hz: float, highpass_hz: float,
           lowpass_hz: float | None) -> tuple[NDArray, float, float, float | None]:
    fs = check_number(sample_rate_hz, "sample_rate_hz", positive=True)
    hp = check_number(highpass_hz, "highpass_hz", positive=True, maximum=fs / 2)
    lp = None
    if lowpass_hz is not None:
        lp = check_number(lowpass_hz, "lowpass_hz", positive=True, maximum=fs / 2)
        if lp <= hp:
            raise RubexpError(f"{lp:g} Hz is not above highpass_hz = {hp:g} Hz",
                              field="lowpass_hz")
    arr = as_signal(acc, "acc", min_samples=8)
    if arr.ndim != 1:
        raise RubexpError(f"has shape {arr.shape}", field="acc", expected="a 1-D array")
    if arr.shape[0] / fs < 1.0 / hp:
        raise RubexpError(f"record of {arr.shape[0] / fs:.3g} s is shorter than one period of "
                          f"highpass_hz = {hp:g} Hz", field="acc",
                          expected="a longer record or a higher highpass_hz")
    return arr, fs, hp, lp


def double_integrate(acc: ArrayLike, sample_rate_hz: float, *, highpass_hz: float,
                     lowpass_hz: float | None = None) -> NDArray:
    """Displacement from acceleration, integrated twice in the frequency domain.

    Parameters
    ----------
    acc : array_like
        Acceleration samples, real or complex (``acc_x + i acc_y``), 1-D, SI (m/s^2) for a
        result in m.
    sample_rate_hz : float
        Sample rate (Hz).
    highpass_hz : float
        Lowest frequency integrated exactly (Hz); content below ``highpass_hz / 2`` is removed.
    lowpass_hz : float, optional
        Highest frequency kept (Hz), tapered to zero by ``1.25 lowpass_hz``.

    Returns
    -------
    ndarray
        Displacement, same length and kind (real/complex) as ``acc``, zero mean.

    Raises
    ------
    RubexpError
        On bad bands, a record shorter than one high-pass period, or non-finite samples.
    """
    arr, fs, hp, lp = _check(acc, sample_rate_hz, highpass_hz, lowpass_hz)
    return integrate_rows(arr[np.newaxis, :], fs, hp, lp)[0]


def taper_ramp(n: int, *, centred: bool = False) -> NDArray[np.float64]:
    """``n`` samples of a half-cosine (``sin^2``) rising from 0 towards 1 (sampled at the
    middle of each of ``n`` equal steps when ``centred``: it starts above 0)."""
    k = np.arange(n) + (0.5 if centred else 0.0)
    return np.asarray(np.sin(0.5 * np.pi * k / max(n, 1)) ** 2, dtype=float)


def reflect_tapered(x: NDArray, npad: int) -> NDArray:
    """``x`` (along its last axis) extended at both ends by ``npad`` samples of its even
    reflection tapered to zero (:func:`taper_ramp`): the periodic extension an FFT sees is
    continuous. ``npad`` must be below the length."""
    ramp = taper_ramp(npad)
    left = x[..., 1: npad + 1][..., ::-1] * ramp
    right = x[..., -npad - 1: -1][..., ::-1] * ramp[::-1]
    return np.concatenate((left, x, right), axis=-1)


def integrate_rows(x: NDArray, fs: float, hp: float, lp: float | None) -> NDArray:
    """:func:`double_integrate` of each row of a 2-D array (checked arguments; the rows are
    independent records of one length: a batch of noise realisations costs one FFT call)."""
    n = x.shape[1]
    x = x - x.mean(axis=1, keepdims=True)
    npad = int(min(n - 1, np.ceil(2.0 * fs / hp)))
    ext = reflect_tapered(x, npad)
    m = _fft.next_fast_len(ext.shape[1])
    complex_in = np.iscomplexobj(ext)
    if complex_in:
        spec = _fft.fft(ext, m, axis=1)
        freq = _fft.fftfreq(m, 1.0 / fs)
    else:
        spec = _fft.rfft(ext, m, axis=1)
        freq = _fft.rfftfreq(m, 1.0 / fs)
    g = integration_gain(freq, hp, lp)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(g > 0, -g / (2 * np.pi * freq) ** 2, 0.0)
    out = _fft.ifft(spec * h, m, axis=1) if complex_in else _fft.irfft(spec * h, m, axis=1)
    disp = out[:, npad: npad + n]
    return disp - disp.mean(axis=1, keepdims=True)


def double_integrate_td(acc: ArrayLike, sample_rate_hz: float, *, highpass_hz: float,
                        lowpass_hz: float | None = None, order: int = 2) -> NDArray:
    """Cross-check: displacement by two trapezoid integrations with zero-phase high-passes.

    A zero-phase Butterworth high-pass at ``highpass_hz`` (``order``, run forwards and
    backwards) is applied before the first integration and after each one, with the mean
    removed at every stage (filtering only once drifts). Less exact near ``highpass_hz`` than
    :func:`double_integrate` (the Butterworth gain there is 1/sqrt(2) per pass, squared by
    filtfilt) and with settling at the ends; use lines well above ``highpass_hz``.

    Parameters
    ----------
    acc, sample_rate_hz, highpass_hz, lowpass_hz
        As for :func:`double_integrate`.
    order : int
        Butterworth order of each high-pass.

    Returns
    -------
    ndarray
        Displacement, same length and kind as ``acc``.
    """
    from scipy.integrate import cumulative_trapezoid  # here: the gains need none

    arr, fs, hp, lp = _check(acc, sample_rate_hz, highpass_hz, lowpass_hz)
    x = arr - arr.mean()
    if lp is not None and lp < fs / 2:
        x = lowpass_zero_phase(x, fs, lp, 4)
    x = highpass_zero_phase(x, fs, hp, order)
    for _ in range(2):
        x = cumulative_trapezoid(x, dx=1.0 / fs, initial=0.0)
        x = highpass_zero_phase(x - x.mean(), fs, hp, order)
    return x - x.mean()

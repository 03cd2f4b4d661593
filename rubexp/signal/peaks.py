"""Windows and sub-bin spectral peak interpolation.

The estimators work on a DFT ``X`` of a windowed record whose time origin is its first sample
(``X_k = sum_n w_n z_n exp(-2 pi i k n / N)``). Each returns the offset ``delta`` (in bins, in
[-0.5, 0.5] for a well-chosen peak bin ``k``) of the true peak from bin ``k``:

``"none"``
    no interpolation (``delta = 0``); error up to half a bin.
``"parabolic"``
    parabola through the three magnitudes around the peak.
``"quadratic_log"``
    parabola through the three log-magnitudes (exact for a Gaussian window; small bias for
    Hann).
``"jacobsen"``
    Jacobsen's complex three-point estimator ``c * Re((X[k-1] - X[k+1]) / (2 X[k] - X[k-1] -
    X[k+1]))`` with the window constant ``c`` (1 for boxcar, with Candan's ``tan(pi/N)/(pi/N)``
    bias correction; 2 for Hann, for which it is exact for a single tone; measured constants
    for Hamming, Blackman and Blackman-Harris). Needs the complex spectrum.
``"dtft"``
    maximise the magnitude of the windowed DTFT between the neighbouring bins (Brent's
    bounded method): the most accurate and the slowest.
"""

from __future__ import annotations

import functools
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy import optimize as _opt
from scipy.signal import get_window

from rubexp._validate import check_option

__all__ = ["WINDOWS", "PEAK_METHODS", "window_values", "interpolate_peak", "dtft"]

WindowName = Literal["boxcar", "hann", "hamming", "blackman", "blackmanharris", "flattop"]
PeakMethod = Literal["none", "parabolic", "quadratic_log", "jacobsen", "dtft"]

WINDOWS: tuple[str, ...] = ("boxcar", "hann", "hamming", "blackman", "blackmanharris", "flattop")
PEAK_METHODS: tuple[str, ...] = ("none", "parabolic", "quadratic_log", "jacobsen", "dtft")

# Jacobsen scale constants c for periodic windows (measured on single tones, |delta| <= 0.5;
# Hann is exact, the others vary by < 0.5 % over the bin). flattop has no useful constant.
_JACOBSEN_SCALE = {"boxcar": 1.0, "hann": 2.0, "hamming": 1.815, "blackman": 2.50,
                   "blackmanharris": 3.158}


def window_values(window: str, n: int) -> NDArray[np.float64]:
    """Periodic (DFT-even) window of ``n`` samples, one of :data:`WINDOWS` (read-only)."""
    check_option(window, WINDOWS, "window")
    return _window(window, int(n))


@functools.lru_cache(maxsize=32)
def _window(window: str, n: int) -> NDArray[np.float64]:
    # a sweep analyses many records of one length: compute each window once
    w = np.asarray(get_window(window, n, fftbins=True), dtype=float)
    w.flags.writeable = False
    return w


def dtft(wz: NDArray, freq_bins: float | NDArray) -> NDArray[np.complex128]:
    """Windowed DTFT ``sum_n wz_n exp(-2 pi i f n / N)`` at fractional bins ``f`` (N = len)."""
    n = np.arange(wz.shape[-1])
    f = np.atleast_1d(np.asarray(freq_bins, dtype=float))
    return np.einsum("fn,n->f", phasors(-f / wz.shape[-1], n.size), wz)


def phasors(cycles_per_sample: NDArray, n: int) -> NDArray[np.complex128]:
    """``exp(2 pi i c k)`` for k = 0..n-1 and each rate c: shape (len(c), n).

    Built by a running product of the one-sample phasor, in blocks of 1024 samples restarted
    from an exact ``exp`` (so rounding cannot accumulate past ~1e-13), which is several times
    cheaper than an ``exp`` per element. Sums against it use ``einsum``, not ``@``: a
    matrix-vector product goes to BLAS, whose threads cost far more than they save on short
    vectors and stall on a busy machine.
    """
    c = np.atleast_1d(np.asarray(cycles_per_sample, dtype=float))
    block = min(1024, max(n, 1))
    step = np.exp(2j * np.pi * c)[:, None]
    head = np.cumprod(np.concatenate([np.ones((c.size, 1), complex),
                                      np.repeat(step, block - 1, axis=1)], axis=1), axis=1)
    starts = np.exp(2j * np.pi * c[:, None] * np.arange(0, n, block)[None, :])
    out = (starts[:, :, None] * head[:, None, :]).reshape(c.size, -1)
    return out[:, :n]


def interpolate_peak(spec: NDArray, k: int, method: str, window: str, *,
                     wz: NDArray | None = None, nfft: int | None = None) -> float:
    """Sub-bin offset of the spectral peak at index ``k`` of an (unshifted) DFT ``spec``.

    Parameters
    ----------
    spec : ndarray
        Complex DFT (length ``nfft``), in FFT order (not shifted); magnitudes suffice for
        ``parabolic`` and ``quadratic_log``.
    k : int
        Index of the largest bin of the peak.
    method : str
        One of :data:`PEAK_METHODS`.
    window : str
        Window used (for the Jacobsen constant).
    wz : ndarray, optional
        Windowed samples; required by ``"dtft"``.
    nfft : int, optional
        DFT length used for ``"dtft"`` (zero padding); defaults to ``len(spec)``.

    Returns
    -------
    float
        Offset in bins, clipped to [-1, 1].
    """
    check_option(method, PEAK_METHODS, "peak_method")
    m = spec.shape[-1]
    if method == "none" or m < 3:
        return 0.0
    a, b, c = spec[(k - 1) % m], spec[k], spec[(k + 1) % m]
    if method == "jacobsen":
        scale = _JACOBSEN_SCALE.get(window)
        if scale is None:
            method = "quadratic_log"
        else:
            den = 2 * b - a - c
            if den == 0:
                return 0.0
            d = scale * float(np.real((a - c) / den))
            if window == "boxcar":
                d *= np.tan(np.pi / m) / (np.pi / m)
            return float(np.clip(d, -1.0, 1.0))
    if method == "dtft":
        if wz is None:
            raise ValueError("dtft peak interpolation needs the windowed samples")
        n = len(wz)
        scale_bins = n / (nfft or m)  # convert DFT bins to DTFT bins of length n

        def neg_mag(d: float) -> float:
            return -float(np.abs(dtft(wz, (k + d) * scale_bins))[0])

        res = _opt.minimize_scalar(neg_mag, bounds=(-1.0, 1.0), method="bounded",
                                   options={"xatol": 1e-6})
        return float(res.x)
    ma, mb, mc = abs(a), abs(b), abs(c)
    if method == "quadratic_log":
        tiny = np.finfo(float).tiny
        ma, mb, mc = np.log(ma + tiny), np.log(mb + tiny), np.log(mc + tiny)
    den = ma - 2 * mb + mc
    if den == 0:
        return 0.0
    return float(np.clip(0.5 * (ma - mc) / den, -1.0, 1.0))

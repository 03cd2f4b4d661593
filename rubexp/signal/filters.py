"""Zero-phase Butterworth filters for uniformly sampled arrays.

All filters are second-order sections (``scipy.signal.butter(..., output="sos")``) run forwards
and backwards with ``scipy.signal.sosfiltfilt``, so they add no phase (and square the
magnitude response: the -3 dB point of the single pass becomes -6 dB). They work along the
last axis, on real or complex input.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal as _sps

from rubexp._validate import RubexpError, check_number

__all__ = ["as_signal", "lowpass_zero_phase", "highpass_zero_phase", "bandpass_zero_phase"]


def as_signal(x: ArrayLike, name: str = "x", *, min_samples: int = 1) -> NDArray:
    """Return ``x`` as a finite float or complex ndarray (at least 1-D), or raise.

    Parameters
    ----------
    x : array_like
        Samples (real or complex).
    name : str
        Argument name used in error messages.
    min_samples : int
        Minimum length of the last axis.

    Returns
    -------
    ndarray
        ``float64`` or ``complex128`` copy-free view where possible.

    Raises
    ------
    RubexpError
        When ``x`` is not numeric, is empty/too short or holds NaN or infinity.
    """
    try:
        arr = np.asarray(x)
    except Exception as exc:  # pragma: no cover - numpy raises on ragged input
        raise RubexpError(f"cannot be read as an array ({exc})", field=name) from exc
    if arr.dtype == bool or not (np.issubdtype(arr.dtype, np.number)):
        raise RubexpError(f"not numeric (dtype {arr.dtype})", field=name,
                          expected="a real or complex array")
    arr = np.atleast_1d(arr)
    arr = arr.astype(np.complex128 if np.iscomplexobj(arr) else np.float64, copy=False)
    if arr.shape[-1] < min_samples:
        raise RubexpError(f"has {arr.shape[-1]} samples", field=name,
                          expected=f"at least {min_samples}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr.ravel()))[0])
        raise RubexpError(f"holds NaN or infinity (first at flat index {bad})", field=name,
                          expected="finite samples")
    return arr


def _check_rate_cutoff(sample_rate_hz: float, cutoff_hz: float, order: int,
                       name: str = "cutoff_hz") -> tuple[float, float, int]:
    fs = check_number(sample_rate_hz, "sample_rate_hz", positive=True)
    fc = check_number(cutoff_hz, name, positive=True)
    n = int(check_number(order, "order", integer=True, minimum=1, maximum=20))
    if fc >= fs / 2:
        raise RubexpError(f"{fc:g} Hz is not below the Nyquist frequency {fs / 2:g} Hz",
                          field=name, expected=f"0 < {name} < sample_rate_hz / 2")
    return fs, fc, n


def _run(sos: NDArray, x: NDArray) -> NDArray:
    # sosfiltfilt needs more samples than its default padding; shorten the padding for short
    # signals rather than failing (odd-extension padding, the scipy default).
    padlen = min(3 * (2 * sos.shape[0] + 1), x.shape[-1] - 1)
    if np.iscomplexobj(x):
        return (_sps.sosfiltfilt(sos, x.real, padlen=padlen)
                + 1j * _sps.sosfiltfilt(sos, x.imag, padlen=padlen))
    return _sps.sosfiltfilt(sos, x, padlen=padlen)


def lowpass_zero_phase(x: ArrayLike, sample_rate_hz: float, cutoff_hz: float,
                       order: int = 4) -> NDArray:
    """Zero-phase Butterworth low-pass.

    Parameters
    ----------
    x : array_like
        Samples along the last axis, real or complex.
    sample_rate_hz : float
        Sample rate (Hz).
    cutoff_hz : float
        Cut-off of the single-pass design (Hz), ``0 < cutoff_hz < sample_rate_hz / 2``.
    order : int
        Butterworth order of the single pass (the effective order is doubled by filtfilt).

    Returns
    -------
    ndarray
        Filtered samples, same shape and kind (real/complex) as ``x``.

    Raises
    ------
    RubexpError
        On a bad rate, a cut-off at or above Nyquist, a bad order or non-finite samples.
    """
    return _one_edge(x, sample_rate_hz, cutoff_hz, order, "lowpass")


def highpass_zero_phase(x: ArrayLike, sample_rate_hz: float, cutoff_hz: float,
                        order: int = 4) -> NDArray:
    """Zero-phase Butterworth high-pass (see :func:`lowpass_zero_phase` for parameters)."""
    return _one_edge(x, sample_rate_hz, cutoff_hz, order, "highpass")


def _one_edge(x: ArrayLike, sample_rate_hz: float, cutoff_hz: float, order: int,
              btype: str) -> NDArray:
    fs, fc, n = _check_rate_cutoff(sample_rate_hz, cutoff_hz, order)
    arr = as_signal(x, "x", min_samples=2)
    sos = _sps.butter(n, fc, btype=btype, fs=fs, output="sos")
    return _run(sos, arr)


def bandpass_zero_phase(x: ArrayLike, sample_rate_hz: float, low_hz: float, high_hz: float,
                        order: int = 4) -> NDArray:
    """Zero-phase Butterworth band-pass between ``low_hz`` and ``high_hz``.

    Parameters
    ----------
    x : array_like
        Samples along the last axis, real or complex.
    sample_rate_hz : float
        Sample rate (Hz).
    low_hz, high_hz : float
        Band edges (Hz), ``0 < low_hz < high_hz < sample_rate_hz / 2``.
    order : int
        Butterworth order of the single pass.

    Returns
    -------
    ndarray
        Filtered samples.
    """
    fs, hi, n = _check_rate_cutoff(sample_rate_hz, high_hz, order, "high_hz")
    lo = check_number(low_hz, "low_hz", positive=True)
    if lo >= hi:
        raise RubexpError(f"{lo:g} Hz is not below high_hz = {hi:g} Hz", field="low_hz")
    arr = as_signal(x, "x", min_samples=2)
    sos = _sps.butter(n, [lo, hi], btype="bandpass", fs=fs, output="sos")
    return _run(sos, arr)


def analog_lowpass_response(frequency_hz: ArrayLike, cutoff_hz: float,
                            order: int = 4) -> NDArray:
    """Complex response ``H(i 2 pi f)`` of an analog Butterworth low-pass (the acquisition's).

    Signed frequencies give ``H(-f) = conj(H(f))`` (a real filter), so the response can
    correct forward and backward lines of a full spectrum alike. Dividing a measured 1X
    vector by ``H`` at the shaft speed undoes the filter's phase lag (about
    ``-2.6 f / f_c`` rad for order 4), which otherwise bends a Jeffcott fit's damping.
    """
    fc = check_number(cutoff_hz, "cutoff_hz", positive=True)
    n = int(check_number(order, "order", integer=True, minimum=1))
    b, a = _sps.butter(n, 2 * np.pi * fc, btype="low", analog=True)
    f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    _, h = _sps.freqs(b, a, worN=2 * np.pi * np.abs(f))
    return np.where(f < 0, np.conj(h), h)

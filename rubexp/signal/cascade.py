"""Full-spectrum cascade: short-time full spectra of an orbit (ramp records).

Built on ``scipy.signal.ShortTimeFFT`` with ``fft_mode="centered"`` (signed, ascending
frequencies) and ``scale_to="magnitude"`` (window divided by its sum), so each column holds
0-peak forward (f > 0) and backward (f < 0) radii with the same calibration as
:func:`rubexp.signal.spectrum.full_spectrum`. Only windows lying wholly inside the record are
kept. Each window's dominant whirl is interpolated between bins on log magnitudes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import ShortTimeFFT

from rubexp._validate import RubexpError, check_number
from rubexp.signal.filters import as_signal
from rubexp.signal.peaks import window_values

__all__ = ["Cascade", "full_spectrum_cascade"]


@dataclass(frozen=True)
class Cascade:
    """Result of :func:`full_spectrum_cascade`.

    Attributes
    ----------
    times_s : ndarray
        Window centre times (s from the first sample), shape (n_windows,).
    freq_hz : ndarray
        Signed frequencies (Hz), ascending, shape (n_freq,).
    amplitude : ndarray
        0-peak radii, shape (n_windows, n_freq).
    speed_hz : ndarray or None
        Shaft speed at each window centre (Hz) when given.
    whirl_hz : ndarray
        Dominant signed whirl per window (Hz).
    whirl_amplitude : ndarray
        Radius of the dominant line per window.
    directivity : ndarray
        ``(F - B) / (F + B)`` at the dominant ``|f|`` per window.
    window_s, step_s : float
        Window length and step (s).
    """

    times_s: NDArray[np.float64]
    freq_hz: NDArray[np.float64]
    amplitude: NDArray[np.float64]
    speed_hz: NDArray[np.float64] | None
    whirl_hz: NDArray[np.float64]
    whirl_amplitude: NDArray[np.float64]
    directivity: NDArray[np.float64]
    window_s: float
    step_s: float

    @property
    def order(self) -> NDArray[np.float64] | None:
        """Signed frequency as orders of the shaft speed, shape (n_windows, n_freq)."""
        if self.speed_hz is None:
            return None
        return self.freq_hz[None, :] / self.speed_hz[:, None]


def _log_peak(amp: NDArray, k: NDArray) -> NDArray:
    m = amp.shape[1]
    rows = np.arange(amp.shape[0])
    tiny = np.finfo(float).tiny
    a = np.log(amp[rows, (k - 1) % m] + tiny)
    b = np.log(amp[rows, k] + tiny)
    c = np.log(amp[rows, (k + 1) % m] + tiny)
    den = a - 2 * b + c
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(den != 0, 0.5 * (a - c) / den, 0.0)
    return np.clip(d, -1.0, 1.0)


def full_spectrum_cascade(z: ArrayLike, sample_rate_hz: float, *, window_s: float,
                          step_s: float, speed_hz: float | ArrayLike | None = None,
                          window: str = "hann", f_min_hz: float | None = None,
                          remove_mean: bool = True) -> Cascade:
    """Short-time full spectra of the orbit ``z`` and the dominant whirl of each window.

    Parameters
    ----------
    z : array_like
        Orbit samples (complex ``x + i y`` ordered with the spin, or real), 1-D.
    sample_rate_hz : float
        Sample rate (Hz).
    window_s : float
        Window length (s); the resolution is ``1 / window_s`` Hz.
    step_s : float
        Step between windows (s).
    speed_hz : float or array_like, optional
        Shaft speed, constant or per sample; sampled at the window centres.
    window : str
        Window name (see :func:`rubexp.signal.peaks.window_values`).
    f_min_hz : float, optional
        Lowest absolute frequency for the dominant whirl (default two bins).
    remove_mean : bool
        Subtract each window's mean (DC) before the transform (default True).

    Returns
    -------
    Cascade

    Raises
    ------
    RubexpError
        On a window longer than the record, a bad step or bad samples.
    """
    fs = check_number(sample_rate_hz, "sample_rate_hz", positive=True)
    win_n = int(round(check_number(window_s, "window_s", positive=True) * fs))
    hop = int(round(check_number(step_s, "step_s", positive=True) * fs))
    arr = as_signal(z, "z", min_samples=4).astype(np.complex128)
    if arr.ndim != 1:
        raise RubexpError(f"has shape {arr.shape}", field="z", expected="a 1-D array")
    n = arr.shape[0]
    if win_n < 4 or win_n > n:
        raise RubexpError(f"{win_n} samples against a record of {n}", field="window_s",
                          expected="at least 4 samples and at most the record length")
    if hop < 1:
        raise RubexpError("shorter than one sample", field="step_s")
    w = window_values(window, win_n)
    sft = ShortTimeFFT(w, hop, fs, fft_mode="centered", scale_to="magnitude")
    p0 = sft.lower_border_end[1]
    p1 = sft.upper_border_begin(n)[1]
    if p1 <= p0:  # record just one window long: the only full window
        p0, p1 = p0, p0 + 1
    if remove_mean:
        # per-window mean removal: the STFT of the local mean is the window transform at DC
        ones = sft.stft(np.ones(n), p0=p0, p1=p1)
        means = sft.stft(arr, p0=p0, p1=p1)[sft.f == 0] / ones[sft.f == 0]
        s = sft.stft(arr, p0=p0, p1=p1) - ones * means
    else:
        s = sft.stft(arr, p0=p0, p1=p1)
    amp = np.abs(s).T  # (n_windows, n_freq)
    freq = np.asarray(sft.f, dtype=float)
    times = np.asarray(sft.t(n, p0=p0, p1=p1), dtype=float)
    keep = (times - 0.5 * win_n / fs >= -0.5 / fs) & (times + 0.5 * win_n / fs <= n / fs + 1e-12)
    amp, times = amp[keep], times[keep]
    df = fs / win_n
    fmin = 2 * df if f_min_hz is None else check_number(f_min_hz, "f_min_hz", nonnegative=True)
    masked = np.where(np.abs(freq)[None, :] >= fmin, amp, -1.0)
    k = np.argmax(masked, axis=1)
    whirl = freq[k] + _log_peak(amp, k) * df
    rows = np.arange(amp.shape[0])
    whirl_amp = amp[rows, k]
    kf = np.searchsorted(freq, np.abs(freq[k]))
    kb = np.searchsorted(freq, -np.abs(freq[k]))
    fwd, bwd = amp[rows, np.clip(kf, 0, len(freq) - 1)], amp[rows, kb]
    with np.errstate(invalid="ignore", divide="ignore"):
        direc = np.where(fwd + bwd > 0, (fwd - bwd) / (fwd + bwd), 0.0)
    spd = None
    if speed_hz is not None:
        sp = np.asarray(speed_hz, dtype=float)
        if sp.ndim == 0:
            spd = np.full(times.shape, float(check_number(float(sp), "speed_hz", positive=True)))
        else:
            sp = as_signal(sp, "speed_hz")
            if sp.shape != (n,):
                raise RubexpError(f"has shape {sp.shape}", field="speed_hz",
                                  expected=f"a scalar or ({n},) per sample")
            spd = np.interp(times, np.arange(n) / fs, sp)
    return Cascade(times_s=times, freq_hz=freq, amplitude=amp, speed_hz=spd, whirl_hz=whirl,
                   whirl_amplitude=whirl_amp, directivity=direc, window_s=win_n / fs,
                   step_s=hop / fs)

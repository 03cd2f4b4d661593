"""Full spectrum of an orbit ``z = x + i y``: forward and backward lines, whirl, ellipses.

Conventions (Goldman & Muszynska): ``x`` and ``y`` are ordered in the direction of spin, so a
line at positive frequency whirls forward and one at negative frequency backward. Amplitudes
are 0-peak radii, corrected for the window's coherent gain: a circle of radius ``R`` whirling
forward at ``f`` gives a forward line ``R`` at ``+f``; a straight-line orbit of half-length
``R`` gives ``R / 2`` at ``+f`` and ``R / 2`` at ``-f``. For the ellipse at ``|f|``, semi-major
axis = F + B and semi-minor axis = ``|F - B|``, forward when F > B.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rubexp._validate import RubexpError, check_number, check_option
from rubexp.signal.filters import as_signal
from rubexp.signal.peaks import PEAK_METHODS, dtft, interpolate_peak, window_values

__all__ = ["FullSpectrum", "WhirlPeak", "Ellipse", "full_spectrum", "harmonic_lines",
           "order_vectors", "synchronous_vector", "DEFAULT_ORDERS", "DEFAULT_WINDOW",
           "DEFAULT_PEAK_METHOD"]

#: Default window and peak interpolation (chosen at the knee of ``rubexp.bench.spectrum``).
DEFAULT_WINDOW = "hann"
DEFAULT_PEAK_METHOD = "jacobsen"
#: Signed orders reported by :func:`harmonic_lines` by default (1X, X/2, X/3, 2X, 3X, both ways).
DEFAULT_ORDERS: tuple[float, ...] = (-3.0, -2.0, -1.0, -0.5, -1 / 3, 1 / 3, 0.5, 1.0, 2.0, 3.0)


@dataclass(frozen=True)
class WhirlPeak:
    """The dominant whirl line of a full spectrum.

    Attributes
    ----------
    whirl_hz : float
        Signed whirl frequency (Hz), negative = backward, interpolated between bins.
    amplitude : float
        0-peak radius of the line at ``whirl_hz`` (same unit as ``z``).
    forward_amp, backward_amp : float
        Forward (+|f|) and backward (-|f|) radii at the same absolute frequency.
    directivity : float
        ``(F - B) / (F + B)`` in [-1, 1]: +1 circular forward, -1 circular backward, 0 line.
    bin_hz : float
        Frequency resolution of the spectrum (Hz).
    """

    whirl_hz: float
    amplitude: float
    forward_amp: float
    backward_amp: float
    directivity: float
    bin_hz: float

    @property
    def semi_major(self) -> float:
        """Semi-major axis of the orbit ellipse at ``|whirl_hz|``: F + B."""
        return self.forward_amp + self.backward_amp

    @property
    def semi_minor(self) -> float:
        """Semi-minor axis of the orbit ellipse at ``|whirl_hz|``: ``|F - B|``."""
        return abs(self.forward_amp - self.backward_amp)


class Ellipse(NamedTuple):
    """Orbit ellipse at one absolute frequency: semi-axes and whirl direction."""

    semi_major: float
    semi_minor: float
    direction: str  # "forward", "backward" or "line"


@dataclass(frozen=True)
class FullSpectrum:
    """Full (two-sided) amplitude spectrum of an orbit; build it with :func:`full_spectrum`.

    Attributes
    ----------
    freq_hz : ndarray
        Signed bin frequencies (Hz), ascending (fftshifted).
    spectrum : ndarray
        Complex line values (0-peak amplitude and phase, time origin at the first sample),
        window-corrected, same order as ``freq_hz``.
    sample_rate_hz : float
        Sample rate (Hz).
    window : str
        Window name.
    n_samples : int
        Record length (samples).
    nfft : int
        DFT length (>= ``n_samples``; zero padding otherwise).
    """

    freq_hz: NDArray[np.float64]
    spectrum: NDArray[np.complex128]
    sample_rate_hz: float
    window: str
    n_samples: int
    nfft: int
    _wz: NDArray[np.complex128] = field(repr=False, compare=False)
    _w_sq_ratio: float = field(repr=False, compare=False)

    @property
    def amplitude(self) -> NDArray[np.float64]:
        """0-peak radius per line (same unit as the orbit)."""
        return np.abs(self.spectrum)

    @property
    def bin_hz(self) -> float:
        """Bin spacing ``sample_rate_hz / nfft`` (Hz)."""
        return self.sample_rate_hz / self.nfft

    def line(self, f_hz: float | ArrayLike) -> complex | NDArray[np.complex128]:
        """Complex line (0-peak amplitude, phase) at signed frequency ``f_hz``.

        Evaluated exactly as the windowed DTFT at ``f_hz`` (band-limited interpolation between
        bins), so a tone that falls between bins loses no amplitude (no scalloping loss).
        """
        f = np.asarray(f_hz, dtype=float)
        vals = dtft(self._wz, f.ravel() * self.n_samples / self.sample_rate_hz)
        return complex(vals[0]) if f.ndim == 0 else vals.reshape(f.shape)

    def forward(self, f_hz: float) -> float:
        """Forward radius at ``+|f_hz|``."""
        return float(np.abs(self.line(abs(float(f_hz)))))

    def backward(self, f_hz: float) -> float:
        """Backward radius at ``-|f_hz|``."""
        return float(np.abs(self.line(-abs(float(f_hz)))))

    def ellipse(self, f_hz: float) -> Ellipse:
        """Orbit ellipse of the components at ``+-|f_hz|``: (F + B, ``|F - B|``, direction).

        Direction is ``"line"`` when ``|F - B| <= 1e-9 (F + B)``.
        """
        fwd, bwd = self.forward(f_hz), self.backward(f_hz)
        if abs(fwd - bwd) <= 1e-9 * (fwd + bwd) or fwd + bwd == 0:
            direction = "line"
        else:
            direction = "forward" if fwd > bwd else "backward"
        return Ellipse(fwd + bwd, abs(fwd - bwd), direction)

    def mean_square(self) -> float:
        """Window-weighted mean square of the orbit from the spectrum (Parseval).

        Equals ``sum |w z|^2 / sum w^2`` of the (mean-removed) samples, which for the boxcar
        window is ``mean(x^2) + mean(y^2)``.
        """
        return float(np.sum(np.abs(self.spectrum) ** 2) * self._w_sq_ratio)

    def dominant(self, f_min_hz: float | None = None, f_max_hz: float | None = None,
                 exclude: Iterable[float | tuple[float, float]] = (), *,
                 peak_method: str = DEFAULT_PEAK_METHOD) -> WhirlPeak:
        """The largest line with ``f_min_hz <= |f| <= f_max_hz`` outside ``exclude``.

        Parameters
        ----------
        f_min_hz : float, optional
            Lowest absolute frequency searched (Hz); default two bins (skips DC leakage).
        f_max_hz : float, optional
            Highest absolute frequency searched (Hz); default Nyquist.
        exclude : iterable of float or (lo_hz, hi_hz)
            Signed frequencies to skip (each with +-2 bins) or signed bands ``[lo, hi]``.
        peak_method : str
            Sub-bin interpolation, one of ``"none"``, ``"parabolic"``, ``"quadratic_log"``,
            ``"jacobsen"`` (default; becomes ``"dtft"`` on a zero-padded spectrum), ``"dtft"``.

        Returns
        -------
        WhirlPeak

        Raises
        ------
        RubexpError
            When no bin is left to search.
        """
        check_option(peak_method, PEAK_METHODS, "peak_method")
        df = self.bin_hz
        fmin = 2 * df if f_min_hz is None else check_number(f_min_hz, "f_min_hz",
                                                             nonnegative=True)
        absf = np.abs(self.freq_hz)
        mask = absf >= fmin
        if f_max_hz is not None:
            mask &= absf <= check_number(f_max_hz, "f_max_hz", positive=True)
        for item in exclude:
            if isinstance(item, tuple | list):
                lo, hi = sorted(float(v) for v in item)
            else:
                lo, hi = float(item) - 2 * df, float(item) + 2 * df
            mask &= ~((self.freq_hz >= lo) & (self.freq_hz <= hi))
        if not np.any(mask):
            raise RubexpError("no frequency bin left to search", field="dominant",
                              expected="a band with at least one bin")
        amp = np.where(mask, self.amplitude, -1.0)
        k = int(np.argmax(amp))
        # interpolation works on the unshifted DFT (FFT order, time origin at sample 0)
        k_dft = (k - self.nfft // 2) % self.nfft
        if peak_method == "jacobsen" and self.nfft != self.n_samples:
            peak_method = "dtft"  # Jacobsen's window constants hold without zero padding only
        delta = interpolate_peak(np.fft.ifftshift(self.spectrum), k_dft, peak_method,
                                 self.window, wz=self._wz, nfft=self.nfft)
        whirl = float(self.freq_hz[k] + delta * df)
        fwd, bwd = self.forward(whirl), self.backward(whirl)
        total = fwd + bwd
        return WhirlPeak(whirl_hz=whirl, amplitude=fwd if whirl >= 0 else bwd,
                         forward_amp=fwd, backward_amp=bwd,
                         directivity=0.0 if total == 0 else (fwd - bwd) / total, bin_hz=df)


def full_spectrum(z: ArrayLike, sample_rate_hz: float, *, window: str = DEFAULT_WINDOW,
                  nfft: int | None = None, remove_mean: bool = True) -> FullSpectrum:
    """Full spectrum of the orbit ``z = x + i y`` (or of a real signal, then F = B).

    Parameters
    ----------
    z : array_like
        Orbit samples, 1-D, complex (x + i y, ordered in the direction of spin) or real.
    sample_rate_hz : float
        Sample rate (Hz).
    window : str
        One of ``"boxcar"``, ``"hann"`` (default), ``"hamming"``, ``"blackman"``,
        ``"blackmanharris"``, ``"flattop"`` (periodic windows).
    nfft : int, optional
        DFT length (>= ``len(z)``; zero padding); default ``len(z)``.
    remove_mean : bool
        Subtract the mean (the orbit centre) before windowing (default True).

    Returns
    -------
    FullSpectrum

    Raises
    ------
    RubexpError
        On a bad rate, window, ``nfft``, non-1-D or non-finite input.

    Examples
    --------
    A backward circular whirl of radius 0.5 mm at 30 Hz gives one backward line of 0.5 mm:

    >>> import numpy as np
    >>> from rubexp.signal.spectrum import full_spectrum
    >>> t = np.arange(5000) / 5000.0
    >>> z = 0.5e-3 * np.exp(-2j * np.pi * 30.0 * t)
    >>> peak = full_spectrum(z, 5000.0).dominant()
    >>> round(peak.whirl_hz, 6), round(peak.amplitude * 1e3, 6), round(peak.directivity, 6)
    (-30.0, 0.5, -1.0)
    """
    fs = check_number(sample_rate_hz, "sample_rate_hz", positive=True)
    arr = as_signal(z, "z", min_samples=4).astype(np.complex128)
    if arr.ndim != 1:
        raise RubexpError(f"has shape {arr.shape}", field="z", expected="a 1-D array")
    n = arr.shape[0]
    m = n if nfft is None else int(check_number(nfft, "nfft", integer=True, minimum=n))
    w = window_values(window, n)
    if remove_mean:
        arr = arr - arr.mean()
    wz = w * arr / w.sum()
    spec = np.fft.fftshift(np.fft.fft(wz, m))
    freq = np.fft.fftshift(np.fft.fftfreq(m, 1.0 / fs))
    ratio = w.sum() ** 2 / (m * np.sum(w**2))
    return FullSpectrum(freq_hz=freq, spectrum=spec, sample_rate_hz=fs, window=window,
                        n_samples=n, nfft=m, _wz=wz, _w_sq_ratio=float(ratio))


def order_vectors(z: ArrayLike, shaft_angle_rad: ArrayLike,
                  orders: Sequence[float] = DEFAULT_ORDERS) -> dict[float, complex]:
    """Least-squares order tracking: ``z ~ c_0 + sum_k c_k exp(i k phi)`` over the record.

    Parameters
    ----------
    z : array_like
        Orbit samples (complex).
    shaft_angle_rad : array_like
        Unwrapped shaft angle per sample (rad), same length as ``z``.
    orders : sequence of float
        Signed orders ``k`` (1 = forward 1X, -1 = backward 1X, 0.5 = forward X/2 ...). The
        mean (order 0) is always fitted and not returned unless asked for.

    Returns
    -------
    dict
        ``{order: complex 0-peak vector}``, phase relative to ``phi = 0``.
    """
    arr = as_signal(z, "z", min_samples=2).astype(np.complex128)
    phi = as_signal(shaft_angle_rad, "shaft_angle_rad", min_samples=2)
    if phi.shape != arr.shape or arr.ndim != 1 or np.iscomplexobj(phi):
        raise RubexpError(f"shape {phi.shape} against z {arr.shape}", field="shaft_angle_rad",
                          expected="a real 1-D array as long as z")
    wanted = [float(o) for o in orders]
    basis_orders = [0.0] + [o for o in wanted if o != 0.0]
    a = np.exp(1j * np.outer(phi, basis_orders))
    coef, *_ = np.linalg.lstsq(a, arr, rcond=None)
    out = dict(zip(basis_orders, (complex(c) for c in coef), strict=True))
    return {o: out[o] for o in wanted}


def synchronous_vector(z: ArrayLike, shaft_angle_rad: ArrayLike) -> complex:
    """Forward 1X vector of ``z`` by least squares against ``exp(i phi)`` (tracking filter).

    The mean and the backward 1X are fitted jointly so that an elliptical 1X orbit over a
    fraction of a revolution does not bias the forward vector. With a toothed gear and no
    once-per-rev mark the phase is only known up to one tooth: consistent within one run.

    Parameters
    ----------
    z : array_like
        Orbit samples (complex, same unit as the result).
    shaft_angle_rad : array_like
        Unwrapped shaft angle per sample (rad).

    Returns
    -------
    complex
        0-peak forward 1X vector.
    """
    return order_vectors(z, shaft_angle_rad, (1.0, -1.0))[1.0]


def harmonic_lines(z: ArrayLike, sample_rate_hz: float, speed_hz: float,
                   orders: Sequence[float] = DEFAULT_ORDERS, *, window: str = DEFAULT_WINDOW,
                   shaft_angle_rad: ArrayLike | None = None) -> dict[float, complex]:
    """Complex lines at signed multiples of the shaft speed (1X, X/2, X/3, 2X, 3X ...).

    Parameters
    ----------
    z : array_like
        Orbit samples.
    sample_rate_hz : float
        Sample rate (Hz).
    speed_hz : float
        Mean shaft speed (Hz).
    orders : sequence of float
        Signed orders; a positive order is a forward line, a negative one backward.
    window : str
        Window for the spectral estimate.
    shaft_angle_rad : array_like, optional
        Per-sample shaft angle; when given the lines are found by least-squares order tracking
        (:func:`order_vectors`), which follows a varying speed.

    Returns
    -------
    dict
        ``{order: complex 0-peak line}``; take ``abs`` for the amplitude.
    """
    spd = check_number(speed_hz, "speed_hz", positive=True)
    if shaft_angle_rad is not None:
        return order_vectors(z, shaft_angle_rad, orders)
    spec = full_spectrum(z, sample_rate_hz, window=window)
    return {float(o): complex(spec.line(float(o) * spd)) for o in orders}

"""Zero-phase Butterworth filters for uniformly sampled arrays.

All filters are second-order sections designed by :func:`butterworth_sos` (the one place a
digital Butterworth is designed) and run forwards and backwards with
``scipy.signal.sosfiltfilt``, so they add no phase (and square the magnitude response: the
-3 dB point of the single pass becomes -6 dB). They work along the last axis, on real or
complex input.

Design rule: a design is used only when the rounded coefficients still make the filter it
was asked for. :func:`butterworth_sos` checks that every pole lies inside the unit circle,
that the filtfilt start-up state can be solved for, and that the magnitude at the reference
frequencies (1 in the pass band, ``1/sqrt(2)`` at each edge) is met within
:data:`DESIGN_RTOL` = 2**-16, the resolution of a 16-bit acquisition: a design that meets it
is indistinguishable in the data from the exact Butterworth, one that misses it has lost its
accuracy to float64 rounding. This happens when an edge is a tiny fraction of the sample rate
(the poles crowd onto z = 1: e.g. a 100 Hz low-pass at 1 THz sampling) and is refused with the
ratio the order needs, instead of failing later as a singular matrix or non-finite samples.
"""

from __future__ import annotations

import functools
import math
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rubexp._validate import RubexpError, check_number, check_option


def _sps() -> Any:
    """scipy.signal, imported on first use: opening a record (this module's constants and
    checks) needs no scipy."""
    from scipy import signal

    return signal

__all__ = ["as_signal", "butterworth_sos", "min_cutoff_ratio", "FilterDesignError",
           "lowpass_zero_phase", "highpass_zero_phase", "bandpass_zero_phase", "MAX_ORDER",
           "DESIGN_RTOL", "analog_lowpass_response", "zero_phase_lowpass_gain"]

#: Highest Butterworth order designed (single pass). Acquisition anti-aliasing filters have
#: up to about 10 poles; past a few tens the one gain that scipy puts in the first section
#: leaves float64's range (order 1000 gives non-finite coefficients).
MAX_ORDER = 20
#: Largest relative error of a design's magnitude at its reference frequencies (2**-16, the
#: resolution of a 16-bit acquisition; see the module's design rule).
DESIGN_RTOL = 2.0 ** -16
Band = Literal["lowpass", "highpass", "bandpass"]


class FilterDesignError(RubexpError):
    """A valid request that float64 cannot design (see the module's design rule).

    Attributes
    ----------
    reason : str
        What failed (an unstable rounded pole, the gain off by how much, ...).
    ratio : float
        The edge over the sample rate that was asked for.
    min_ratio : float or None
        The smallest ratio this order designs (None for a band-pass or a Nyquist-side edge).
    """

    def __init__(self, problem: str, *, reason: str, ratio: float, min_ratio: float | None,
                 expected: str) -> None:
        super().__init__(problem, field="cutoff_hz", expected=expected)
        self.reason = reason
        self.ratio = ratio
        self.min_ratio = min_ratio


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


def _check_order(order: int) -> int:
    if isinstance(order, np.integer):
        order = int(order)
    return int(check_number(order, "order", integer=True, minimum=1, maximum=MAX_ORDER))


def _check_rate_cutoff(sample_rate_hz: float, cutoff_hz: float, order: int,
                       name: str = "cutoff_hz") -> tuple[float, float, int]:
    fs = check_number(sample_rate_hz, "sample_rate_hz", positive=True)
    fc = check_number(cutoff_hz, name, positive=True)
    n = _check_order(order)
    if fc >= fs / 2:
        raise RubexpError(f"{fc:g} Hz is not below the Nyquist frequency {fs / 2:g} Hz",
                          field=name, expected=f"0 < {name} < sample_rate_hz / 2")
    return fs, fc, n


def _design_problem(sos: NDArray, fs: float, edges: tuple[float, ...], btype: str) -> str | None:
    """Why ``sos`` is not the Butterworth asked for (None when it is; see the module)."""
    if not np.all(np.isfinite(sos)):
        return "its coefficients overflow float64"
    poles = np.concatenate([np.roots(sec[3:]) for sec in sos])
    if poles.size and np.max(np.abs(poles)) >= 1.0:
        return (f"a rounded pole lies on or outside the unit circle (|z| = "
                f"{np.max(np.abs(poles)):.17g}): the filter is unstable")
    if btype == "lowpass":
        ref = {0.0: 1.0, edges[0]: math.sqrt(0.5)}
    elif btype == "highpass":
        ref = {fs / 2: 1.0, edges[0]: math.sqrt(0.5)}
    else:  # the bilinear transform's pass-band centre: tan(pi f0/fs)^2 = product of the edges'
        t0 = math.sqrt(math.tan(math.pi * edges[0] / fs) * math.tan(math.pi * edges[1] / fs))
        ref = {fs * math.atan(t0) / math.pi: 1.0, edges[0]: math.sqrt(0.5),
               edges[1]: math.sqrt(0.5)}
    with np.errstate(all="ignore"):
        _, h = _sps().sosfreqz(sos, worN=np.array(list(ref)), fs=fs)
    err = np.abs(np.abs(h) - np.array(list(ref.values()))) / np.array(list(ref.values()))
    if not np.all(np.isfinite(err)) or err.max() > DESIGN_RTOL:
        worst = int(np.argmax(np.where(np.isfinite(err), err, np.inf)))
        f_ref = list(ref)[worst]
        if not math.isfinite(err[worst]):
            return f"float64 rounding leaves its gain at {f_ref:.6g} Hz not finite"
        return (f"float64 rounding leaves its gain at {f_ref:.6g} Hz off by "
                f"{err[worst]:.2g} (relative; tolerance {DESIGN_RTOL:.2g})")
    try:
        with np.errstate(all="ignore"):
            zi = _sps().sosfilt_zi(sos)
    except np.linalg.LinAlgError:
        return "its zero-phase start-up state is a singular system"
    if not np.all(np.isfinite(zi)):
        return "its zero-phase start-up state is not finite"
    return None


@functools.lru_cache(maxsize=256)
def _checked_design(n: int, edges: tuple[float, ...], fs: float, btype: str
                    ) -> tuple[NDArray, str | None]:
    with np.errstate(all="ignore"):
        sos = _sps().butter(n, list(edges) if len(edges) > 1 else edges[0], btype=btype,
                          fs=fs, output="sos")
    sos.setflags(write=False)
    return sos, _design_problem(sos, fs, edges, btype)


@functools.lru_cache(maxsize=64)
def min_cutoff_ratio(order: int, btype: Literal["lowpass", "highpass"] = "lowpass") -> float:
    """The smallest ``cutoff_hz / sample_rate_hz`` at which :func:`butterworth_sos` designs.

    Found by bisection on the log of the ratio (to 1 %) with the module's design rule; below
    it the design is refused. About 1e-6 for order 4 and larger for higher orders.
    """
    n = _check_order(order)
    lo, hi = math.log(1e-15), math.log(0.25)
    if _checked_design(n, (0.25,), 1.0, btype)[1] is not None:  # pragma: no cover
        return 0.25
    while hi - lo > 0.01:
        mid = 0.5 * (lo + hi)
        ok = _checked_design(n, (math.exp(mid),), 1.0, btype)[1] is None
        lo, hi = (lo, mid) if ok else (mid, hi)
    return math.exp(hi)


def butterworth_sos(sample_rate_hz: float, cutoff_hz: float | tuple[float, float],
                    order: int = 4, btype: Band = "lowpass") -> NDArray:
    """A digital Butterworth as second-order sections, validated (see the module's rule).

    Parameters
    ----------
    sample_rate_hz : float
        Sample rate (Hz), > 0.
    cutoff_hz : float or (float, float)
        The -3 dB edge of the single pass (Hz), ``0 < cutoff_hz < sample_rate_hz / 2``; for
        ``btype="bandpass"`` the two edges ``(low_hz, high_hz)``, ``low_hz < high_hz``.
    order : int
        Butterworth order of the single pass, 1 to :data:`MAX_ORDER`.
    btype : {"lowpass", "highpass", "bandpass"}
        The kind of filter.

    Returns
    -------
    ndarray, shape (n_sections, 6)
        Second-order sections for ``scipy.signal.sosfilt`` / ``sosfiltfilt`` (a new array).

    Raises
    ------
    RubexpError
        On a bad rate, edge or order (``field`` names the argument), or when float64 cannot
        represent the design (``field="cutoff_hz"``; the message gives the ratio the order
        needs).
    """
    check_option(btype, ("lowpass", "highpass", "bandpass"), "btype")
    if btype == "bandpass":
        if not isinstance(cutoff_hz, (tuple, list)) or len(cutoff_hz) != 2:
            raise RubexpError(f"got {cutoff_hz!r}", field="cutoff_hz",
                              expected="(low_hz, high_hz) for a band-pass")
        fs, hi, n = _check_rate_cutoff(sample_rate_hz, cutoff_hz[1], order, "high_hz")
        lo = check_number(cutoff_hz[0], "low_hz", positive=True)
        if lo >= hi:
            raise RubexpError(f"{lo:g} Hz is not below high_hz = {hi:g} Hz", field="low_hz")
        edges: tuple[float, ...] = (lo, hi)
    else:
        if isinstance(cutoff_hz, (tuple, list)):
            raise RubexpError(f"got {cutoff_hz!r}", field="cutoff_hz",
                              expected=f"one edge (Hz) for a {btype}")
        fs, fc, n = _check_rate_cutoff(sample_rate_hz, cutoff_hz, order)
        edges = (fc,)
    sos, problem = _checked_design(n, edges, fs, btype)
    if problem is not None:
        low = min(edges) / fs < 0.25  # poles crowding onto z = 1 (else onto z = -1)
        ratio = min(edges) / fs if low else max(edges) / fs
        min_ratio = min_cutoff_ratio(n, btype) if low and btype != "bandpass" else None
        if min_ratio is not None:
            need = f"; order {n} needs at least {min_ratio:.2g}"
            expected = "a cut-off that is not a vanishing fraction of the sample rate"
        else:
            need = ""
            expected = ("edges that are not a vanishing fraction of the sample rate" if low
                        else "an edge not this close to the Nyquist frequency")
        raise FilterDesignError(
            f"a {btype} Butterworth of order {n} at {', '.join(f'{e:g}' for e in edges)} Hz "
            f"cannot be designed at {fs:g} Hz sampling: {problem} (cut-off / sample rate = "
            f"{ratio:.3g}{need})", reason=problem, ratio=ratio, min_ratio=min_ratio,
            expected=expected)
    return np.array(sos)


def _run(sos: NDArray, x: NDArray) -> NDArray:
    # sosfiltfilt needs more samples than its default padding; shorten the padding for short
    # signals rather than failing (odd-extension padding, the scipy default).
    padlen = min(3 * (2 * sos.shape[0] + 1), x.shape[-1] - 1)
    if np.iscomplexobj(x):
        return (_sps().sosfiltfilt(sos, x.real, padlen=padlen)
                + 1j * _sps().sosfiltfilt(sos, x.imag, padlen=padlen))
    return _sps().sosfiltfilt(sos, x, padlen=padlen)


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
    sos = butterworth_sos(sample_rate_hz, cutoff_hz, order,
                          "lowpass" if btype == "lowpass" else "highpass")
    arr = as_signal(x, "x", min_samples=2)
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
    sos = butterworth_sos(sample_rate_hz, (low_hz, high_hz), order, "bandpass")
    arr = as_signal(x, "x", min_samples=2)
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
    b, a = _sps().butter(n, 2 * np.pi * fc, btype="low", analog=True)
    f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    _, h = _sps().freqs(b, a, worN=2 * np.pi * np.abs(f))
    return np.where(f < 0, np.conj(h), h)


def zero_phase_lowpass_gain(frequency_hz: ArrayLike, sample_rate_hz: float, cutoff_hz: float,
                            order: int = 4) -> NDArray[np.float64]:
    """Magnitude response of :func:`lowpass_zero_phase` (forwards and backwards: ``|H|^2``)
    of the same digital Butterworth design, at ``|frequency_hz|``."""
    sos = butterworth_sos(sample_rate_hz, cutoff_hz, order, "lowpass")
    f = np.abs(np.atleast_1d(np.asarray(frequency_hz, dtype=float)))
    _, h = _sps().sosfreqz(sos, worN=np.minimum(f, 0.5 * float(sample_rate_hz)),
                         fs=float(sample_rate_hz))
    return np.asarray(np.abs(h) ** 2, dtype=float)

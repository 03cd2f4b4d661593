"""Double integration with the spectral lines taken out first (no edge error for steady whirl).

The frequency-domain integrator of :mod:`rubexp.signal.integrate` is exact in the middle of a
record, but its first and last ``~3 / highpass_hz`` seconds settle: a steady record of a few
seconds at low shaft speed would be edge almost everywhere. Steady rub states are line
spectra (whirl, 1X and their families), and a line integrates exactly in closed form:

1. find the strongest lines of the acceleration (full spectrum, sub-bin peak), up to
   ``max_lines`` or until a line is below ``rel_threshold`` of the strongest;
2. fit their complex amplitudes and refine their frequencies jointly by Gauss-Newton least
   squares on the samples;
3. displacement = sum of ``A_k / -(2 pi f_k)^2 * G(f_k)`` lines (the same band gain ``G`` as
   the frequency-domain path) + the frequency-domain integral of the residual (impacts,
   noise, anything that is not a steady line), whose edge error scales with the residual.

A record with impacts (partial rub) keeps its broadband part in the residual path.
"""

from __future__ import annotations

from typing import Literal, NamedTuple, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rubexp.signal.integrate import _check, double_integrate, integration_gain

__all__ = ["fit_lines", "double_integrate_lines", "IntegrationParts"]


class IntegrationParts(NamedTuple):
    """The two paths of :func:`double_integrate_lines` (``lines + residual`` is the motion),
    and the acceleration left after the lines were taken out (noise, impacts, transients)."""

    lines: NDArray
    residual: NDArray
    acc_residual: NDArray


def _design(t: NDArray, freqs: NDArray) -> NDArray[np.complex128]:
    """``exp(2 pi i f_k t_n)`` on the uniform grid ``t`` (shape n x k)."""
    from rubexp.signal.peaks import phasors

    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    e = phasors(freqs * dt, t.size).T
    if t.size and t[0] != 0:
        e = e * np.exp(2j * np.pi * freqs * t[0])[None, :]
    return e


def _matvec(e: NDArray, a: NDArray) -> NDArray:
    """``e @ a`` without BLAS (its threads cost more than they save on n x k with k <= 16)."""
    return np.einsum("nk,k->n", e, a)


def _lstsq(e: NDArray, x: NDArray) -> NDArray:
    """Least squares by the normal equations: the lines are kept >= 1.2 bins apart, so
    ``E^H E`` is well conditioned, and a k x k solve is far cheaper than an SVD of n x k."""
    ec = e.conj()
    a = np.einsum("ni,nj->ij", ec, e)
    b = np.einsum("ni,n->i", ec, x)
    try:
        return np.linalg.solve(a, b)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(e, x, rcond=None)[0]


def fit_lines(x: ArrayLike, sample_rate_hz: float, *, f_min_hz: float,
              f_max_hz: float | None = None, max_lines: int = 8, rel_threshold: float = 0.02,
              gauss_newton_steps: int = 2
              ) -> tuple[NDArray[np.float64], NDArray[np.complex128]]:
    """Frequencies (signed, Hz) and complex amplitudes of the strongest lines of ``x``.

    ``x(t) ~ sum_k A_k exp(i 2 pi f_k t)`` with ``t = n / fs`` from the first sample; only
    lines with ``f_min_hz <= |f| <= f_max_hz``. For real input the lines come in conjugate
    pairs. When ``f_max_hz`` is well below Nyquist (a low-passed signal), the fit runs on every
    q-th sample with ``fs / q >= 4 f_max_hz``: the lines are the same, the cost q times less.
    """
    from rubexp.signal.spectrum import full_spectrum

    z = np.asarray(x)
    fs0 = float(sample_rate_hz)
    q = 1 if f_max_hz is None else max(1, int(fs0 // (4.0 * f_max_hz)))
    z = z[::q]
    zc = z.astype(np.complex128) - z.mean()
    fs = fs0 / q
    n = zc.shape[0]
    t = np.arange(n) / fs
    freqs: list[float] = []
    amps = np.zeros(0, dtype=np.complex128)
    resid = zc
    first = None
    real_in = not np.iscomplexobj(z)
    for _ in range(max_lines):
        spec = full_spectrum(resid, fs)
        exclude = [(f - 2.0 * spec.bin_hz, f + 2.0 * spec.bin_hz) for f in freqs]
        try:
            peak = spec.dominant(f_min_hz=f_min_hz, f_max_hz=f_max_hz, exclude=exclude)
        except Exception:  # noqa: BLE001 - nothing left to search
            break
        amp = peak.amplitude
        first = amp if first is None else first
        if amp < rel_threshold * first or amp == 0:
            break
        new = [f for f in [peak.whirl_hz] + ([-peak.whirl_hz] if real_in else [])
               if all(abs(f - g) > 0.5 * spec.bin_hz for g in freqs)]
        freqs.extend(new)
        # matching pursuit: take the new line out of the residual by its own projection; the
        # joint least squares below settles the amplitudes of all lines together
        for f in new:
            ph = np.exp(2j * np.pi * f * t)
            resid = resid - np.mean(resid * ph.conj()) * ph
    if not freqs:
        return np.zeros(0), np.zeros(0, dtype=np.complex128)
    f_arr = np.asarray(freqs)
    f_init = f_arr.copy()
    lim = 0.4 * fs / n  # each line stays within 0.4 bin of its spectral estimate, so lines
    # found >= 2 bins apart never merge into an ill-conditioned pair
    tc = t - t.mean()
    for _ in range(gauss_newton_steps):
        e = _design(t, f_arr)
        amps = _lstsq(e, zc)
        resid = zc - _matvec(e, amps)
        # d/df_k of A_k exp(i 2 pi f_k t) = i 2 pi t A_k exp(...); use centred t for conditioning
        jac = (2j * np.pi * tc[:, None]) * e * amps[None, :]
        jr = np.concatenate([jac.real, jac.imag])
        rr = np.concatenate([resid.real, resid.imag])
        step = _lstsq(jr, rr)
        f_arr = np.clip(f_arr + step, f_init - lim, f_init + lim)
    e = _design(t, f_arr)
    amps = _lstsq(e, zc)
    return f_arr, amps


@overload
def double_integrate_lines(acc: ArrayLike, sample_rate_hz: float, *, highpass_hz: float,
                           lowpass_hz: float | None = ..., max_lines: int = ...,
                           rel_threshold: float = ..., parts: Literal[False] = ...,
                           residual_highpass_hz: float | None = ...) -> NDArray: ...


@overload
def double_integrate_lines(acc: ArrayLike, sample_rate_hz: float, *, highpass_hz: float,
                           lowpass_hz: float | None = ..., max_lines: int = ...,
                           rel_threshold: float = ..., parts: Literal[True],
                           residual_highpass_hz: float | None = ...
                           ) -> IntegrationParts: ...


def double_integrate_lines(acc: ArrayLike, sample_rate_hz: float, *, highpass_hz: float,
                           lowpass_hz: float | None = None, max_lines: int = 8,
                           rel_threshold: float = 0.02, parts: bool = False,
                           residual_highpass_hz: float | None = None
                           ) -> NDArray | IntegrationParts:
    """Displacement from acceleration: exact lines + frequency-domain residual.

    Same contract as :func:`rubexp.signal.integrate.double_integrate` (SI in, zero-mean
    displacement out, content below ``highpass_hz / 2`` removed, the same band gain).

    With ``parts=True`` the two paths are returned apart, an :class:`IntegrationParts` (the
    sum of ``lines`` and ``residual`` is the displacement): the steady lines, integrated
    exactly, and the integrated residual, which holds impacts, any non-periodic motion and the
    integrated accelerometer noise (largest near its high-pass) and settles over three
    periods of it at the ends.
    ``residual_highpass_hz`` (default ``highpass_hz``) is the residual path's own high-pass.
    """
    arr, fs, hp, lp = _check(acc, sample_rate_hz, highpass_hz, lowpass_hz)
    x = arr - arr.mean()
    freqs, amps = fit_lines(x, fs, f_min_hz=0.5 * hp,
                            f_max_hz=None if lp is None else min(1.25 * lp, 0.5 * fs),
                            max_lines=max_lines, rel_threshold=rel_threshold)
    n = x.shape[0]
    t = np.arange(n) / fs
    if freqs.size:
        e = _design(t, freqs)
        lines_acc = _matvec(e, amps)
        gain = integration_gain(freqs, hp, lp)
        disp_lines = _matvec(e, amps * (-gain / (2 * np.pi * freqs) ** 2))
        if not np.iscomplexobj(arr):
            lines_acc, disp_lines = lines_acc.real, disp_lines.real
        resid = x - lines_acc
    else:
        disp_lines = np.zeros_like(x)
        resid = x
    hp_res = hp if residual_highpass_hz is None else float(residual_highpass_hz)
    if lp is not None:
        hp_res = min(hp_res, 0.5 * lp)
    disp_resid = double_integrate(resid, fs, highpass_hz=hp_res, lowpass_hz=lp)
    disp_lines = disp_lines - disp_lines.mean()
    if parts:
        return IntegrationParts(disp_lines, disp_resid - disp_resid.mean(), resid)
    disp = disp_lines + disp_resid
    return disp - disp.mean()

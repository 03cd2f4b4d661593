"""Eccentricity from stator-free (baseline) runs: Jeffcott fit of the 1X vectors against speed.

Model (complex, per speed ``f`` in Hz; the ``(2 pi)^2`` cancels)::

    z(f) = R0 + e exp(i b) f^2 / (f_n^2 - f^2 + i eta f_n f)

with slow-roll runout ``R0`` (complex), eccentricity ``e`` (m), unbalance phase ``b``, natural
frequency ``f_n`` (Hz) and loss factor ``eta = 2 zeta``. The model is linear in ``R0`` and
``A = e exp(i b)``: start values come from a grid over ``(f_n, eta)`` with those solved
linearly (variable projection), then ``scipy.optimize.least_squares`` refines all six real
parameters. Standard uncertainties come from the Jacobian at the solution, ``cov = (J^T J)^-1``
scaled by the residual variance (or with absolute ``sigma`` when given).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from rubexp._validate import RubexpError
from rubexp.signal.filters import as_signal

__all__ = ["JeffcottFit", "fit_jeffcott", "jeffcott_model"]


@dataclass(frozen=True)
class JeffcottFit:
    """Result of :func:`fit_jeffcott` (SI; standard uncertainties ``*_std``)."""

    eccentricity_m: float
    natural_frequency_hz: float
    loss_factor: float
    slow_roll_m: complex
    phase_rad: float
    eccentricity_std_m: float
    natural_frequency_std_hz: float
    loss_factor_std: float
    slow_roll_std_m: complex  # standard uncertainty of the real and imaginary parts
    phase_std_rad: float
    residual_rms_m: float
    n_points: int
    covariance: NDArray[np.float64]  # of (e, f_n, eta, Re R0, Im R0, b), SI units

    def predict(self, speed_hz: ArrayLike) -> NDArray[np.complex128]:
        """Fitted 1X vector (m) at ``speed_hz``."""
        return jeffcott_model(speed_hz, self.eccentricity_m, self.natural_frequency_hz,
                              self.loss_factor, self.slow_roll_m, self.phase_rad)


def jeffcott_model(speed_hz: ArrayLike, eccentricity_m: float, natural_frequency_hz: float,
                   loss_factor: float, slow_roll_m: complex = 0j,
                   phase_rad: float = 0.0) -> NDArray[np.complex128]:
    """Jeffcott 1X response ``R0 + e e^{ib} f^2 / (f_n^2 - f^2 + i eta f_n f)`` (m)."""
    f = np.asarray(speed_hz, dtype=float)
    fn = natural_frequency_hz
    h = f**2 / (fn**2 - f**2 + 1j * loss_factor * fn * f)
    return slow_roll_m + eccentricity_m * np.exp(1j * phase_rad) * h


def _linear(f: NDArray, z: NDArray, wt: NDArray, fn: float, eta: float
            ) -> tuple[complex, complex, float]:
    h = f**2 / (fn**2 - f**2 + 1j * eta * fn * f)
    a = np.column_stack([np.ones_like(h), h]) * wt[:, None]
    coef, *_ = np.linalg.lstsq(a, z * wt, rcond=None)
    r = a @ coef - z * wt
    return complex(coef[0]), complex(coef[1]), float(np.vdot(r, r).real)


def fit_jeffcott(speed_hz: ArrayLike, vectors_m: ArrayLike, *,
                 sigma: float | ArrayLike | None = None) -> JeffcottFit:
    """Fit the Jeffcott unbalance response to 1X vectors measured at several speeds.

    Parameters
    ----------
    speed_hz : array_like
        Shaft speeds (Hz), at least 4 distinct, ideally spanning the critical.
    vectors_m : array_like
        Complex 1X vectors (m), same length, with a phase reference consistent over the set
        (one run, or runs aligned to the same tooth).
    sigma : float or array_like, optional
        Standard uncertainty of each vector's real and imaginary part (m). When given, the
        covariance is absolute; otherwise it is scaled by the residual variance.

    Returns
    -------
    JeffcottFit

    Raises
    ------
    RubexpError
        On mismatched, non-finite or too few points, or a non-positive speed.
    """
    f = as_signal(speed_hz, "speed_hz", min_samples=4)
    z = as_signal(vectors_m, "vectors_m", min_samples=4).astype(np.complex128)
    if np.iscomplexobj(f) or f.ndim != 1 or z.shape != f.shape:
        raise RubexpError(f"shapes {f.shape} and {z.shape}", field="speed_hz/vectors_m",
                          expected="real speeds and complex vectors of the same 1-D length")
    if np.any(f <= 0):
        raise RubexpError("holds speeds <= 0", field="speed_hz", expected="positive speeds")
    if np.unique(f).size < 4:
        raise RubexpError(f"only {np.unique(f).size} distinct speeds", field="speed_hz",
                          expected="at least 4 (6 real parameters from 2 numbers each)")
    scale = float(np.max(np.abs(z))) or 1.0
    zs = z / scale  # fit in units of the largest vector; sigma scales alike
    if sigma is None:
        wt = np.ones_like(f)
    else:
        sg = np.broadcast_to(as_signal(sigma, "sigma"), f.shape).astype(float)
        if np.any(sg <= 0):
            raise RubexpError("holds values <= 0", field="sigma")
        wt = scale / sg
    # start: grid over f_n (within and around the measured speeds) and eta
    fn_grid = np.geomspace(0.3 * f.min(), 3.0 * f.max(), 80)
    eta_grid = np.geomspace(0.005, 1.0, 25)
    best = min(((fn, eta) for fn in fn_grid for eta in eta_grid),
               key=lambda p: _linear(f, zs, wt, p[0], p[1])[2])
    r0, amp, _ = _linear(f, zs, wt, *best)
    x0 = np.array([abs(amp), best[0], best[1], r0.real, r0.imag, np.angle(amp)])

    def resid(p: NDArray) -> NDArray:
        m = jeffcott_model(f, p[0], p[1], p[2], p[3] + 1j * p[4], p[5])
        r = (m - zs) * wt
        return np.concatenate([r.real, r.imag])

    x0[0] = max(x0[0], 1e-9)
    sol = least_squares(resid, x0, bounds=([0, 1e-9, 1e-6, -np.inf, -np.inf, -np.inf],
                                           [np.inf, np.inf, 10.0, np.inf, np.inf, np.inf]),
                        x_scale="jac", xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=2000)
    p = sol.x
    jac = sol.jac
    dof = max(2 * f.size - 6, 1)
    rss = float(np.sum(sol.fun**2))
    try:
        cov = np.linalg.pinv(jac.T @ jac)
    except np.linalg.LinAlgError:  # pragma: no cover
        cov = np.full((6, 6), np.inf)
    if sigma is None:
        cov = cov * rss / dof
    # back to SI: e, Re R0, Im R0 scale with `scale`
    unit = np.array([scale, 1.0, 1.0, scale, scale, 1.0])
    cov = cov * np.outer(unit, unit)
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    model = jeffcott_model(f, p[0], p[1], p[2], p[3] + 1j * p[4], p[5]) * scale
    rms = float(np.sqrt(np.mean(np.abs(model - z) ** 2)))
    phase = float(np.angle(np.exp(1j * p[5])))
    return JeffcottFit(eccentricity_m=float(p[0] * scale), natural_frequency_hz=float(p[1]),
                       loss_factor=float(p[2]), slow_roll_m=complex(p[3], p[4]) * scale,
                       phase_rad=phase, eccentricity_std_m=float(std[0]),
                       natural_frequency_std_hz=float(std[1]), loss_factor_std=float(std[2]),
                       slow_roll_std_m=complex(std[3], std[4]), phase_std_rad=float(std[5]),
                       residual_rms_m=rms, n_points=int(f.size), covariance=cov)

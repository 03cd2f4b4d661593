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

from rubexp._validate import RubexpError
from rubexp.signal.filters import as_signal

__all__ = ["JeffcottFit", "fit_jeffcott", "fit_jeffcott_robust", "jeffcott_model",
           "ResponseBand", "response_band", "COVARIANCE_PARAMETERS", "FALSE_OUTLIER_RATE",
           "GROSS_MISS"]

#: Order of the parameters in :attr:`JeffcottFit.covariance`.
COVARIANCE_PARAMETERS: tuple[str, ...] = ("eccentricity_m", "natural_frequency_hz",
                                          "loss_factor", "slow_roll_real_m",
                                          "slow_roll_imag_m", "phase_rad")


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

    def band(self, speed_hz: ArrayLike) -> ResponseBand:
        """The slow-roll compensated response and its standard uncertainty at ``speed_hz``
        (:func:`response_band`)."""
        return response_band(speed_hz, self.eccentricity_m, self.natural_frequency_hz,
                             self.loss_factor, self.covariance)

    def free_radius(self, speed_hz: float) -> tuple[float, float]:
        """The free rotor's 1X radius at ``speed_hz`` (m, a circle: ``|predict|``) and the
        standard uncertainty of the response there."""
        return (abs(complex(np.atleast_1d(self.predict(speed_hz))[0])),
                float(self.band(speed_hz).amplitude_std_m[0]))


@dataclass(frozen=True, eq=False)
class ResponseBand:
    """The fitted unbalance response without slow roll, ``e h(f)``, against speed.

    Attributes
    ----------
    speed_hz : ndarray
    amplitude_m, amplitude_std_m : ndarray
        ``|e h(f)|`` and its standard uncertainty.
    lag_rad, lag_std_rad : ndarray
        Phase lag behind the unbalance, ``-arg h(f)`` in ``[0, pi]`` (``pi / 2`` at ``f_n``),
        and its standard uncertainty.
    """

    speed_hz: NDArray[np.float64]
    amplitude_m: NDArray[np.float64]
    amplitude_std_m: NDArray[np.float64]
    lag_rad: NDArray[np.float64]
    lag_std_rad: NDArray[np.float64]


def response_band(speed_hz: ArrayLike, eccentricity_m: float, natural_frequency_hz: float,
                  loss_factor: float, covariance: ArrayLike) -> ResponseBand:
    """Amplitude and phase lag of the fitted response ``e h(f)`` with their uncertainties.

    ``h(f) = f^2 / (f_n^2 - f^2 + i eta f_n f)``. The uncertainties propagate the fit's
    covariance (:attr:`JeffcottFit.covariance`, parameters :data:`COVARIANCE_PARAMETERS`) to
    first order: with ``D = f_n^2 - f^2 + i eta f_n f``, ``d ln(e h) = de / e - (2 f_n +
    i eta f) df_n / D - i f_n f deta / D``; its real part is the relative amplitude change,
    its imaginary part the phase change. The lag is measured from the fitted unbalance
    direction, so the phase's own uncertainty (a common rotation of every vector) is not in
    it.
    """
    f = np.atleast_1d(np.asarray(speed_hz, dtype=float))
    cov = np.asarray(covariance, dtype=float)
    if cov.shape != (6, 6):
        raise RubexpError(f"has shape {cov.shape}", field="covariance",
                          expected="6 x 6 over " + ", ".join(COVARIANCE_PARAMETERS))
    e, fn, eta = float(eccentricity_m), float(natural_frequency_hz), float(loss_factor)
    d = fn**2 - f**2 + 1j * eta * fn * f
    h = f**2 / d
    grad = np.stack([np.full(f.shape, 1.0 / e if e > 0 else 0.0) + 0j,
                     -(2 * fn + 1j * eta * f) / d, -(1j * fn * f) / d], axis=-1)
    sub = cov[:3, :3]
    var_log_amp = np.einsum("ni,ij,nj->n", grad.real, sub, grad.real)
    var_phase = np.einsum("ni,ij,nj->n", grad.imag, sub, grad.imag)
    amp = e * np.abs(h)
    return ResponseBand(f, amp, amp * np.sqrt(np.clip(var_log_amp, 0, None)),
                        -np.angle(h), np.sqrt(np.clip(var_phase, 0, None)))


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
                 sigma: float | ArrayLike | None = None,
                 start: JeffcottFit | None = None) -> JeffcottFit:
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
    start : JeffcottFit, optional
        Start from this fit's natural frequency and loss factor instead of the grid search
        (a fit of nearly the same points: ten times faster).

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
    if start is not None:
        best = (start.natural_frequency_hz, min(max(start.loss_factor, 1e-6), 10.0))
    else:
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
    from scipy.optimize import least_squares  # here: a fit read back needs none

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


#: The chance that any point of a clean baseline set is left out as an outlier
#: (:func:`fit_jeffcott_robust`, Bonferroni over the points).
FALSE_OUTLIER_RATE = 1e-3


#: The share of its own vector a point must miss by to be left out at all: a record's 1X is
#: measured to about 1 % even where the Jeffcott model is only nearly right (a lightly
#: damped rotor's decaying transient, speed jitter on the steep phase near the critical:
#: the bundled case 2 misses by up to 1.6 %), while a wrong probe sensitivity misses by half
#: or more (a phase reference a tooth off, 6 degrees, misses by 10 % and stays in).
GROSS_MISS = 0.25


def _prediction_cov(fit: JeffcottFit, speed_hz: float) -> NDArray[np.float64]:
    """The 2 x 2 covariance of the fitted vector's real and imaginary parts at one speed
    (the fit's covariance propagated to first order)."""
    f, fn, eta, e = speed_hz, fit.natural_frequency_hz, fit.loss_factor, fit.eccentricity_m
    d = fn**2 - f**2 + 1j * eta * fn * f
    u = np.exp(1j * fit.phase_rad)
    h = f**2 / d
    g = np.array([u * h, -e * u * f**2 * (2 * fn + 1j * eta * f) / d**2,
                  -e * u * f**2 * (1j * fn * f) / d**2, 1.0, 1j, 1j * e * u * h])
    jac = np.stack([g.real, g.imag])
    return jac @ np.asarray(fit.covariance, dtype=float) @ jac.T


def fit_jeffcott_robust(speed_hz: ArrayLike, vectors_m: ArrayLike
                        ) -> tuple[JeffcottFit, NDArray[np.bool_]]:
    """:func:`fit_jeffcott` that leaves out points the others do not explain, and which.

    Each point in turn is left out and predicted from the fit of the rest (a gross point
    pulls a fit through itself, so only the others' fit shows it: one record with a gain of
    3 near the critical misses the full fit by 6 median residuals, the others' fit by 800).
    Its miss ``d`` is weighed by what the rest's fit expects, ``S = s^2 I + C_pred`` (the
    rest's residual variance per component and the covariance of the prediction there:
    an extrapolated end point is uncertain), and ``d^T S^-1 d / 2``, about ``F(2, dof)``
    for a point that belongs, is compared with that distribution. The point least likely
    is left out when its chance is below :data:`FALSE_OUTLIER_RATE` over the number of
    points and its miss is gross, above :data:`GROSS_MISS` of its own vector (the
    statistics assume the model exact, which a real rotor's is not to its noise level:
    the bundled samples' transients alone fail them); then again, while more than 6 points
    stay. The fits of the rest start from the
    full fit (no grid search).

    Returns
    -------
    fit : JeffcottFit
        The fit of the points kept.
    kept : ndarray of bool
        Which points it used.
    """
    from scipy.stats import f as f_dist

    f = np.asarray(speed_hz, dtype=np.float64)
    z = np.asarray(vectors_m, dtype=np.complex128)
    keep = np.ones(f.shape, dtype=bool)
    fit = fit_jeffcott(f, z)
    floor = 1e-3 * float(np.max(np.abs(z))) if z.size else 0.0
    while keep.sum() > 6:
        n = int(keep.sum())
        dof = 2 * (n - 1) - 6
        best: tuple[float, int] | None = None
        for i in np.flatnonzero(keep):
            trial = keep.copy()
            trial[i] = False
            try:
                ft = fit_jeffcott(f[trial], z[trial], start=fit)
            except RubexpError:
                continue
            miss = z[i] - complex(ft.predict(f[i]))
            if abs(miss) <= max(floor, GROSS_MISS * abs(z[i])):
                continue
            s2 = ft.residual_rms_m**2 * (n - 1) / dof
            cov = s2 * np.eye(2) + _prediction_cov(ft, float(f[i]))
            dv = np.array([miss.real, miss.imag])
            try:
                stat = float(dv @ np.linalg.solve(cov, dv)) / 2.0
            except np.linalg.LinAlgError:
                continue
            p = float(f_dist.sf(stat, 2, dof))
            if best is None or p < best[0]:
                best = (p, int(i))
        if best is None or best[0] >= FALSE_OUTLIER_RATE / n:
            break
        keep[best[1]] = False
        fit = fit_jeffcott(f[keep], z[keep])  # the kept points' own fit, from the grid
    return fit, keep

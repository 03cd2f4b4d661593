"""The baseline records' fit: the (an)isotropic Jeffcott rotor of
:mod:`rubexp.analysis.eccentricity_aniso` fitted to forward and backward 1X vectors in
however many phase references the records have.

**Phase references.** A record's 1X phase is relative to its own shaft angle; records whose
angles share a reference (aligned by the gear's tooth signature, or a once-per-revolution
mark) form a group. A shift ``phi`` of a group's shaft angle turns its forward vectors by
``e^{-i phi}`` and its backward ones by ``e^{+i phi}``. The largest group is the reference
(its rotation is in ``b``); every other group's rotation is unknown and profiled out: the
least-squares ``u = e^{-i phi}`` maximises ``Re(u c)``, ``c = sum conj(F_k) F_m,k + B_k
conj(B_m,k)``, so ``u = conj(c) / |c|``. For a group of one record that leaves ``|F|``,
``|B|`` and the invariant ``F B``: the amplitudes (and the ellipse's orientation, which does
not depend on the shaft angle). Each profiled rotation costs one degree of freedom.

**Uncertainty.** The forward and backward residuals get their own variance (the forward one
holds the model's misses near the critical: speed jitter on the steep phase, decaying
transients; the backward one mostly noise), each from its residuals; the covariance is
``(J^T W J)^-1`` at the solution, with ``J`` the Jacobian of the profiled residuals (to first
order that of the projection, so the unknown rotations widen it honestly).

**Anisotropy test.** The isotropic fit is nested in the anisotropic one (``d = 0``; ``beta``
then has no effect): with both weighted alike, ``F = ((RSS_iso - RSS_aniso) / 2) / (RSS_aniso
/ dof)`` is about ``F(2, dof)`` for an isotropic rotor (near ``d = 0`` the backward 1X is
linear in the complex number ``d e^{i beta}``: two parameters). The anisotropic fit is the
run's when the chance is below :data:`ANISOTROPY_FALSE_ALARM` and the isotropic fit's
eccentricity lies beyond ``K_SIGMA`` of the anisotropic fit's standard uncertainties from it:
ignoring the anisotropy would bias e beyond what the run states (the isotropic fit's bias
grows as the square of the split: +0.6 % at ``K_y / K_x = 0.95``, +2.5 % at 0.9, +12 % at
0.8). The statistic assumes the model exact to the records' noise; on simulated isotropic
rotors it fell below 1e-3 on 1 of 40 (a split of 1e-4 resolved, moving e by 1e-3 of a
sigma).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from rubexp._validate import RubexpError
from rubexp.analysis.eccentricity import FALSE_OUTLIER_RATE, GROSS_MISS, fit_jeffcott
from rubexp.analysis.eccentricity_aniso import (
    N_ANISO,
    N_ISO,
    AnisotropyTest,
    BaselineFit,
    anisotropic_model,
    jacobian,
    model_arguments,
)
from rubexp.analysis.kinematics import K_SIGMA

__all__ = ["fit_baselines", "fit_baselines_robust", "ANISOTROPY_FALSE_ALARM", "FIT_SOURCES",
           "MODELS"]

#: The chance that an isotropic rotor's baselines are called anisotropic.
ANISOTROPY_FALSE_ALARM = 1e-3

#: What a fit rested on: every record's complex 1X in one phase reference, amplitudes only
#: (no two records share a reference), or both.
FIT_SOURCES: tuple[str, ...] = ("complex", "amplitude", "complex+amplitude")

#: ``model`` of :func:`fit_baselines`: tested, or one imposed.
MODELS: tuple[str, ...] = ("auto", "isotropic", "anisotropic")


@dataclass(frozen=True, eq=False)
class _Data:
    """Baselines in units of the largest forward vector, with their phase groups (0: the
    reference) and the weights of the forward and backward residuals."""

    f: NDArray[np.float64]
    fwd: NDArray[np.complex128]
    bwd: NDArray[np.complex128]
    group: NDArray[np.int64]
    n_groups: int
    w_fwd: float = 1.0
    w_bwd: float = 1.0

    def weighted(self, w_fwd: float, w_bwd: float) -> _Data:
        return _Data(self.f, self.fwd, self.bwd, self.group, self.n_groups, w_fwd, w_bwd)


def _data(f: NDArray, fwd: NDArray, bwd: NDArray, group: NDArray, w_fwd: float = 1.0,
          w_bwd: float = 1.0) -> _Data:
    """Renumber the groups, largest first (ties: the first seen)."""
    labels, first, counts = np.unique(group, return_index=True, return_counts=True)
    order = sorted(range(labels.size), key=lambda i: (-counts[i], first[i]))
    remap = {int(labels[j]): k for k, j in enumerate(order)}
    g = np.array([remap[int(x)] for x in group], dtype=np.int64)
    return _Data(f, fwd, bwd, g, int(labels.size), w_fwd, w_bwd)


def _rotations(data: _Data, fm: NDArray, bm: NDArray) -> NDArray[np.complex128]:
    """Per point, its group's profiled rotation ``u`` (1 for the reference group)."""
    terms = (data.w_fwd**2 * np.conj(data.fwd) * fm
             + data.w_bwd**2 * data.bwd * np.conj(bm))
    c = (np.bincount(data.group, terms.real, data.n_groups)
         + 1j * np.bincount(data.group, terms.imag, data.n_groups))
    mag = np.abs(c)
    u = np.where(mag > 0, np.conj(c) / np.where(mag > 0, mag, 1.0), 1.0)
    u[0] = 1.0
    return u[data.group]


def _residuals(p: NDArray, data: _Data) -> NDArray[np.float64]:
    fm, bm = anisotropic_model(data.f, *model_arguments(p))
    u = _rotations(data, fm, bm)
    rf = (data.fwd - u * fm) * data.w_fwd
    rb = (data.bwd - np.conj(u) * bm) * data.w_bwd
    return np.concatenate([rf.real, rf.imag, rb.real, rb.imag])


#: Smallest residual variance per component, in units of the largest forward vector squared
#: (rounding of exact data: weights stay finite).
_VAR_FLOOR = 1e-24

_LOWER = np.array([0.0, 1e-9, 1e-6, -np.inf, -np.inf, -np.inf, -3.0, -np.inf])
_UPPER = np.array([np.inf, np.inf, 10.0, np.inf, np.inf, np.inf, 3.0, np.inf])


def _solve(data: _Data, x0: NDArray) -> Any:
    n = x0.size
    x = np.clip(x0, _LOWER[:n], _UPPER[:n])
    return least_squares(_residuals, x, args=(data,), bounds=(_LOWER[:n], _UPPER[:n]),
                         x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=100 * n)


def _iso_starts(data: _Data) -> list[NDArray]:
    """Start values: the complex grid of :func:`fit_jeffcott` on the reference group when it
    has 4 speeds, and a grid over ``(f_n, eta)`` of the amplitudes ``|F| ~ e |h|``."""
    starts = []
    ref = data.group == 0
    if np.unique(data.f[ref]).size >= 4:
        try:
            fit = fit_jeffcott(data.f[ref], data.fwd[ref])
        except RubexpError:
            pass
        else:
            starts.append(np.array([fit.eccentricity_m, fit.natural_frequency_hz,
                                    fit.loss_factor, fit.slow_roll_m.real,
                                    fit.slow_roll_m.imag, fit.phase_rad]))
    f, amp = data.f, np.abs(data.fwd)
    fn_grid = np.geomspace(0.3 * f.min(), 3.0 * f.max(), 80)[:, None, None]
    eta_grid = np.geomspace(0.005, 1.0, 25)[None, :, None]
    h_abs = np.abs(f**2 / (fn_grid**2 - f**2 + 1j * eta_grid * fn_grid * f))
    e_grid = (h_abs @ amp) / np.einsum("ijk,ijk->ij", h_abs, h_abs)  # least squares per cell
    cost = np.sum((amp - e_grid[..., None] * h_abs) ** 2, axis=-1)
    i, j = np.unravel_index(int(np.argmin(cost)), cost.shape)
    e, fn, eta = float(e_grid[i, j]), float(fn_grid[i, 0, 0]), float(eta_grid[0, j, 0])
    h = f**2 / (fn**2 - f**2 + 1j * eta * fn * f)
    b = float(np.angle(np.sum(data.fwd[ref] * np.conj(h[ref]))))
    starts.append(np.array([max(e, 1e-9), fn, eta, 0.0, 0.0, b]))
    return starts


def _best(data: _Data, starts: Sequence[NDArray]) -> Any:
    sols = [_solve(data, x0) for x0 in starts]
    return min(sols, key=lambda s: float(np.sum(s.fun**2)))


def _aniso_starts(data: _Data, iso: NDArray) -> list[NDArray]:
    """From the isotropic solution, a few splits ``d`` either way, each with the backward
    phase that best matches the measured backward vectors."""
    starts = []
    for d in (-0.2, -0.06, -0.02, 0.02, 0.06, 0.2):
        p = np.concatenate([iso, [d, 0.0]])
        fm, bm = anisotropic_model(data.f, *model_arguments(p))
        u = _rotations(data.weighted(data.w_fwd, 0.0), fm, bm)
        p[7] = float(np.angle(np.sum(data.bwd * u * np.conj(bm))))
        starts.append(p)
    return starts


def _variances(data: _Data, p: NDArray) -> tuple[float, float, int]:
    """Forward and backward residual variances per component (unweighted units) and the
    fit's degrees of freedom; each part's share of the parameters taken off its count."""
    r = _residuals(p, data.weighted(1.0, 1.0))
    n = data.f.size
    n_par = p.size + data.n_groups - 1
    dof = 4 * n - n_par
    dof_f: float
    dof_b: float
    if p.size == N_ISO:  # the backward residuals are the data: the parameters are forward
        dof_f, dof_b = 2 * n - n_par, 2 * n
    else:
        dof_f = dof_b = 2 * n - n_par / 2
    rf, rb = r[: 2 * n], r[2 * n:]
    return (float(rf @ rf) / max(dof_f, 1), float(rb @ rb) / max(dof_b, 1), dof)


def _result(data: _Data, sol: Any, scale: float, aniso: bool, source: str,
            test: AnisotropyTest | None, iso_e: float) -> BaselineFit:
    p = np.array(sol.x, dtype=float)
    var_f, var_b, dof = _variances(data, p)
    # the covariance with each part weighted by its own variance
    wdata = data.weighted(1 / np.sqrt(max(var_f, _VAR_FLOOR)),
                          1 / np.sqrt(max(var_b, _VAR_FLOOR)) if aniso else 0.0)
    jac = jacobian(lambda q: _residuals(q, wdata), p)
    cov = np.linalg.pinv(jac.T @ jac)
    unit = np.ones(p.size)
    unit[[0, 3, 4]] = scale
    cov = cov * np.outer(unit, unit)
    full = np.zeros((N_ANISO, N_ANISO))
    full[: p.size, : p.size] = cov
    std = np.sqrt(np.clip(np.diag(full), 0, None))
    p_si = np.zeros(N_ANISO)
    p_si[: p.size] = p
    p_si[[0, 3, 4]] *= scale
    p_si[5] = float(np.angle(np.exp(1j * p_si[5])))
    p_si[7] = float(np.angle(np.exp(1j * p_si[7])))
    if aniso and p_si[6] < 0:  # the same rotor with the axes swapped: f_2 the higher
        p_si[6], p_si[7] = -p_si[6], float(np.angle(-np.exp(1j * p_si[7])))
        flip = np.ones(N_ANISO)
        flip[6] = -1.0
        full = full * np.outer(flip, flip)
    fm, bm = anisotropic_model(data.f, *model_arguments(p))
    u = _rotations(data, fm, bm)
    rms = float(np.sqrt(np.mean(np.abs(data.fwd - u * fm) ** 2))) * scale
    aligned = tuple(bool(g == 0 and np.count_nonzero(data.group == 0) > 1)
                    for g in data.group)
    return BaselineFit(
        eccentricity_m=float(p_si[0]), natural_frequency_hz=float(p_si[1]),
        loss_factor=float(p_si[2]), slow_roll_m=complex(p_si[3], p_si[4]),
        phase_rad=float(p_si[5]), eccentricity_std_m=float(std[0]),
        natural_frequency_std_hz=float(std[1]), loss_factor_std=float(std[2]),
        slow_roll_std_m=complex(std[3], std[4]), phase_std_rad=float(std[5]),
        residual_rms_m=rms, n_points=int(data.f.size), covariance=full[:6, :6].copy(),
        anisotropic=aniso, log_frequency_ratio=float(p_si[6]),
        backward_phase_rad=float(p_si[7]), covariance_full=full, source=source,
        phase_aligned=aligned, rotations=u, forward_sigma_m=float(np.sqrt(var_f)) * scale,
        backward_sigma_m=float(np.sqrt(var_b)) * scale, dof=int(dof), anisotropy=test,
        isotropic_eccentricity_m=iso_e, params=p_si)


def _prepare(speed_hz: ArrayLike, forward_m: ArrayLike, backward_m: ArrayLike | None,
             groups: ArrayLike | None) -> tuple[_Data, float]:
    f = np.asarray(speed_hz, dtype=float)
    fwd = np.asarray(forward_m, dtype=np.complex128)
    bwd = (np.zeros_like(fwd) if backward_m is None
           else np.asarray(backward_m, dtype=np.complex128))
    grp = (np.zeros(f.shape, dtype=np.int64) if groups is None
           else np.asarray(groups, dtype=np.int64))
    if not (f.ndim == 1 and fwd.shape == f.shape == bwd.shape == grp.shape):
        raise RubexpError(f"shapes {f.shape}, {fwd.shape}, {bwd.shape}, {grp.shape}",
                          field="speed_hz/forward_m/backward_m/groups",
                          expected="1-D arrays of one length")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(fwd)) and np.all(np.isfinite(bwd))):
        raise RubexpError("non-finite values", field="speed_hz/forward_m/backward_m")
    if np.any(f <= 0):
        raise RubexpError("holds speeds <= 0", field="speed_hz", expected="positive speeds")
    data = _data(f, fwd, bwd, grp)
    n_info = 2 * f.size - (data.n_groups - 1)
    if np.unique(f).size < 4 or n_info <= N_ISO:
        raise RubexpError(f"{f.size} speeds in {data.n_groups} phase references give "
                          f"{n_info} forward numbers", field="speed_hz",
                          expected=f"more than {N_ISO} (6 parameters; each record 2, less one "
                                   "per phase reference beyond the first) at 4 or more speeds")
    scale = float(np.max(np.abs(fwd))) or 1.0
    return _data(f, fwd / scale, bwd / scale, grp), scale


def _source(data: _Data) -> str:
    n_ref = int(np.count_nonzero(data.group == 0))
    if n_ref <= 1:
        return "amplitude"
    return "complex" if n_ref == data.f.size else "complex+amplitude"


def _fit_iso(data: _Data, start: NDArray | None = None) -> Any:
    return _best(data.weighted(1.0, 0.0),
                 [start[:N_ISO]] if start is not None else _iso_starts(data))


def _weighted(data: _Data, p: NDArray) -> tuple[_Data, int]:
    """The data weighted by the forward and backward residual variances at ``p``."""
    var_f, var_b, dof = _variances(data, p)
    return (data.weighted(1 / np.sqrt(max(var_f, _VAR_FLOOR)),
                          1 / np.sqrt(max(var_b, _VAR_FLOOR))), dof)


def _fit_aniso(data: _Data, iso: NDArray, start: NDArray | None) -> tuple[Any, _Data, int]:
    """The anisotropic fit (from ``start``, else from splits of the isotropic one), each
    part weighted by its variance from the anisotropic residuals; with the weighted data and
    the degrees of freedom."""
    w, _ = _weighted(data, iso if start is None else start)
    an = _solve(w, start) if start is not None else _best(w, _aniso_starts(w, iso))
    for _ in range(2):  # the weights from the anisotropic residuals, refitted
        w, dof = _weighted(data, an.x)
        an = _solve(w, an.x)
    return an, w, dof


def fit_baselines(speed_hz: ArrayLike, forward_m: ArrayLike, backward_m: ArrayLike | None = None,
                  groups: ArrayLike | None = None, *, model: str = "auto",
                  start: BaselineFit | None = None) -> BaselineFit:
    """Fit the (an)isotropic Jeffcott rotor to baseline 1X vectors (see the module notes).

    Parameters
    ----------
    speed_hz : array_like
        Shaft speeds (Hz), at least 4 distinct.
    forward_m, backward_m : array_like
        Forward and backward 1X vectors (m) against each record's own shaft angle (without
        backward vectors: isotropic).
    groups : array_like of int, optional
        Phase reference of each record: records with the same label share one (all, when
        not given). A record alone in its group gives its amplitudes.
    model : {"auto", "isotropic", "anisotropic"}
        ``"auto"``: test for two natural frequencies and use them when found.
    start : BaselineFit, optional
        Start from this fit (a fit of nearly the same points: no grid search).

    Returns
    -------
    BaselineFit

    Raises
    ------
    RubexpError
        On mismatched, non-finite or too few points, a non-positive speed, or an unknown
        model.
    """
    from rubexp._validate import check_option

    check_option(model, MODELS, "model")
    data, scale = _prepare(speed_hz, forward_m, backward_m, groups)
    x_start = None
    if start is not None:
        x_start = np.array(start.params, dtype=float)
        x_start[[0, 3, 4]] /= scale
    source = _source(data)
    aniso_ok = backward_m is not None and 4 * data.f.size - N_ANISO - data.n_groups >= 2
    if model == "anisotropic" and aniso_ok and x_start is not None and start is not None \
            and start.anisotropic:  # refit near a known anisotropic solution
        an, _, _ = _fit_aniso(data, x_start[:N_ISO], x_start)
        return _result(data, an, scale, True, source, start.anisotropy,
                       start.isotropic_eccentricity_m)
    iso = _fit_iso(data, x_start)
    iso_e = float(iso.x[0]) * scale
    if model == "isotropic" or not aniso_ok:
        return _result(data, iso, scale, False, source, None, iso_e)
    an, w, dof = _fit_aniso(data, iso.x, None)
    rss_iso = float(np.sum(_residuals(np.concatenate([iso.x, [0.0, 0.0]]), w) ** 2))
    rss_an = float(np.sum(an.fun**2))
    from scipy.stats import f as f_dist

    stat = max((rss_iso - rss_an) / 2, 0.0) / max(rss_an / dof, 1e-300)
    pval = float(f_dist.sf(stat, 2, dof))
    fit_an = _result(data, an, scale, True, source, None, iso_e)
    shift = abs(iso_e - fit_an.eccentricity_m) / max(fit_an.eccentricity_std_m, 1e-300)
    test = AnisotropyTest(float(stat), pval, int(dof), ANISOTROPY_FALSE_ALARM,
                          bool(pval < ANISOTROPY_FALSE_ALARM and shift > K_SIGMA),
                          float(shift), K_SIGMA)
    if test.found or model == "anisotropic":
        return dataclasses.replace(fit_an, anisotropy=test)
    return _result(data, iso, scale, False, source, test, iso_e)


def _forward_prediction(fit: BaselineFit, speed_hz: float, u: complex
                        ) -> tuple[complex, NDArray[np.float64]]:
    """A point's predicted forward 1X in its own phase (``u`` its rotation) and the 2 x 2
    covariance of its real and imaginary parts."""
    f = np.atleast_1d(speed_hz)
    n = N_ANISO if fit.anisotropic else N_ISO
    p = fit.params[:n]

    def fwd(q: NDArray) -> NDArray:
        z = u * anisotropic_model(f, *model_arguments(q))[0]
        return np.concatenate([z.real, z.imag])

    jac = jacobian(fwd, p)
    z = fwd(p)
    return complex(z[0], z[1]), jac @ fit.covariance_full[:n, :n] @ jac.T


def _loo_stat(f: NDArray, fwd: NDArray, bwd: NDArray | None, grp: NDArray,
              keep: NDArray[np.bool_], i: int, fit: BaselineFit, model: str, floor: float
              ) -> float | None:
    """The chance of record ``i``'s forward miss from the fit of the other kept records, or
    None when it is not a gross miss (or the rest cannot be fitted)."""
    from scipy.stats import f as f_dist

    trial = keep.copy()
    trial[i] = False
    try:
        ft = fit_baselines(f[trial], fwd[trial], None if bwd is None else bwd[trial],
                           grp[trial], model=model, start=fit)
    except RubexpError:
        return None
    mates = np.flatnonzero(trial & (grp == grp[i]))
    alone = mates.size == 0
    if alone:  # its phase is its own: the model turned onto it, only the amplitude missed
        pred = complex(np.atleast_1d(ft.predict(f[i]))[0])
        u = complex(np.exp(1j * (np.angle(fwd[i]) - np.angle(pred)))) if pred else 1.0
    else:
        u = complex(ft.rotations[int(np.searchsorted(np.flatnonzero(trial), mates[0]))])
    zp, cpred = _forward_prediction(ft, float(f[i]), u)
    miss = fwd[i] - zp
    if abs(miss) <= max(floor, GROSS_MISS * abs(fwd[i])):
        return None
    s2 = ft.forward_sigma_m**2
    dv = np.array([miss.real, miss.imag])
    if alone:
        r = np.array([fwd[i].real, fwd[i].imag]) / (abs(fwd[i]) or 1.0)
        return float(f_dist.sf(float(dv @ r) ** 2 / (s2 + float(r @ cpred @ r)), 1, ft.dof))
    try:
        stat = float(dv @ np.linalg.solve(s2 * np.eye(2) + cpred, dv)) / 2
    except np.linalg.LinAlgError:
        return None
    return float(f_dist.sf(stat, 2, ft.dof))


def fit_baselines_robust(speed_hz: ArrayLike, forward_m: ArrayLike,
                         backward_m: ArrayLike | None = None, groups: ArrayLike | None = None
                         ) -> tuple[BaselineFit, NDArray[np.bool_]]:
    """:func:`fit_baselines` that leaves out records the others do not explain, and which.

    As :func:`~rubexp.analysis.eccentricity.fit_jeffcott_robust`, with the model the
    anisotropy test chose on all records: each record in turn is predicted from the fit of
    the rest; its forward miss, weighed by the rest's forward variance and the prediction's
    covariance, is compared with ``F(2, dof)`` (``F(1, dof)`` along its own vector for a
    record alone in its phase reference, whose phase the rest cannot predict); the least
    likely is left out when its chance is below :data:`FALSE_OUTLIER_RATE` over the number
    of records and it misses by more than :data:`GROSS_MISS` of its vector, then again while
    more than 6 records stay. The anisotropy is tested again on the records kept.

    Returns
    -------
    fit : BaselineFit
        The fit of the records kept.
    kept : ndarray of bool
        Which records it used.
    """
    f = np.asarray(speed_hz, dtype=float)
    fwd = np.asarray(forward_m, dtype=np.complex128)
    bwd = None if backward_m is None else np.asarray(backward_m, dtype=np.complex128)
    grp = (np.zeros(f.shape, dtype=np.int64) if groups is None
           else np.asarray(groups, dtype=np.int64))
    keep = np.ones(f.shape, dtype=bool)
    fit = fit_baselines(f, fwd, bwd, grp)
    model = "anisotropic" if fit.anisotropic else "isotropic"
    floor = 1e-3 * float(np.max(np.abs(fwd))) if fwd.size else 0.0
    dropped = False
    while keep.sum() > 6:
        n = int(keep.sum())
        chances = {int(i): _loo_stat(f, fwd, bwd, grp, keep, int(i), fit, model, floor)
                   for i in np.flatnonzero(keep)}
        found = [(p, i) for i, p in chances.items() if p is not None]
        if not found or min(found)[0] >= FALSE_OUTLIER_RATE / n:
            break
        keep[min(found)[1]] = False
        dropped = True
        fit = fit_baselines(f[keep], fwd[keep], None if bwd is None else bwd[keep],
                            grp[keep], model=model)
    if dropped:
        fit = fit_baselines(f[keep], fwd[keep], None if bwd is None else bwd[keep], grp[keep])
    return fit, keep

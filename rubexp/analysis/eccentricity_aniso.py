"""Eccentricity from whatever the baseline records support: complex 1X vectors where their
phases share a reference, 1X amplitudes where they do not, and two natural frequencies where
the rotor's supports differ along two axes.

**The anisotropic Jeffcott rotor.** Supports of stiffness ``K_1``, ``K_2`` along two
perpendicular principal axes (axis 1 at angle ``alpha`` from the probes' x), the same
damping ``c`` along both (a damper acts on the velocity, whatever the springs): each axis is
a one-degree-of-freedom oscillator driven by its component of the unbalance force
``m e Omega^2 exp(i (Omega t + b))``. In the principal frame, with ``A_p = e exp(i (b -
alpha))``, ``x_1 = Re[A_p h_1 e^{i Omega t}]`` and ``x_2 = Re[-i A_p h_2 e^{i Omega t}]``,
where ``h_j(f) = f^2 / (f_j^2 - f^2 + i g f)`` and ``g = c / (2 pi m)`` (the loss factor of
axis ``j`` is ``g / f_j``). Writing ``x_1 + i x_2 = F_p e^{i Omega t} + B_p e^{-i Omega t}``
(``Re[w e^{i Omega t}] = (w e^{i Omega t} + conj(w) e^{-i Omega t}) / 2``) gives
``F_p = A_p (h_1 + h_2) / 2`` and ``B_p = conj(A_p) conj(h_1 - h_2) / 2``; back in the probes'
frame (``z = e^{i alpha} z_p``)::

    F(f) = R0 + e e^{i b} h_s(f),        h_s = (h_1 + h_2) / 2
    B(f) = e e^{i beta} conj(h_d(f)),    h_d = (h_1 - h_2) / 2,   beta = 2 alpha - b

with the slow roll ``R0`` (a pattern on the shaft turns with it: forward). Isotropic supports
(``h_1 = h_2 = h``) give the Jeffcott response ``R0 + e e^{ib} h`` and no backward 1X. The 1X
orbit is an ellipse of semi-axes ``|F| +- |B|``.

Parameters: ``f_0 = sqrt(f_1 f_2)`` (what ``rig.toml`` states for such a rotor), the log
ratio ``d = ln(f_2 / f_1)``, the loss factor ``eta = g / f_0``, and ``e``, ``R0``, ``b``,
``beta``. ``(d, beta)`` and ``(-d, beta + pi)`` are the same rotor (the axes swapped).

The fit itself (phase references, uncertainty, the anisotropy test) is
:mod:`rubexp.analysis.baseline_fit`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rubexp.analysis.eccentricity import COVARIANCE_PARAMETERS, ResponseBand

__all__ = ["anisotropic_model", "BaselineFit", "AnisotropyTest", "FULL_PARAMETERS",
           "N_ISO", "N_ANISO", "model_arguments", "jacobian", "forward_band", "run_json_band"]

#: Order of the parameters of :attr:`BaselineFit.covariance_full` (the first six are
#: :data:`~rubexp.analysis.eccentricity.COVARIANCE_PARAMETERS`).
FULL_PARAMETERS: tuple[str, ...] = (*COVARIANCE_PARAMETERS, "log_frequency_ratio",
                                    "backward_phase_rad")

#: Parameters of the isotropic and of the anisotropic fit.
N_ISO = 6
N_ANISO = 8


def anisotropic_model(speed_hz: ArrayLike, eccentricity_m: float, natural_frequency_hz: float,
                      loss_factor: float, slow_roll_m: complex = 0j, phase_rad: float = 0.0,
                      log_frequency_ratio: float = 0.0, backward_phase_rad: float = 0.0
                      ) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """Forward and backward 1X (m) of the anisotropic Jeffcott rotor (see the module notes).

    ``natural_frequency_hz`` is the geometric mean ``sqrt(f_1 f_2)``, ``log_frequency_ratio``
    ``ln(f_2 / f_1)``, ``loss_factor`` ``g / f_0``.
    """
    f = np.asarray(speed_hz, dtype=float)
    f0, d = float(natural_frequency_hz), float(log_frequency_ratio)
    f1, f2 = f0 * np.exp(-d / 2), f0 * np.exp(d / 2)
    g = loss_factor * f0
    h1 = f**2 / (f1**2 - f**2 + 1j * g * f)
    h2 = f**2 / (f2**2 - f**2 + 1j * g * f)
    fwd = slow_roll_m + eccentricity_m * np.exp(1j * phase_rad) * (h1 + h2) / 2
    bwd = eccentricity_m * np.exp(1j * backward_phase_rad) * np.conj((h1 - h2) / 2)
    return fwd, bwd


@dataclass(frozen=True)
class AnisotropyTest:
    """The test of two natural frequencies against one
    (:func:`rubexp.analysis.baseline_fit.fit_baselines`).

    Attributes
    ----------
    statistic, p_value, dof : float, float, int
        The F statistic, its chance under ``F(2, dof)`` for an isotropic rotor.
    false_alarm_rate : float
        The ``p_value`` below which the anisotropy is significant.
    found : bool
        Significant, and the isotropic fit's eccentricity beyond ``k_sigma`` standard
        uncertainties of the anisotropic fit's (``eccentricity_shift_sigmas``): the
        anisotropy matters for the eccentricity (a split the data resolve yet that moves e
        less than its uncertainty is left to the simpler fit).
    """

    statistic: float
    p_value: float
    dof: int
    false_alarm_rate: float
    found: bool
    eccentricity_shift_sigmas: float = float("nan")
    k_sigma: float = float("nan")

    def to_dict(self) -> dict[str, Any]:
        """``run.json``'s ``anisotropy_test``."""
        return {"statistic": self.statistic, "p_value": self.p_value, "dof": self.dof,
                "distribution": f"F(2, {self.dof})",
                "false_alarm_rate": self.false_alarm_rate,
                "eccentricity_shift_sigmas": self.eccentricity_shift_sigmas,
                "k_sigma": self.k_sigma, "found": self.found}


@dataclass(frozen=True, eq=False)
class BaselineFit:
    """Result of :func:`fit_baselines` (SI; standard uncertainties ``*_std``).

    The attributes of :class:`~rubexp.analysis.eccentricity.JeffcottFit` keep their meaning
    (``natural_frequency_hz`` the geometric mean of the two axes'; ``covariance`` over
    :data:`COVARIANCE_PARAMETERS`), so that the rest of processing takes either.
    """

    eccentricity_m: float
    natural_frequency_hz: float
    loss_factor: float
    slow_roll_m: complex
    phase_rad: float
    eccentricity_std_m: float
    natural_frequency_std_hz: float
    loss_factor_std: float
    slow_roll_std_m: complex
    phase_std_rad: float
    residual_rms_m: float
    n_points: int
    covariance: NDArray[np.float64]
    anisotropic: bool
    log_frequency_ratio: float
    backward_phase_rad: float
    covariance_full: NDArray[np.float64]
    source: str
    phase_aligned: tuple[bool, ...]
    rotations: NDArray[np.complex128]  # per point, the profiled u of its group (1: reference)
    forward_sigma_m: float
    backward_sigma_m: float
    dof: int
    anisotropy: AnisotropyTest | None = None
    isotropic_eccentricity_m: float = float("nan")
    params: NDArray[np.float64] = field(default_factory=lambda: np.zeros(N_ANISO))

    @property
    def natural_frequency_ratio(self) -> float:
        """``f_high / f_low`` (1 for an isotropic fit)."""
        return float(np.exp(abs(self.log_frequency_ratio)))

    @property
    def natural_frequency_ratio_std(self) -> float:
        """Standard uncertainty of :attr:`natural_frequency_ratio`."""
        var = float(self.covariance_full[6, 6]) if self.anisotropic else 0.0
        return self.natural_frequency_ratio * float(np.sqrt(max(var, 0.0)))

    @property
    def natural_frequencies_hz(self) -> tuple[float, float]:
        """``(f_low, f_high)``."""
        r = math.exp(abs(self.log_frequency_ratio) / 2)
        return self.natural_frequency_hz / r, self.natural_frequency_hz * r

    @property
    def stiff_axis_angle_rad(self) -> float:
        """Direction of the stiffer support axis (of ``f_high``) in the probes' frame,
        ``[0, pi)``: axis 1 lies at ``alpha = (beta + b) / 2``, axis 2 a quarter turn on."""
        alpha = 0.5 * (self.backward_phase_rad + self.phase_rad)
        if self.log_frequency_ratio > 0:
            alpha += np.pi / 2
        return float(np.mod(alpha, np.pi))

    def predict(self, speed_hz: ArrayLike) -> NDArray[np.complex128]:
        """Fitted forward 1X (m), in the reference group's phase."""
        return anisotropic_model(speed_hz, *model_arguments(self.params))[0]

    def predict_backward(self, speed_hz: ArrayLike) -> NDArray[np.complex128]:
        """Fitted backward 1X (m)."""
        return anisotropic_model(speed_hz, *model_arguments(self.params))[1]

    def band(self, speed_hz: ArrayLike) -> ResponseBand:
        """The slow-roll compensated forward response ``e h_s`` and its standard uncertainty
        (:func:`forward_band`)."""
        return forward_band(speed_hz, self.params, self.covariance_full)

    def free_radius(self, speed_hz: float) -> tuple[float, float]:
        """The free rotor's largest 1X radius at ``speed_hz``, the ellipse's semi-major axis
        ``|F| + |B|`` (m), and its standard uncertainty."""
        f = np.atleast_1d(float(speed_hz))

        def radius(p: NDArray) -> NDArray[np.float64]:
            fwd, bwd = anisotropic_model(f, *model_arguments(p))
            return np.abs(fwd) + np.abs(bwd)

        jac = jacobian(radius, self.params)
        var = float(jac[0] @ self.covariance_full @ jac[0])
        return float(radius(self.params)[0]), float(np.sqrt(max(var, 0.0)))

    def free_contact_band_hz(self, clearance_m: float) -> tuple[float, float | None] | None:
        """Rotor speeds (Hz) where the free rotor's orbit reaches the clearance: its larger
        semi-axis ``e (|h_s| + |h_d|)`` (the motion; the slow roll is a pattern the probes
        read on the shaft) ``>= C``; as :func:`rubexp.theory.free_contact_band_hz` (which it
        equals for an isotropic fit of the rig's ``f_n`` and ``eta``): None when it never
        touches, ``high`` None when it touches at every speed above ``low``. Two resonances
        far apart may touch in two bands: their outer limits."""
        from scipy.optimize import brentq

        lo, hi = self.natural_frequencies_hz
        e = self.eccentricity_m

        def excess(f: float | NDArray) -> NDArray:
            q = self.params.copy()
            q[3] = q[4] = 0.0
            fwd, bwd = anisotropic_model(np.atleast_1d(f), *model_arguments(q))
            return np.abs(fwd) + np.abs(bwd) - clearance_m

        f = np.geomspace(1e-3 * lo, 100.0 * hi, 6001)
        touch = excess(f) >= 0
        if not touch.any() or not e > 0:
            return None
        i0 = int(np.argmax(touch))
        low = 0.0 if i0 == 0 else float(brentq(lambda x: float(excess(x)[0]), f[i0 - 1],
                                                f[i0], xtol=1e-12, rtol=1e-12))
        if touch[-1]:
            return low, None
        i1 = int(np.flatnonzero(touch)[-1])
        return low, float(brentq(lambda x: float(excess(x)[0]), f[i1], f[i1 + 1],
                                 xtol=1e-12, rtol=1e-12))

    def details(self) -> dict[str, Any]:
        """What ``run.json["eccentricity"]`` adds to the Jeffcott fit's keys."""
        lo, hi = self.natural_frequencies_hz
        d: dict[str, Any] = {
            "fit_source": self.source,
            "phase_aligned": list(self.phase_aligned),
            "model": "anisotropic" if self.anisotropic else "isotropic",
            "anisotropic": self.anisotropic,
            "forward_sigma_mm": self.forward_sigma_m * 1e3,
            "backward_sigma_mm": self.backward_sigma_m * 1e3,
            "anisotropy_test": None if self.anisotropy is None else self.anisotropy.to_dict(),
        }
        if self.anisotropic:
            d.update({
                "natural_frequency_low_hz": lo, "natural_frequency_high_hz": hi,
                "natural_frequency_ratio": self.natural_frequency_ratio,
                "natural_frequency_ratio_std": self.natural_frequency_ratio_std,
                "stiffness_ratio": self.natural_frequency_ratio ** -2,
                "stiff_axis_angle_rad": self.stiff_axis_angle_rad,
                "isotropic_eccentricity_mm": self.isotropic_eccentricity_m * 1e3,
                "covariance_full_parameters": list(FULL_PARAMETERS),
                "covariance_full": np.asarray(self.covariance_full).tolist(),
            })
        return d


def forward_band(speed_hz: ArrayLike, params: ArrayLike, covariance: ArrayLike
                 ) -> ResponseBand:
    """Amplitude and lag behind the unbalance of the forward response ``e h_s(f)`` (slow
    roll left out) with standard uncertainties: :func:`~rubexp.analysis.eccentricity.
    response_band` for the anisotropic rotor (first-order propagation of ``covariance``
    over :data:`FULL_PARAMETERS`, numerically; ``h_s`` is symmetric in the two axes, so the
    backward phase and the sign of the log ratio do not enter)."""
    f = np.atleast_1d(np.asarray(speed_hz, dtype=float))
    p0 = np.zeros(N_ANISO)
    p_in = np.asarray(params, dtype=float)
    p0[: p_in.size] = p_in
    cov = np.zeros((N_ANISO, N_ANISO))
    c_in = np.asarray(covariance, dtype=float)
    cov[: c_in.shape[0], : c_in.shape[1]] = c_in

    def comp(p: NDArray) -> NDArray[np.complex128]:
        q = p.copy()
        q[3] = q[4] = 0.0
        return anisotropic_model(f, *model_arguments(q))[0] * np.exp(-1j * p[5])

    val = comp(p0)
    dlog = jacobian(comp, p0) / np.where(val == 0, 1.0, val)[:, None]
    var_amp = np.einsum("ni,ij,nj->n", dlog.real, cov, dlog.real)
    var_ph = np.einsum("ni,ij,nj->n", dlog.imag, cov, dlog.imag)
    amp = np.abs(val)
    return ResponseBand(f, amp, amp * np.sqrt(np.clip(var_amp, 0, None)), -np.angle(val),
                        np.sqrt(np.clip(var_ph, 0, None)))


def run_json_band(speed_hz: ArrayLike, ecc: Mapping[str, Any]) -> ResponseBand:
    """:func:`forward_band` of ``run.json["eccentricity"]``'s fit: the isotropic
    :func:`~rubexp.analysis.eccentricity.response_band` unless it is anisotropic."""
    from rubexp.analysis.eccentricity import response_band

    e_m = float(ecc["eccentricity_mm"]) * 1e-3
    fn, eta = float(ecc["natural_frequency_hz"]), float(ecc["loss_factor"])
    if not ecc.get("anisotropic"):
        return response_band(speed_hz, e_m, fn, eta, ecc["covariance"])
    params = [e_m, fn, eta, 0.0, 0.0, float(ecc["phase_rad"]),
              math.log(float(ecc["natural_frequency_ratio"])), 0.0]
    return forward_band(speed_hz, params, ecc["covariance_full"])


def model_arguments(p: NDArray) -> tuple[float, float, float, complex, float, float, float]:
    """:func:`anisotropic_model`'s arguments from a parameter vector (order
    :data:`FULL_PARAMETERS`; an isotropic one 6 long)."""
    d = float(p[6]) if p.size > 6 else 0.0
    beta = float(p[7]) if p.size > 7 else 0.0
    return (float(p[0]), float(p[1]), float(p[2]), complex(p[3], p[4]), float(p[5]), d, beta)


def jacobian(fun: Callable[[NDArray], NDArray], p: NDArray) -> NDArray:
    """Central-difference Jacobian of ``fun`` at ``p`` (one column per parameter)."""
    p = np.asarray(p, dtype=float)
    cols = []
    for i in range(p.size):
        step = 1e-6 * max(abs(p[i]), 1e-3 if i in (5, 7) else abs(p[i]) or 1.0)
        hi, lo = p.copy(), p.copy()
        hi[i] += step
        lo[i] -= step
        cols.append((np.asarray(fun(hi)) - np.asarray(fun(lo))) / (2 * step))
    return np.stack(cols, axis=-1)



"""Run-level products: the eccentricity from the stator-free baseline records."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rubexp.pipeline.graph import Context, product
from rubexp.rig import RIG_LIMITS

__all__ = ["EccentricityResult", "baseline_point"]


@dataclass(frozen=True)
class EccentricityResult:
    """Eccentricity used for the run, where it came from, and the fit behind it."""

    eccentricity_m: float | None
    source: str  # "baseline_fit", "rig" or "none"
    fit: Any
    speeds_hz: tuple[float, ...] = ()
    vectors_m: tuple[complex, ...] = ()  # forward 1X of the records kept, in the fit's phase
    failures: tuple[tuple[str, str], ...] = ()
    warnings: tuple[tuple[str, str], ...] = ()
    baselines: tuple[dict[str, Any], ...] = ()
    #: Where the fitted free rotor's larger semi-axis reaches the clearance
    #: (:meth:`~rubexp.analysis.eccentricity_aniso.BaselineFit.free_contact_band_hz`).
    free_contact_band_hz: tuple[float, float | None] | None = None

    def details(self) -> dict[str, Any]:
        """What ``run.json["eccentricity"]`` holds beyond the Jeffcott fit's keys: what the
        fit rested on (``fit_source``: complex, amplitude or both; ``phase_aligned`` per
        record kept), the anisotropy test and, when found, the two natural frequencies,
        and per baseline record its speed, 1X amplitudes and whether it was used."""
        d: dict[str, Any] = {"baselines": [dict(b) for b in self.baselines]}
        if self.fit is not None and hasattr(self.fit, "details"):
            d.update(self.fit.details())
            d["free_contact_band_hz"] = (None if self.free_contact_band_hz is None
                                         else list(self.free_contact_band_hz))
        return d


@product("eccentricity", "run")
def _eccentricity(ctx: Context) -> EccentricityResult:
    """Rotor eccentricity from stator-free baseline records (Jeffcott fit of their complex
    1X where the records share a phase reference, of their amplitudes where not; with two
    natural frequencies where the anisotropy test finds them), else rig.toml."""
    from rubexp._validate import RubexpError
    from rubexp.analysis.baseline_fit import fit_baselines_robust
    from rubexp.analysis.phase import phase_groups

    rig = ctx.rig
    st = ctx.settings
    baseline = ctx.baseline
    failures: list[tuple[str, str]] = []
    warnings: list[tuple[str, str]] = []
    if st.use_baseline_eccentricity and len(baseline) >= 4:
        points = []
        for rec in baseline:
            try:
                points.append(baseline_point(Context("record", ctx, raw_record=rec)))
            except RubexpError as exc:
                failures.append((rec.source, str(exc)))
        points, groups, notes = phase_groups(_physical(points, warnings), rig.gear_teeth)
        warnings.extend(notes)
        if len(points) >= 4:
            try:
                fit, kept = fit_baselines_robust(
                    np.array([p.speed_hz for p in points]),
                    np.array([p.vector_m for p in points]),
                    np.array([p.backward_m for p in points]), np.array(groups))
            except (RubexpError, ValueError, RuntimeError) as exc:
                warnings.append(("baseline", f"Jeffcott fit failed: {exc}"))
            else:
                return _fitted(rig, points, fit, kept, failures, warnings)
        else:
            warnings.append(("baseline", f"only {len(points)} usable baseline records: "
                             "eccentricity not fitted"))
    src = "rig" if rig.eccentricity_m is not None else "none"
    return EccentricityResult(rig.eccentricity_m, src, None, failures=tuple(failures),
                              warnings=tuple(warnings))


def _fitted(rig: Any, points: list[Any], fit: Any, kept: np.ndarray,
            failures: list[tuple[str, str]], warnings: list[tuple[str, str]]
            ) -> EccentricityResult:
    """The run's eccentricity from a baseline fit (warned of what it left out, of an
    anisotropy found, of a value far from rig.toml's), or rig.toml's when the fit's is
    beyond any rotor's."""
    for i in np.flatnonzero(~kept):
        warnings.append((points[i].source, f"1X vector at {points[i].speed_hz:.3g} Hz not "
                         "explained by the other baselines' fit (beyond their scatter and the "
                         "fit's uncertainty there): a wrong gain or phase reference? left out "
                         "of the eccentricity fit"))
    limit = RIG_LIMITS["eccentricity_m"]
    if not (math.isfinite(fit.eccentricity_m) and fit.eccentricity_m <= limit.high):
        warnings.append(("baseline", f"fitted eccentricity {fit.eccentricity_m:.3g} m beyond "
                         f"any rotor's ({limit.why}, {limit.high:g} m): not used"))
        src = "rig" if rig.eccentricity_m is not None else "none"
        return EccentricityResult(rig.eccentricity_m, src, None, failures=tuple(failures),
                                  warnings=tuple(warnings))
    if fit.anisotropic:
        warnings.append(("baseline", _anisotropy_warning(fit)))
    warnings.extend(_against_rig(fit, rig.eccentricity_m))
    used = [p for p, k in zip(points, kept, strict=True) if k]
    rotations = np.asarray(fit.rotations)
    aligned = iter(fit.phase_aligned)
    rows = []
    for p, k in zip(points, kept, strict=True):
        rows.append({"record": p.source, "speed_hz": p.speed_hz,
                     "speed_source": p.speed_source,
                     "forward_mm": abs(p.vector_m) * 1e3, "backward_mm": abs(p.backward_m) * 1e3,
                     "used": bool(k), "phase_aligned": bool(next(aligned)) if k else False})
    return EccentricityResult(
        float(fit.eccentricity_m), "baseline_fit", fit, tuple(p.speed_hz for p in used),
        tuple(complex(p.vector_m) * complex(np.conj(u)) for p, u in zip(used, rotations,
                                                                         strict=True)),
        tuple(failures), tuple(warnings), tuple(rows),
        fit.free_contact_band_hz(rig.clearance_m))


def _anisotropy_warning(fit: Any) -> str:
    """The warning naming an anisotropy found (the two natural frequencies, their ratio)."""
    lo, hi = fit.natural_frequencies_hz
    test = fit.anisotropy
    return (f"anisotropic rotor supports: the baselines' 1X ellipse needs two natural "
            f"frequencies, {lo:.4g} and {hi:.4g} Hz (ratio {fit.natural_frequency_ratio:.4f} "
            f"+- {fit.natural_frequency_ratio_std:.2g}, stiffness ratio "
            f"{fit.natural_frequency_ratio ** -2:.3f}; test F = {test.statistic:.3g}, p = "
            f"{test.p_value:.2g}); the eccentricity is the anisotropic fit's "
            f"({fit.eccentricity_m * 1e3:.4g} mm, the isotropic fit's "
            f"{fit.isotropic_eccentricity_m * 1e3:.4g} mm) and rig.toml's natural frequency "
            "their geometric mean")


def _against_rig(fit: Any, rig_m: float | None) -> list[tuple[str, str]]:
    """A warning when ``rig.toml``'s eccentricity lies beyond ``K_SIGMA`` standard
    uncertainties of the baseline fit's: the fit scales with the proximeters' scale, so a
    ratio far from 1 is a probe scale (or the rig's value) off by it. The fit's is used."""
    from rubexp.analysis.kinematics import K_SIGMA

    if rig_m is None or not rig_m > 0 or not math.isfinite(fit.eccentricity_std_m):
        return []
    if abs(fit.eccentricity_m - rig_m) <= K_SIGMA * fit.eccentricity_std_m:
        return []
    ratio = fit.eccentricity_m / rig_m
    return [("baseline", f"fitted eccentricity {fit.eccentricity_m * 1e3:.4g} mm +- "
                         f"{fit.eccentricity_std_m * 1e3:.2g} is {ratio:.3g} x rig.toml's "
                         f"{rig_m * 1e3:g} mm, beyond {K_SIGMA:g} of its uncertainty: the "
                         "proximeters' scale (or the rig's value) is off by that much? the "
                         "fit's is used")]


def _physical(points: list[Any], warnings: list[tuple[str, str]]) -> list[Any]:
    """The baseline points whose 1X no rotor's orbit exceeds (the rest warned, left out)."""
    from rubexp.analysis.plausibility import MAX_ORBIT_M

    keep = []
    for p in points:
        if abs(p.vector_m) <= MAX_ORBIT_M:
            keep.append(p)
        else:
            warnings.append((p.source, f"1X vector of {abs(p.vector_m) * 1e3:.3g} mm, beyond "
                             f"any rotor's orbit ({MAX_ORBIT_M * 1e3:g} mm): units or "
                             "calibration? left out of the eccentricity fit"))
    return keep


def baseline_point(rctx: Context) -> Any:
    """The forward and backward 1X vectors of one stator-free record (a record context),
    low-pass corrected: against the gear's shaft angle, or, when the gear gives none,
    against ``2 pi f t`` at the record's speed (the orbit's 1X or the nominal: the vectors'
    amplitudes hold, their phase is the record's own).

    Raises
    ------
    RubexpError
        When the record cannot be read, or has no speed at all.
    """
    from rubexp.analysis.phase import BaselinePoint, synchronous_vectors_corrected

    rec = rctx.raw_record
    speed = rctx.get("speed")
    z = rctx.get("rotor_orbit")
    rig = rctx.rig
    f1 = float(np.mean(speed.speed_hz))
    if speed.source == "gear":
        g = speed.gear
        angle = np.asarray(g.shaft_angle_rad)
        pulses, absolute = np.asarray(g.pulse_times_s), bool(g.absolute_phase)
    else:
        angle = 2 * np.pi * f1 * np.arange(len(z)) / rctx.get("record").sample_rate_hz
        pulses, absolute = np.zeros(0), False
    fwd, bwd = synchronous_vectors_corrected(z, angle, f1, rig.lowpass_hz,
                                             rig.effective_lowpass_order)
    return BaselinePoint(rec.source, f1, fwd, pulses, absolute, bwd, str(speed.source))

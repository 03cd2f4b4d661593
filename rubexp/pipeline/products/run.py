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
    vectors_m: tuple[complex, ...] = ()
    failures: tuple[tuple[str, str], ...] = ()
    warnings: tuple[tuple[str, str], ...] = ()


@product("eccentricity", "run")
def _eccentricity(ctx: Context) -> EccentricityResult:
    """Rotor eccentricity from stator-free baseline records (Jeffcott fit), else rig.toml."""
    from rubexp._validate import RubexpError
    from rubexp.analysis.eccentricity import fit_jeffcott_robust
    from rubexp.analysis.phase import align_baseline_vectors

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
        points = _physical(points, warnings)
        speeds, vecs, left_out = align_baseline_vectors(points, rig.gear_teeth)
        warnings.extend(left_out)
        if len(speeds) >= 4:
            try:
                fit, kept = fit_jeffcott_robust(np.asarray(speeds), np.asarray(vecs))
            except (RubexpError, ValueError, RuntimeError) as exc:
                warnings.append(("baseline", f"Jeffcott fit failed: {exc}"))
            else:
                sources = [p.source for p in points if p.source not in
                           {w[0] for w in left_out}]
                for i in np.flatnonzero(~kept):
                    warnings.append((sources[i] if i < len(sources) else "baseline",
                                     f"1X vector at {speeds[i]:.3g} Hz not explained by the "
                                     "other baselines' fit (beyond their scatter and the "
                                     "fit's uncertainty there): a wrong gain or phase "
                                     "reference? left out of the eccentricity fit"))
                limit = RIG_LIMITS["eccentricity_m"]
                if math.isfinite(fit.eccentricity_m) and fit.eccentricity_m <= limit.high:
                    warnings.extend(_against_rig(fit, rig.eccentricity_m))
                    return EccentricityResult(
                        float(fit.eccentricity_m), "baseline_fit", fit,
                        tuple(s for s, k in zip(speeds, kept, strict=True) if k),
                        tuple(v for v, k in zip(vecs, kept, strict=True) if k),
                        tuple(failures), tuple(warnings))
                warnings.append(("baseline", f"fitted eccentricity {fit.eccentricity_m:.3g} m "
                                 f"beyond any rotor's ({limit.why}, {limit.high:g} m): not "
                                 "used"))
        else:
            warnings.append(("baseline", f"only {len(speeds)} usable baseline records: "
                             "eccentricity not fitted"))
    src = "rig" if rig.eccentricity_m is not None else "none"
    return EccentricityResult(rig.eccentricity_m, src, None, failures=tuple(failures),
                              warnings=tuple(warnings))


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
    """The 1X vector of one stator-free record (a record context), low-pass corrected.

    Raises
    ------
    RubexpError
        When the record cannot be read, or its gear gives no shaft angle.
    """
    from rubexp._validate import RecordError
    from rubexp.analysis.phase import BaselinePoint, synchronous_vector_corrected

    rec = rctx.raw_record
    speed = rctx.get("speed")
    z = rctx.get("rotor_orbit")
    if speed.source != "gear":
        raise RecordError("gear unusable: no shaft angle for the 1X vector", source=rec.source,
                          field="channels/gear")
    g = speed.gear
    rig = rctx.rig
    f1 = float(np.mean(speed.speed_hz))
    v = synchronous_vector_corrected(z, np.asarray(g.shaft_angle_rad), f1, rig.lowpass_hz,
                                     rig.effective_lowpass_order)
    return BaselinePoint(rec.source, f1, v, np.asarray(g.pulse_times_s), bool(g.absolute_phase))

"""Run-level products: the eccentricity from the stator-free baseline records."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rubexp.pipeline.graph import Context, product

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
    from rubexp.analysis.eccentricity import fit_jeffcott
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
        speeds, vecs, left_out = align_baseline_vectors(points, rig.gear_teeth)
        warnings.extend(left_out)
        if len(speeds) >= 4:
            try:
                fit = fit_jeffcott(np.asarray(speeds), np.asarray(vecs))
                return EccentricityResult(float(fit.eccentricity_m), "baseline_fit", fit,
                                          tuple(speeds), tuple(vecs), tuple(failures),
                                          tuple(warnings))
            except (RubexpError, ValueError, RuntimeError) as exc:
                warnings.append(("baseline", f"Jeffcott fit failed: {exc}"))
        else:
            warnings.append(("baseline", f"only {len(speeds)} usable baseline records: "
                             "eccentricity not fitted"))
    src = "rig" if rig.eccentricity_m is not None else "none"
    return EccentricityResult(rig.eccentricity_m, src, None, failures=tuple(failures),
                              warnings=tuple(warnings))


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

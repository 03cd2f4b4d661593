"""The products of the ``forces`` output: contact forces from the stator model, the contact
mask they are averaged over, the stator's noise floor, and the run's friction coefficient.

Registered in the graph of :mod:`rubexp.pipeline.graph` with the other products (importing
:mod:`rubexp.pipeline.products` registers them all). The physics is in
:mod:`rubexp.analysis.forces`; here it is put on records and windows:

* ``stator_force`` (record): ``M_s a + C_s v + K_s z`` with the acquisition's low-pass undone;
* ``relative_orbit_unfiltered`` (record): the relative orbit with the same low-pass undone,
  so that force and contact direction share one time base and scale;
* ``contact_mask`` (window): the samples in contact, on the window slice the regime features
  use (edges trimmed); the one place the forces learn which samples touch;
* ``forces`` (window): the columns of :data:`rubexp.analysis.forces.FORCE_COLUMNS`;
* ``contact_hold`` (window): the normal force of the window's settled stretch against zero
  (:mod:`rubexp.analysis.contact_hold`: whether a full contact holds, or lifts off in gaps
  the radius does not resolve), for every window with a stator, whatever its contact state
  (the run's pass may judge the contact again);
* ``stator_noise_floor`` (window): the accelerometers' noise and the stator runout it
  gives (``stator_noise_floor_mm``, set from the run's noise by :func:`noise_run_level`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rubexp.pipeline.graph import Context, product
from rubexp.sensors import STANDARD_GRAVITY_M_S2

__all__ = ["ContactWindow", "friction_run_level", "noise_run_level"]


@dataclass(frozen=True, eq=False)
class ContactWindow:
    """The samples of a window the contact statistics use: ``lo:hi`` of the record, and per
    sample whether it is in contact (None without a stator)."""

    lo: int
    hi: int
    mask: np.ndarray | None


def _lowpass_sos(ctx: Context) -> Any:
    """The zero-phase digital low-pass ingestion ran on this record (None when it did not)."""
    rec = ctx["record"]
    if rec.lowpass_applied_hz is None:
        return None
    from rubexp.signal.filters import butterworth_sos

    return butterworth_sos(rec.sample_rate_hz, float(rec.lowpass_applied_hz),
                           int(rec.lowpass_applied_order or ctx.rig.effective_lowpass_order),
                           "lowpass")


def _unfiltered(ctx: Context, x: np.ndarray) -> np.ndarray:
    from rubexp.analysis.forces import undo_lowpass

    rec = ctx["record"]
    return undo_lowpass(x, rec.sample_rate_hz, ctx.rig.lowpass_hz,
                        ctx.rig.effective_lowpass_order, digital_sos=_lowpass_sos(ctx))


@product("stator_force", "record", needs=("record", "stator_acc", "stator_orbit"))
def _stator_force(ctx: Context) -> np.ndarray | None:
    """Force the rotor puts on the stator (N, spin frame), the low-pass undone."""
    from rubexp.analysis.forces import stator_force

    acc, z = ctx["stator_acc"], ctx["stator_orbit"]
    if acc is None or z is None:
        return None
    return _unfiltered(ctx, stator_force(acc, z, ctx["record"].sample_rate_hz, ctx.rig))


@product("relative_orbit_unfiltered", "record", needs=("record", "relative_orbit"))
def _relative_orbit_unfiltered(ctx: Context) -> np.ndarray | None:
    """The relative orbit with the acquisition's low-pass undone (m, spin frame)."""
    z = ctx["relative_orbit"]
    return None if z is None else _unfiltered(ctx, z)


@product("contact_mask", "window", needs=("relative_orbit", "stretch", "contact"))
def _contact_mask(ctx: Context) -> ContactWindow:
    """Samples in contact: the regime's contact judgement (``contact`` product) over the
    window's settled stretch, the one place the forces learn which samples touch."""
    stretch = ctx["stretch"]
    wc = ctx["contact"]
    if ctx["relative_orbit"] is None or wc is None:
        i0, i1 = ctx.bounds
        return ContactWindow(i0, i1, None)
    mask = np.asarray(wc.state.mask, dtype=bool)
    if wc.state.state == "full":  # in contact throughout: the samples below the threshold are
        mask = np.ones_like(mask)  # the measurement's dips, not separations
    return ContactWindow(stretch.i0, stretch.i1, mask)


@product("forces", "window",
         needs=("record", "speed", "stator_force", "relative_orbit_unfiltered", "contact_mask",
                "contact"))
def _forces(ctx: Context) -> dict[str, Any]:
    """Normal force, friction ratio and the contact's slip over the window's contact."""
    from rubexp.analysis.forces import FORCE_COLUMNS, contact_forces, window_force_columns

    cw = ctx["contact_mask"]
    force, zr = ctx["stator_force"], ctx["relative_orbit_unfiltered"]
    if cw.mask is None or force is None or zr is None:
        return {c: math.nan for c in FORCE_COLUMNS}
    lo, hi = cw.lo, cw.hi
    f, z = force[lo:hi], zr[lo:hi]
    speed = ctx["speed"].speed_hz[lo:hi]
    rig = ctx.rig
    cf = contact_forces(f - f.mean(), z - z.mean(), speed, ctx["record"].sample_rate_hz,
                        rig.contact_radius_m, cw.mask, rig.lowpass_hz)
    wc = ctx["contact"]
    return window_force_columns(cf, float(np.mean(speed)), rig,
                                full_contact=None if wc is None else wc.state.state == "full")


@product("contact_hold", "window",
         needs=("record", "stator_force", "relative_orbit_unfiltered", "stretch",
                "stator_parts"))
def _contact_hold(ctx: Context) -> dict[str, float]:
    """The normal force against zero over the window's settled stretch."""
    from rubexp.analysis.contact_hold import ContactHold, contact_hold

    force, zr, parts = ctx["stator_force"], ctx["relative_orbit_unfiltered"], ctx["stator_parts"]
    if force is None or zr is None or parts is None:
        return ContactHold.unknown().columns()
    stretch = ctx["stretch"]
    lo, hi = stretch.i0, stretch.i1
    return contact_hold(force[lo:hi], zr[lo:hi], ctx["record"].sample_rate_hz,
                        ctx.rig.lowpass_hz, parts.residual_highpass_hz).columns()


@product("stator_noise_floor", "window", needs=("record", "stator_acc", "speed", "windows",
                                                "stretch", "stator_parts"))
def _stator_noise_floor(ctx: Context) -> dict[str, Any]:
    """The window's acceleration noise density, the integration high-pass of
    ``stator_orbit`` over the stator runout's samples, and the noise floor of its runout.

    ``stator_noise_floor_mm``: the runout that accelerometer noise alone stays below in 95 %
    of windows like this one (:func:`rubexp.analysis.noise_floor.noise_runout_bound_m`);
    ``stator_noise_floor_factor`` is that over the expected noise runout
    (:func:`~rubexp.analysis.noise_floor.noise_floor_m`), a property of the window's length and
    high-pass alone. The floor is first from the window's own noise density; the run
    replaces it with the run's (:func:`noise_run_level`).
    """
    from rubexp.analysis.noise_floor import (
        acc_noise_density,
        noise_floor_m,
        noise_runout_bound_m,
        settled_bound_m,
    )

    acc = ctx["stator_acc"]
    if acc is None:
        return {"stator_acc_noise_density": math.nan, "stator_highpass_hz": math.nan,
                "stator_noise_floor_factor": math.nan, "stator_noise_floor_mm": math.nan}
    stretch = ctx["stretch"]
    lo, hi = stretch.i0, stretch.i1
    speed = ctx["speed"].speed_hz
    fs = ctx["record"].sample_rate_hz
    # the high-pass of stator_orbit's residual path: the record's own for a steady record,
    # the window's lowest speed for a ramp (integrated block by block)
    ramp = ctx["windows"].ramp
    hp = ctx["stator_parts"].residual_highpass_hz
    if ramp:
        from rubexp.pipeline.products.stator import highpasses

        hp = highpasses(speed[lo:hi], ctx.settings, acc.shape[0] / fs)[1]
    lp = ctx.rig.lowpass_hz
    density = acc_noise_density(acc[lo:hi], fs, hp, lp)
    if stretch.settled and not ramp:  # the common case: from the shared grid
        bound = settled_bound_m((hi - lo) / fs, hp, lp)
    else:
        n, window = (hi - lo, (0, hi - lo)) if ramp else (acc.shape[0], (lo, hi))
        bound = noise_runout_bound_m(n, fs, window, hp, lp)
    factor = bound / noise_floor_m(1.0, hp, lp)
    return {"stator_acc_noise_density": density, "stator_highpass_hz": hp,
            "stator_noise_floor_factor": factor,
            "stator_noise_floor_mm": factor * noise_floor_m(density, hp, lp) * 1e3}


def noise_run_level(rows: list[dict[str, Any]], lowpass_hz: float) -> dict[str, Any] | None:
    """The run's accelerometer noise (``run.json["stator_noise"]``); sets every row's
    ``stator_noise_floor_mm`` from it (in place), since a window with broadband motion
    cannot tell its own noise. None when no row has a stator."""
    from rubexp.analysis.noise_floor import noise_floor_m, run_noise_density

    density = run_noise_density([r.get("stator_acc_noise_density", math.nan) for r in rows])
    if not math.isfinite(density):
        return None
    for r in rows:
        hp, k = r.get("stator_highpass_hz", math.nan), r.get("stator_noise_floor_factor",
                                                             math.nan)
        if hp is not None and k is not None and math.isfinite(hp) and math.isfinite(k):
            r["stator_noise_floor_mm"] = k * noise_floor_m(density, hp, lowpass_hz) * 1e3
    return {"acc_noise_density_m2_s4_hz": density,
            # rms per axis over the band: the complex density covers x and y, two-sided
            "acc_noise_rms_g": math.sqrt(density * lowpass_hz) / STANDARD_GRAVITY_M_S2,
            "method": "lower decile of the windows' periodogram medians; floor: the runout "
                      "noise alone stays below in 95 % of windows",
            "confidence": 0.95}


def _kinetic_std(row: Mapping[str, Any]) -> float:
    v = row.get("kinetic_friction_ratio_std")
    if isinstance(v, (int, float)) and math.isfinite(v):
        return float(v)
    return float(row.get("friction_ratio_std", math.nan))


def friction_run_level(rows: Sequence[Mapping[str, Any]], rig: Any,
                       eccentricity: Mapping[str, Any] | None = None
                       ) -> tuple[dict[str, Any], list[tuple[str, str]]]:
    """``run.json["friction_coefficient"]`` from the rows of a run, and the warnings for it.

    The sliding windows (regimes :data:`rubexp.analysis.friction.SLIDING_REGIMES`) give their
    ``kinetic_friction_ratio`` and its ``kinetic_friction_ratio_std`` (``friction_ratio_std``
    in results made before that column); the baseline fit's slow-roll runout over C is the common
    systematic part (``systematic_std`` None without a fit: the interval then leaves the
    probes' runout out, and no warning is given); a warning when ``rig.toml`` has a
    coefficient outside the estimate's whole interval.
    """
    from rubexp.analysis.friction import SLIDING_REGIMES, friction_coefficient

    use = [r for r in rows if r.get("regime") in SLIDING_REGIMES]
    slow_roll = (eccentricity or {}).get("slow_roll_mm")
    known = isinstance(slow_roll, (int, float)) and math.isfinite(slow_roll)
    runout = float(slow_roll) * 1e-3 / rig.clearance_m if isinstance(
        slow_roll, (int, float)) and known else 0.0
    est = friction_coefficient([r.get("kinetic_friction_ratio", math.nan) for r in use],
                               [_kinetic_std(r) for r in use],
                               systematic_std=runout, rig_value=rig.friction_coefficient)
    out = est.to_dict()
    if not known:  # no baseline fit: the probes' runout is not in the interval
        out["systematic_std"] = None
    warnings: list[tuple[str, str]] = []
    rv = est.rig_value
    if known and rv is not None and est.low is not None and est.high is not None \
            and not est.low <= rv <= est.high:
        warnings.append(("friction_coefficient",
                         f"measured {est.estimate:.3g} [{est.low:.3g}, {est.high:.3g}] from "
                         f"{est.n_windows} sliding windows, rig.toml says {rv:g}"))
    return out, warnings

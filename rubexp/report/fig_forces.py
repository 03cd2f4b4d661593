"""Measured contact forces against rotor speed: normal force and friction ratio, over theory.

Measured (``rubexp.analysis.forces``, the force the rotor puts on the stator from the stator
model): the mean normal force over each window's contact with the 5-95 % range it beats over
(eccentricity), and the friction ratio ``|mean T| / mean N``; for sliding windows the kinetic
ratio on their sliding samples. Theory: ``N`` of steady full rub (Eq. 4-7) at the rolling whirl
where rolling can exist, at the friction-limited slipping whirl (with the rig's friction
coefficient, else the run's measured one, as the legend says) and at the paper's ``-w_rs+``
where slipping can exist, at each slipping window's measured whirl (N, and the ``T / N`` that
whirl needs: a whirl slower than the friction-limited one is one that gets less friction on
average than ``mu``), the beat band that eccentricity opens around rolling (Eq. 11-12), the
stable forward synchronous full rub (the paper's Sec. 5, with the friction coefficient); the
``T / N`` rolling needs (Eq. 4-7), the rig's friction coefficient and the run's measured one
with its interval.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from rubexp.report.fig_common import (
    FigureData,
    clear_top,
    finish_axes,
    new_figure,
    plot_theory_line,
    report_style,
    theory_line_style,
)
from rubexp.report.fig_slipping import (
    MEASURED_WHIRL_MARK,
    PAPER_SLIPPING_STYLE,
    friction_for_theory,
    slipping_at_measured_whirl,
    slipping_friction_label,
)
from rubexp.report.fig_whirl import measured_points, scatter_by_regime, speed_grid_hz
from rubexp.rig import Rig

__all__ = ["plot_forces", "force_theory_lines"]

NEEDS: tuple[str, ...] = ("speed", "regime", "forces")


def force_theory_lines(rig: Rig, speed_hz: np.ndarray, *, eccentricity_m: float | None = None,
                       friction_coefficient: float | None = None) -> dict[str, np.ndarray]:
    """Theory forces over a speed grid, each an (n, 2) array of (speed Hz, value).

    Returns
    -------
    dict
        ``normal_rolling``, ``normal_slipping`` (``-w_rs+``), ``normal_slipping_friction``
        (the friction-limited whirl, with a coefficient), ``normal_band_min`` /
        ``normal_band_max`` (rolling with eccentricity, when known), ``normal_forward_a`` /
        ``normal_forward_b`` (the stable solutions of forward synchronous full rub,
        :func:`rubexp.theory.synchronous_full_rub`, with a coefficient and an eccentricity),
        all N; and
        ``ratio_rolling``, the ``|T / N|`` steady rolling needs. NaN where a line does not
        apply.
    """
    from rubexp import theory
    from rubexp.report.fig_whirl import whirl_theory_lines

    speed = np.asarray(speed_hz, dtype=float)
    whirls = whirl_theory_lines(rig, speed, friction_coefficient)
    out: dict[str, np.ndarray] = {}
    for key, name in (("backward_rolling", "normal_rolling"),
                      ("backward_slipping", "normal_slipping"),
                      ("backward_slipping_friction", "normal_slipping_friction")):
        if key not in whirls:
            continue
        w = whirls[key][:, 1]
        if key == "backward_slipping":  # the run-up's and the coast-down's slipping
            down = whirls["backward_slipping_down"][:, 1]
            w = np.where(np.isfinite(w), w, down)
        ok = np.isfinite(w)
        fr = theory.full_rub(rig, np.where(ok, w, 0.0))
        out[name] = np.column_stack([speed, np.where(ok, fr.normal_force_n, np.nan)])
        if key == "backward_rolling":
            out["ratio_rolling"] = np.column_stack(
                [speed, np.where(ok, np.abs(fr.friction_ratio), np.nan)])
    e = eccentricity_m if eccentricity_m is not None else rig.eccentricity_m
    mu = friction_coefficient if friction_coefficient is not None else rig.friction_coefficient
    if e is not None and mu is not None:
        # forward synchronous full rub (Sec. 5), its stable solutions, on a coarser grid
        # (each solution is linearised)
        coarse = np.linspace(speed[0], speed[-1], 211)[1:]
        sync = theory.synchronous_full_rub(rig, coarse, mu, eccentricity_m=e)
        for k, tag in enumerate("ab"):
            n_k = np.where(sync.stable[:, k], sync.normal_force_n[:, k], np.nan)
            if np.isfinite(n_k).any():
                out[f"normal_forward_{tag}"] = np.column_stack([coarse, n_k])
    roll_ok = np.isfinite(whirls["backward_rolling"][:, 1]) & (speed > 0)
    if e is not None and roll_ok.any():
        lo = np.full(speed.shape, np.nan)
        hi = np.full(speed.shape, np.nan)
        b_lo, b_hi = theory.normal_force_band(rig, speed[roll_ok], eccentricity_m=e)
        lo[roll_ok], hi[roll_ok] = np.asarray(b_lo), np.asarray(b_hi)
        out["normal_band_min"] = np.column_stack([speed, lo])
        out["normal_band_max"] = np.column_stack([speed, hi])
    return out


def plot_forces(results: pd.DataFrame, rig: Rig, *, eccentricity_m: float | None = None,
                friction: Mapping[str, Any] | None = None) -> FigureData:
    """Normal force (top) and friction ratio (bottom) against rotor speed, over theory.

    Parameters
    ----------
    results : DataFrame
        Results with the forces columns (``normal_force_n``, ``friction_ratio``, ...).
    rig : Rig
    eccentricity_m : float, optional
        The run's eccentricity (for the beat band); defaults to the rig's.
    friction : mapping, optional
        ``run.json["friction_coefficient"]``: the run's estimate and interval.

    Returns
    -------
    FigureData
        ``measured``: ``speed_hz``, ``normal_force_n``, ``regime``, ``direction``,
        ``normal_force_p5_n``, ``normal_force_p95_n`` (of the windows in contact),
        ``ratio_speed_hz``, ``friction_ratio``, ``kinetic_speed_hz``,
        ``kinetic_friction_ratio``; ``theory``: :func:`force_theory_lines` and, when known,
        ``mu_rig``, ``mu_run``, ``mu_run_low``, ``mu_run_high`` (horizontal lines).
    """
    with report_style():
        return _draw(results, rig, eccentricity_m, friction)


def _draw(results: pd.DataFrame, rig: Rig, e: float | None,
          friction: Mapping[str, Any] | None) -> FigureData:
    fig, axes = new_figure(2, 1, width_in=9.0, height_in=7.0, sharex=True)
    ax_n, ax_m = axes[0, 0], axes[1, 0]
    speed = speed_grid_hz(results)
    est = (friction or {}).get("estimate")
    mu_line, mu_source = friction_for_theory(rig, est)
    lines = force_theory_lines(rig, speed, eccentricity_m=e, friction_coefficient=mu_line)
    marks = slipping_at_measured_whirl(results, rig, e)
    notes: list[str] = []
    measured: dict[str, np.ndarray] = {}
    if "normal_band_min" in lines and np.isfinite(lines["normal_band_min"][:, 1]).any():
        ax_n.fill_between(speed, lines["normal_band_min"][:, 1],
                          lines["normal_band_max"][:, 1], facecolor="0.85", edgecolor="0.5",
                          hatch="//", linewidth=0.3, gid="theory:normal_band", zorder=1,
                          label="theory: rolling with eccentricity, N over the beat "
                                "(Eq. 11-12)")
    labels = {"normal_rolling": "theory: N, backward rolling (Eq. 4-7)",
              "normal_slipping_friction": slipping_friction_label(rig, mu_line, mu_source,
                                                                  "N, ", eq="Eq. 4-7"),
              "normal_slipping": "paper: N, slipping locked at $-\\omega_{rs}^+$ (Eq. 4-7)"}
    for i, key in enumerate(labels):
        if key in lines:
            style = PAPER_SLIPPING_STYLE if key == "normal_slipping" else theory_line_style(i)
            plot_theory_line(ax_n, speed, lines[key][:, 1], label=labels[key],
                             gid=f"theory:{key}", **style)
    if len(marks["normal_at_measured_whirl"]):
        xy = marks["normal_at_measured_whirl"]
        ax_n.plot(xy[:, 0], xy[:, 1], label="theory: N at each slipping window's measured "
                  "whirl (Eq. 4-7)", gid="theory:normal_at_measured_whirl",
                  **MEASURED_WHIRL_MARK)
    for key in ("normal_forward_a", "normal_forward_b"):
        if key in lines:
            plot_theory_line(ax_n, lines[key][:, 0], lines[key][:, 1],
                             label="theory: N, forward synchronous full rub (stable, Sec. 5)",
                             gid=f"theory:{key}", **theory_line_style(3))
    pts = measured_points(results, "normal_force_n")
    touch = pts["normal_force_n"].to_numpy() > 0
    for c in ("normal_force_p5_n", "normal_force_p95_n"):
        pts[c] = _column_like(results, "normal_force_n", c)
    if touch.any():
        sel = pts[touch]
        ax_n.vlines(sel["speed_hz"], sel["normal_force_p5_n"], sel["normal_force_p95_n"],
                    color="0.55", linewidth=1.0, gid="measured:normal_force_beat", zorder=2.5,
                    label="measured: 5-95 % of N over the window (the beat)")
    scatter_by_regime(ax_n, pts, "normal_force_n")
    top_n = float(np.nanmax(np.concatenate([[1.0], pts["normal_force_n"].to_numpy(),
                                            pts["normal_force_p95_n"].to_numpy(),
                                            marks["normal_at_measured_whirl"][:, 1]])))
    ax_n.set_ylim(0.0, clear_top(top_n, [lines[k] for k in lines if k.startswith("normal")]))
    measured.update({k: pts[c].to_numpy() for k, c in (
        ("speed_hz", "speed_hz"), ("normal_force_n", "normal_force_n"), ("regime", "regime"),
        ("direction", "direction"))})
    measured["normal_force_p5_n"] = pts.loc[touch, "normal_force_p5_n"].to_numpy()
    measured["normal_force_p95_n"] = pts.loc[touch, "normal_force_p95_n"].to_numpy()
    # --- friction
    theory = dict(lines)
    plot_theory_line(ax_m, speed, lines["ratio_rolling"][:, 1],
                     label="theory: |T/N| steady rolling needs (Eq. 4-7)",
                     gid="theory:ratio_rolling", **theory_line_style(0))
    xy = marks["ratio_at_measured_whirl"]
    if len(xy):
        ax_m.plot(xy[:, 0], xy[:, 1], label="theory: T/N each slipping window's measured "
                  "whirl needs (Eq. 4-7)", gid="theory:ratio_at_measured_whirl",
                  **MEASURED_WHIRL_MARK)
    theory.update({k: marks[k] for k in ("normal_at_measured_whirl",
                                         "ratio_at_measured_whirl")})
    if est is not None and friction is not None and friction.get("low") is not None:
        lo, hi = float(friction["low"]), float(friction["high"])
        ax_m.axhspan(lo, hi, facecolor="0.88", edgecolor="0.5", hatch="..", linewidth=0.3,
                     gid="theory:mu_run_band", zorder=0.8,
                     label=f"measured $\\mu$ = {est:.3g} [{lo:.3g}, {hi:.3g}], 95 %, "
                           f"{friction.get('n_windows')} sliding windows")
        theory["mu_run_low"] = np.array([[0.0, lo], [speed[-1], lo]])
        theory["mu_run_high"] = np.array([[0.0, hi], [speed[-1], hi]])
    if est is not None:
        ax_m.axhline(est, color="black", linewidth=1.0, linestyle=(0, (6, 2)),
                     gid="theory:mu_run",
                     label=None if friction is not None and friction.get("low") is not None
                     else f"measured $\\mu$ = {est:.3g} (one window: no interval)")
        theory["mu_run"] = np.array([[0.0, est], [speed[-1], est]])
    else:
        notes.append("no sliding window, no measured friction coefficient")
    if rig.friction_coefficient is not None:
        mu = rig.friction_coefficient
        ax_m.axhline(mu, color="#D55E00", linewidth=1.3, linestyle="-.", gid="theory:mu_rig",
                     label=f"$\\mu$ = {mu:g} (rig.toml)")
        theory["mu_rig"] = np.array([[0.0, mu], [speed[-1], mu]])
    pts_m = measured_points(results, "friction_ratio")
    scatter_by_regime(ax_m, pts_m, "friction_ratio")
    measured["ratio_speed_hz"] = pts_m["speed_hz"].to_numpy()
    measured["friction_ratio"] = pts_m["friction_ratio"].to_numpy()
    kin = measured_points(results, "kinetic_friction_ratio") if \
        "kinetic_friction_ratio" in results.columns else pd.DataFrame(
            {"speed_hz": [], "kinetic_friction_ratio": []}, dtype=float)
    if len(kin):
        ax_m.plot(kin["speed_hz"], kin["kinetic_friction_ratio"], linestyle="none",
                  marker="*", markersize=9, color="black", fillstyle="none",
                  markeredgewidth=0.8, gid="measured:kinetic", zorder=4,
                  label="measured: kinetic T/N on the sliding samples")
    measured["kinetic_speed_hz"] = kin["speed_hz"].to_numpy()
    measured["kinetic_friction_ratio"] = kin["kinetic_friction_ratio"].to_numpy()
    vals = [pts_m["friction_ratio"].to_numpy(), kin["kinetic_friction_ratio"].to_numpy(),
            marks["ratio_at_measured_whirl"][:, 1],
            [v for v in (est, rig.friction_coefficient, (friction or {}).get("high"))
             if v is not None]]
    top_m = float(np.nanmax(np.concatenate([np.asarray(v, dtype=float) for v in vals]
                                           + [[0.05]])))
    ax_m.set_ylim(0.0, clear_top(top_m, [lines["ratio_rolling"]]))
    ax_m.set_xlim(0.0, speed[-1])
    finish_axes(ax_n, xlabel="", ylabel="normal force on the stator N (N)",
                title="Contact forces against rotor speed", rig_name=rig.name,
                legend_loc="outside")
    finish_axes(ax_m, xlabel="rotor speed $\\Omega$ (Hz)",
                ylabel="friction ratio |T| / N (window means)", legend_loc="outside")
    return FigureData("forces", fig, measured, theory, tuple(notes))


def _column_like(results: pd.DataFrame, y_column: str, column: str) -> np.ndarray:
    """``column`` over the rows :func:`measured_points` keeps for ``y_column``."""
    sp = pd.to_numeric(results["speed_hz"], errors="coerce")
    y = pd.to_numeric(results[y_column], errors="coerce")
    keep = (np.isfinite(sp) & np.isfinite(y)).to_numpy()
    if column not in results.columns:
        return np.full(int(keep.sum()), np.nan)
    return pd.to_numeric(results[column], errors="coerce").to_numpy(dtype=float)[keep]

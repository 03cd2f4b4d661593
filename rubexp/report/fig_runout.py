"""Runout against rotor speed (the paper's Figs. 11 and 13): rotor and stator, over theory.

Theory: Eq. 7 at the rolling whirl ``-a Omega / C`` where rolling can exist and at ``-w_rs+``
where slipping can exist; the beat band that the eccentricity opens around rolling (Eq. 11-12,
swept over the unbalance phase); the free (stator-free) Jeffcott response; the clearance.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from rubexp.report.fig_common import (
    FigureData,
    finish_axes,
    new_figure,
    report_style,
    theory_line_style,
)
from rubexp.report.fig_whirl import measured_points, scatter_by_regime, speed_grid_hz
from rubexp.rig import Rig

__all__ = ["plot_runout", "runout_theory_lines"]

NEEDS: tuple[str, ...] = ("speed", "runout", "regime", "eccentricity")
_MM = 1e3


def runout_theory_lines(rig: Rig, speed_hz: np.ndarray, eccentricity_m: float | None = None
                        ) -> tuple[dict[str, np.ndarray], tuple[str, ...]]:
    """Theory runouts over a speed grid, each an (n, 2) array of (speed Hz, runout mm).

    Returns
    -------
    lines : dict
        ``rotor_rolling``, ``stator_rolling`` (Eq. 7 at ``-a Omega / C``),
        ``rotor_slipping``, ``stator_slipping`` (Eq. 7 at ``-w_rs+``), and when an
        eccentricity is known ``rotor_band_min``, ``rotor_band_max`` (beat band around
        rolling) and ``rotor_free`` (``|z|`` of the Jeffcott response); NaN outside the
        speeds where each applies.
    notes : tuple of str
        What was left out and why.
    """
    from rubexp import theory

    speed = np.asarray(speed_hz, dtype=float)
    up = theory.regimes_at(rig, speed, direction="up")
    down = theory.regimes_at(rig, speed, direction="down")
    rolling_ok = np.asarray(up["backward_rolling"]) | np.asarray(down["backward_rolling"])
    slip_ok = np.asarray(up["backward_slipping"]) | np.asarray(down["backward_slipping"])
    w_roll = np.asarray(theory.rolling_whirl_hz(rig, speed))
    roll = theory.full_rub(rig, w_roll)
    w_rs_plus, _ = theory.crossing_frequencies(rig)
    slip = theory.full_rub(rig, np.full(speed.shape, -w_rs_plus))

    def line(y_m: np.ndarray, mask: np.ndarray) -> np.ndarray:
        return np.column_stack([speed, np.where(mask, np.asarray(y_m) * _MM, np.nan)])

    lines = {
        "rotor_rolling": line(roll.rotor_runout_m, rolling_ok),
        "stator_rolling": line(roll.stator_runout_m, rolling_ok),
        "rotor_slipping": line(slip.rotor_runout_m, slip_ok),
        "stator_slipping": line(slip.stator_runout_m, slip_ok),
    }
    notes: list[str] = []
    e = eccentricity_m if eccentricity_m is not None else rig.eccentricity_m
    if e is None:
        notes.append("no eccentricity known (no baseline fit, none in rig.toml): "
                     "no eccentricity band and no free response")
        return lines, tuple(notes)
    sel = rolling_ok & (speed > 0)
    lo = np.full(speed.shape, np.nan)
    hi = np.full(speed.shape, np.nan)
    if sel.any():
        b_lo, b_hi = theory.runout_band(rig, speed[sel], eccentricity_m=e)
        lo[sel], hi[sel] = np.asarray(b_lo), np.asarray(b_hi)
    lines["rotor_band_min"] = np.column_stack([speed, lo * _MM])
    lines["rotor_band_max"] = np.column_stack([speed, hi * _MM])
    free = np.abs(theory.jeffcott_response(rig, speed, eccentricity_m=e))
    lines["rotor_free"] = np.column_stack([speed, free * _MM])
    return lines, tuple(notes)


def plot_runout(results: pd.DataFrame, rig: Rig, ax: Any = None, *,
                eccentricity_m: float | None = None) -> FigureData:
    """Rotor (top) and stator (bottom) runout against rotor speed, measured over theory.

    Parameters
    ----------
    results : DataFrame
        Results table (``speed_hz``, ``rotor_runout_mm``, ``stator_runout_mm``, ``regime``).
    rig : Rig
    ax : sequence of two matplotlib Axes, optional
        (rotor axes, stator axes) to draw into.
    eccentricity_m : float, optional
        The run's eccentricity (baseline fit); defaults to the rig's.

    Returns
    -------
    FigureData
        ``measured``: ``speed_hz``, ``rotor_runout_mm``, ``stator_runout_mm``, ``regime``,
        ``direction``; ``theory``: the lines of :func:`runout_theory_lines` (mm).
    """
    with report_style():
        return _draw_runout(results, rig, ax, eccentricity_m)


def _draw_runout(results: pd.DataFrame, rig: Rig, ax: Any, eccentricity_m: float | None
                 ) -> FigureData:
    if ax is None:
        fig, axes = new_figure(2, 1, width_in=9.0, height_in=6.5, sharex=True)
        ax_r, ax_s = axes[0, 0], axes[1, 0]
    else:
        ax_r, ax_s = ax
        fig = ax_r.figure
    speed = speed_grid_hz(results)
    lines, notes = runout_theory_lines(rig, speed, eccentricity_m)
    c_mm = rig.clearance_m * _MM
    if "rotor_band_min" in lines:
        ax_r.fill_between(speed, lines["rotor_band_min"][:, 1], lines["rotor_band_max"][:, 1],
                          facecolor="0.85", edgecolor="0.5", hatch="//", linewidth=0.3,
                          label="theory: rolling with eccentricity (beat band)",
                          gid="theory:rotor_band", zorder=1)
        ax_r.plot(speed, lines["rotor_free"][:, 1], label="theory: free rotor (Jeffcott)",
                  gid="theory:rotor_free", **theory_line_style(2))
    for a, who in ((ax_r, "rotor"), (ax_s, "stator")):
        a.plot(speed, lines[f"{who}_rolling"][:, 1], label="theory: backward rolling (Eq. 7)",
               gid=f"theory:{who}_rolling", **theory_line_style(0))
        a.plot(speed, lines[f"{who}_slipping"][:, 1],
               label="theory: slipping at $-\\omega_{rs}^+$ (Eq. 7)",
               gid=f"theory:{who}_slipping", **theory_line_style(1))
    ax_r.axhline(c_mm, color="black", linewidth=0.8, linestyle=(0, (1, 2)),
                 label=f"clearance C = {c_mm:.3g} mm", gid="theory:clearance")
    pts_r = measured_points(results, "rotor_runout_mm")
    pts_s = measured_points(results, "stator_runout_mm")
    scatter_by_regime(ax_r, pts_r, "rotor_runout_mm")
    scatter_by_regime(ax_s, pts_s, "stator_runout_mm")
    top_r = np.nanmax(np.concatenate([[1.6 * c_mm], pts_r["rotor_runout_mm"].to_numpy()]))
    ax_r.set_ylim(0.0, 1.15 * top_r)
    top_s = np.nanmax(np.concatenate([[0.1 * c_mm], pts_s["stator_runout_mm"].to_numpy(),
                                      lines["stator_rolling"][:, 1][np.isfinite(
                                          lines["stator_rolling"][:, 1])]]))
    ax_s.set_ylim(0.0, 1.15 * top_s)
    ax_s.set_xlim(0.0, speed[-1])
    finish_axes(ax_r, xlabel="", ylabel="rotor runout, 0-peak (mm)",
                title="Runout against rotor speed", rig_name=rig.name,
                legend_loc="outside")
    finish_axes(ax_s, xlabel="rotor speed $\\Omega$ (Hz)", ylabel="stator runout, 0-peak (mm)",
                legend_loc="outside")
    measured = {
        "speed_hz": pts_r["speed_hz"].to_numpy(),
        "rotor_runout_mm": pts_r["rotor_runout_mm"].to_numpy(),
        "regime": pts_r["regime"].to_numpy(), "direction": pts_r["direction"].to_numpy(),
        "stator_speed_hz": pts_s["speed_hz"].to_numpy(),
        "stator_runout_mm": pts_s["stator_runout_mm"].to_numpy(),
    }
    return FigureData("runout", fig, measured, lines, notes)

"""Whirl frequency against rotor speed (the paper's Figs. 10 and 12), measured over theory.

Measured windows are marked by regime (marker shape) and sweep direction (run-up filled,
coast-down open). The theory lines: backward rolling ``-a Omega / C`` where rolling can exist,
backward slipping at ``-w_rs+`` up to ``Omega_slip``, the 1X line, and hatched bands where each
regime can exist on the run-up.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from rubexp.analysis.transitions import sweep_directions
from rubexp.record import REGIMES
from rubexp.report.fig_common import (
    DIRECTION_FILL,
    REGIME_LABELS,
    REGIME_MARKERS,
    FigureData,
    finish_axes,
    new_figure,
    report_style,
    shade_bands,
    theory_line_style,
)
from rubexp.rig import Rig

__all__ = ["plot_whirl", "whirl_theory_lines", "speed_grid_hz", "measured_points"]

#: Outputs of the processing this figure needs.
NEEDS: tuple[str, ...] = ("speed", "whirl", "regime")


def speed_grid_hz(results: pd.DataFrame | None, *, n: int = 801, minimum_hz: float = 1.0
                  ) -> np.ndarray:
    """Rotor-speed grid for theory lines: 0 to 5 % above the fastest measured window."""
    top = minimum_hz
    if results is not None and "speed_hz" in results.columns and len(results):
        s = pd.to_numeric(results["speed_hz"], errors="coerce").to_numpy(dtype=float)
        s = s[np.isfinite(s)]
        if s.size:
            top = max(top, 1.05 * float(s.max()))
    return np.linspace(0.0, top, n)


def _masked(x: np.ndarray, y: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(x, y) pairs with y = NaN outside ``mask`` (a line with gaps), shape (n, 2)."""
    yy = np.where(mask, y, np.nan)
    return np.column_stack([x, yy])


def whirl_theory_lines(rig: Rig, speed_hz: np.ndarray) -> dict[str, np.ndarray]:
    """The theory's whirl lines over a speed grid, each an (n, 2) array of (speed, whirl) Hz.

    Returns
    -------
    dict
        ``"backward_rolling"`` (``-a Omega / C`` where rolling can exist on run-up or
        coast-down), ``"backward_slipping"`` (``-w_rs+`` where slipping can exist on the
        run-up, up to ``Omega_slip`` when the rig's eccentricity is known, per
        :func:`rubexp.theory.regimes_at`), ``"backward_slipping_down"`` (``-w_rs+`` where
        slipping can exist only on the coast-down, below the end of rolling), ``"1x"``
        (whirl = rotor speed); NaN where a line does not apply.
    """
    from rubexp import theory

    speed = np.asarray(speed_hz, dtype=float)
    up = theory.regimes_at(rig, speed, direction="up")
    down = theory.regimes_at(rig, speed, direction="down")
    rolling_ok = np.asarray(up["backward_rolling"]) | np.asarray(down["backward_rolling"])
    w_rs_plus, _ = theory.crossing_frequencies(rig)
    slip_up = np.asarray(up["backward_slipping"])
    slip_down = np.asarray(down["backward_slipping"]) & ~slip_up
    return {
        "backward_rolling": _masked(speed, np.asarray(theory.rolling_whirl_hz(rig, speed)),
                                    rolling_ok),
        "backward_slipping": _masked(speed, np.full(speed.shape, -w_rs_plus), slip_up),
        "backward_slipping_down": _masked(speed, np.full(speed.shape, -w_rs_plus), slip_down),
        "1x": np.column_stack([speed, speed]),
    }


def measured_points(results: pd.DataFrame, y_column: str) -> pd.DataFrame:
    """Rows with a finite speed and ``y_column``: speed, y, regime and sweep direction."""
    df = pd.DataFrame({
        "speed_hz": pd.to_numeric(results["speed_hz"], errors="coerce"),
        y_column: pd.to_numeric(results[y_column], errors="coerce"),
        "regime": results["regime"].fillna("").astype(str) if "regime" in results else "",
        "direction": sweep_directions(results) if "regime" in results else "",
    })
    keep = np.isfinite(df["speed_hz"]) & np.isfinite(df[y_column])
    return df[keep.to_numpy()].reset_index(drop=True)


def scatter_by_regime(ax: Any, pts: pd.DataFrame, y_column: str, *, scale: float = 1.0,
                      series: str = "") -> None:
    """Measured points: one marker per regime, run-up filled, coast-down open."""
    for reg in [*REGIMES, ""]:
        for direction in ("up", "down", ""):
            sel = pts[(pts["regime"] == reg) & (pts["direction"] == direction)]
            if sel.empty:
                continue
            name = REGIME_LABELS.get(reg, "unclassified")
            dlabel = {"up": ", run-up", "down": ", coast-down", "": ""}[direction]
            ax.plot(sel["speed_hz"].to_numpy(), sel[y_column].to_numpy() * scale,
                    linestyle="none", marker=REGIME_MARKERS.get(reg, "."), markersize=5,
                    fillstyle=DIRECTION_FILL[direction], color="black", markeredgewidth=0.8,
                    label=f"{series}{name}{dlabel}", gid=f"measured:{series}{reg}:{direction}",
                    zorder=3)


def plot_whirl(results: pd.DataFrame, rig: Rig, ax: Any = None) -> FigureData:
    """Whirl frequency against rotor speed: measured windows over the theory lines.

    Parameters
    ----------
    results : DataFrame
        The run's results table (``speed_hz``, ``whirl_hz``, ``regime``,
        ``sweep_direction``).
    rig : Rig
        The rig (theory lines, title).
    ax : matplotlib Axes, optional
        Draw into these axes instead of a new figure.

    Returns
    -------
    FigureData
        ``measured``: ``speed_hz``, ``whirl_hz``, ``regime``, ``direction`` of the points
        drawn; ``theory``: the lines of :func:`whirl_theory_lines`.
    """
    with report_style():
        return _draw_whirl(results, rig, ax)


def _draw_whirl(results: pd.DataFrame, rig: Rig, ax: Any) -> FigureData:
    from rubexp import theory

    if ax is None:
        fig, axes = new_figure(width_in=9.0)
        ax = axes[0, 0]
    else:
        fig = ax.figure
    pts = measured_points(results, "whirl_hz")
    speed = speed_grid_hz(results)
    shade_bands(ax, speed, theory.regimes_at(rig, speed, direction="up"))
    lines = whirl_theory_lines(rig, speed)
    labels = {"backward_rolling": "theory: backward rolling $-a\\Omega/C$",
              "backward_slipping": "theory: backward slipping at $-\\omega_{rs}^+$ (run-up)",
              "backward_slipping_down": "theory: backward slipping, coast-down only",
              "1x": "1X (whirl = rotor speed)"}
    for i, (key, xy) in enumerate(lines.items()):
        ax.plot(xy[:, 0], xy[:, 1], label=labels[key], gid=f"theory:{key}", zorder=2,
                **theory_line_style(i))
    scatter_by_regime(ax, pts, "whirl_hz")
    ax.axhline(0.0, color="black", linewidth=0.5)
    ax.set_xlim(0.0, speed[-1])
    finish_axes(ax, xlabel="rotor speed $\\Omega$ (Hz)",
                ylabel="whirl frequency (Hz, backward < 0)",
                title="Whirl frequency against rotor speed", rig_name=rig.name,
                legend_loc="outside")
    measured = {c: pts[c].to_numpy() for c in ("speed_hz", "whirl_hz", "regime", "direction")}
    return FigureData("whirl", fig, measured, lines)

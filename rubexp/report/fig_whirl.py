"""Whirl frequency against rotor speed (the paper's Figs. 10 and 12), measured over theory.

Measured windows are marked by regime (marker shape) and sweep direction (run-up filled,
coast-down open, larger and on top). The theory lines: backward rolling ``-a Omega / C`` where
rolling can exist, backward slipping at ``-w_rs+`` up to ``Omega_slip``, the friction-limited
slipping whirl (``T / N = mu`` with the rig's coefficient, else the run's measured one) beside
it, the 1X line, and hatched bands where each regime can exist on the run-up.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from rubexp.analysis.transitions import sweep_directions
from rubexp.record import REGIMES
from rubexp.report.fig_common import (
    DIRECTION_FILL,
    DIRECTION_MARKER,
    REGIME_LABELS,
    REGIME_MARKERS,
    FigureData,
    finish_axes,
    new_figure,
    plot_theory_line,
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


def whirl_theory_lines(rig: Rig, speed_hz: np.ndarray,
                       friction_coefficient: float | None = None) -> dict[str, np.ndarray]:
    """The theory's whirl lines over a speed grid, each an (n, 2) array of (speed, whirl) Hz.

    Parameters
    ----------
    rig : Rig
    speed_hz : ndarray
    friction_coefficient : float, optional
        The Coulomb coefficient of the friction-limited slipping whirl; defaults to the
        rig's. Without either there is no such line.

    Returns
    -------
    dict
        ``"backward_rolling"`` (``-a Omega / C`` where rolling can exist on run-up or
        coast-down), ``"backward_slipping"`` (``-w_rs+`` where slipping can exist on the
        run-up, up to ``Omega_slip`` when the rig's eccentricity is known, per
        :func:`rubexp.theory.regimes_at`), ``"backward_slipping_down"`` (``-w_rs+`` where
        slipping can exist only on the coast-down, below the end of rolling),
        ``"backward_slipping_friction"`` (:func:`rubexp.theory.slipping_whirl_friction_hz`
        from the speed where the rotor can slip at it, ``a Omega >= C |w|``, to the top of
        the slipping band; only with a coefficient and a root), ``"1x"`` (whirl = rotor
        speed); NaN where a line does not apply.
    """
    from rubexp import theory

    speed = np.asarray(speed_hz, dtype=float)
    up = theory.regimes_at(rig, speed, direction="up")
    down = theory.regimes_at(rig, speed, direction="down")
    rolling_ok = np.asarray(up["backward_rolling"]) | np.asarray(down["backward_rolling"])
    w_rs_plus, _ = theory.crossing_frequencies(rig)
    slip_up = np.asarray(up["backward_slipping"])
    slip_down = np.asarray(down["backward_slipping"]) & ~slip_up
    lines = {
        "backward_rolling": _masked(speed, np.asarray(theory.rolling_whirl_hz(rig, speed)),
                                    rolling_ok),
        "backward_slipping": _masked(speed, np.full(speed.shape, -w_rs_plus), slip_up),
        "backward_slipping_down": _masked(speed, np.full(speed.shape, -w_rs_plus), slip_down),
    }
    mu = friction_coefficient if friction_coefficient is not None else rig.friction_coefficient
    w_f = None if mu is None else theory.slipping_whirl_friction_hz(rig, mu)
    slip_any = slip_up | slip_down
    if w_f is not None and slip_any.any():
        start = rig.clearance_m * abs(w_f) / rig.contact_radius_m
        ok = (speed >= start) & (speed <= float(speed[slip_any].max()))
        lines["backward_slipping_friction"] = _masked(speed, np.full(speed.shape, w_f), ok)
    lines["1x"] = np.column_stack([speed, speed])
    return lines


#: Legend labels of the whirl lines (the cascade shares them).
WHIRL_LABELS: dict[str, str] = {
    "backward_rolling": "theory: backward rolling $-a\\Omega/C$",
    "backward_slipping": "theory: backward slipping at $-\\omega_{rs}^+$ (run-up)",
    "backward_slipping_down": "theory: backward slipping, coast-down only",
    "backward_slipping_friction": "theory: friction-limited slipping whirl, T/N = $\\mu$",
    "1x": "1X (whirl = rotor speed)",
}


def friction_label(mu: float | None, source: str) -> str:
    """The friction-limited whirl's label with its coefficient and where it came from."""
    if mu is None:
        return WHIRL_LABELS["backward_slipping_friction"]
    return f"theory: friction-limited slipping whirl, T/N = $\\mu$ = {mu:.3g} ({source})"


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
                      series: str = "", color: str = "black", label: str | None = None
                      ) -> None:
    """Measured points: one marker per regime, run-up filled, coast-down open (larger and on
    top, so that a coast-down point on a run-up point rings it).

    ``label`` gives the whole set one legend entry (its first artist) instead of one per
    regime and direction.
    """
    first = True
    for reg in [*REGIMES, ""]:
        for direction in ("up", "down", ""):
            sel = pts[(pts["regime"] == reg) & (pts["direction"] == direction)]
            if sel.empty:
                continue
            name = REGIME_LABELS.get(reg, "unclassified")
            dlabel = {"up": ", run-up", "down": ", coast-down", "": ""}[direction]
            text = f"{name}{dlabel}" if label is None else (label if first else "_")
            first = False
            ax.plot(sel["speed_hz"].to_numpy(), sel[y_column].to_numpy() * scale,
                    linestyle="none", marker=REGIME_MARKERS.get(reg, "."),
                    fillstyle=DIRECTION_FILL[direction], color=color, markeredgewidth=0.9,
                    label=text, gid=f"measured:{series}{reg}:{direction}",
                    **DIRECTION_MARKER[direction])


def plot_whirl(results: pd.DataFrame, rig: Rig, ax: Any = None, *,
               friction_coefficient: float | None = None,
               friction_source: str = "run's estimate") -> FigureData:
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
    friction_coefficient : float, optional
        The run's measured coefficient, for the friction-limited whirl when the rig has none
        (the rig's is used when it has one).
    friction_source : str
        What ``friction_coefficient`` is, for the legend.

    Returns
    -------
    FigureData
        ``measured``: ``speed_hz``, ``whirl_hz``, ``regime``, ``direction`` of the points
        drawn; ``theory``: the lines of :func:`whirl_theory_lines`.
    """
    with report_style():
        return _draw_whirl(results, rig, ax, friction_coefficient, friction_source)


def _draw_whirl(results: pd.DataFrame, rig: Rig, ax: Any, mu_run: float | None,
                mu_source: str) -> FigureData:
    from rubexp import theory

    if ax is None:
        fig, axes = new_figure(width_in=9.0)
        ax = axes[0, 0]
    else:
        fig = ax.figure
    pts = measured_points(results, "whirl_hz")
    speed = speed_grid_hz(results)
    shade_bands(ax, speed, theory.regimes_at(rig, speed, direction="up"))
    mu, source = ((rig.friction_coefficient, "rig.toml") if rig.friction_coefficient is not None
                  else (mu_run, mu_source))
    lines = whirl_theory_lines(rig, speed, mu)
    notes: list[str] = []
    if "backward_slipping_friction" not in lines:
        slipping = np.isfinite(lines["backward_slipping"][:, 1]).any() or np.isfinite(
            lines["backward_slipping_down"][:, 1]).any()
        notes.append("no friction-limited slipping whirl: " + (
            "the theory allows no backward slipping on this rig" if not slipping
            else "no friction coefficient (none in rig.toml, none measured)" if mu is None
            else f"no backward whirl where T/N = {mu:.3g}"))
    labels = {**WHIRL_LABELS, "backward_slipping_friction": friction_label(mu, source)}
    for i, (key, xy) in enumerate(lines.items()):
        plot_theory_line(ax, xy[:, 0], xy[:, 1], label=labels[key], gid=f"theory:{key}",
                         **theory_line_style(i))
    scatter_by_regime(ax, pts, "whirl_hz")
    ax.axhline(0.0, color="black", linewidth=0.5)
    ax.set_xlim(0.0, speed[-1])
    finish_axes(ax, xlabel="rotor speed $\\Omega$ (Hz)",
                ylabel="whirl frequency (Hz, backward < 0)",
                title="Whirl frequency against rotor speed", rig_name=rig.name,
                legend_loc="outside")
    measured = {c: pts[c].to_numpy() for c in ("speed_hz", "whirl_hz", "regime", "direction")}
    return FigureData("whirl", fig, measured, lines, tuple(notes))

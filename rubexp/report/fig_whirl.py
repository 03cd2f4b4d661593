"""Whirl frequency against rotor speed (the paper's Figs. 10 and 12), measured over theory.

Measured windows are marked by regime (marker shape) and sweep direction (run-up filled,
coast-down open, larger and on top). The paper's criteria (thin lines): backward rolling
``-a Omega / C`` where rolling can exist, backward slipping at ``-w_rs+`` up to
``Omega_slip``, the friction-limited slipping whirl (``T / N = mu`` with the rig's
coefficient, else the run's measured one) beside it, the 1X line. The model's own branches
(:mod:`rubexp.sim.model_transitions`, thick pale lines): rolling on the run-up and on the
coast-down, slipping at its own whirl. Above the plot, a regime map draws where each regime
can exist on the run-up and on the coast-down, by the paper's criteria and by the model:
the hysteresis (case 1 rolls from 20 Hz down to 9 Hz on the coast-down, but only up to
6 Hz on the run-up) as two branches.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from rubexp.analysis.transitions import sweep_directions
from rubexp.record import REGIMES
from rubexp.report.fig_common import (
    DIRECTION_FILL,
    DIRECTION_MARKER,
    REGIME_HATCH,
    REGIME_LABELS,
    REGIME_MARKERS,
    FigureData,
    contiguous_bands,
    finish_axes,
    new_figure,
    plot_theory_line,
    report_style,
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


#: Rows of the regime map above the whirl plot, top to bottom: (source, direction).
MAP_ROWS: tuple[tuple[str, str], ...] = (("paper", "up"), ("paper", "down"),
                                         ("model", "up"), ("model", "down"))
#: Regimes the map draws, with their colour (shared style series).
MAP_REGIMES: tuple[str, ...] = ("backward_rolling", "backward_slipping", "forward_whirl",
                                "partial_rub")


def _model_band(model: Mapping[str, Any], lo_key: str, hi: float | None
                ) -> tuple[float, float] | None:
    lo = model.get(lo_key)
    if not isinstance(lo, (int, float)) or hi is None:
        return None
    return float(lo), float(hi)


def model_regime_bands(model: Mapping[str, Any], top_hz: float
                       ) -> dict[tuple[str, str], list[tuple[float, float]]]:
    """Where the model's branches exist, by (direction, regime): rolling and slipping on the
    run-up, rolling on the coast-down (to ``top_hz``, the top of the plot, when the model
    rolled from its own top speed), forward whirl on the run-up (reached from rest)."""
    out: dict[tuple[str, str], list[tuple[float, float]]] = {}

    def add(direction: str, regime: str, band: tuple[float, float] | None) -> None:
        if band is not None and band[1] > band[0]:
            out.setdefault((direction, regime), []).append(band)

    to = model.get("backward_rolling_to_hz")
    add("up", "backward_rolling", _model_band(model, "backward_rolling_from_hz",
                                              to if isinstance(to, (int, float)) else top_hz))
    add("up", "backward_slipping", _model_band(model, "backward_slipping_from_hz",
                                               model.get("omega_slip_hz")))
    add("down", "backward_rolling", _model_band(model, "rolling_down_to_hz", top_hz))
    for b in model.get("forward_whirl_bands_hz") or ():  # reached from rest on the run-up
        if b and b[0] is not None:
            add("up", "forward_whirl", (float(b[0]), top_hz if b[1] is None else float(b[1])))
    return out


def paper_regime_bands(rig: Rig, speed_hz: np.ndarray
                       ) -> dict[tuple[str, str], list[tuple[float, float]]]:
    """Where the paper's criteria allow each regime, by (direction, regime)."""
    from rubexp import theory

    out: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for direction in ("up", "down"):
        possible = theory.regimes_at(rig, speed_hz, direction=direction)
        for reg in MAP_REGIMES:
            bands = contiguous_bands(speed_hz, possible[reg])
            if bands:
                out[(direction, reg)] = bands
    return out


def _draw_regime_map(ax: Any, paper: Mapping[tuple[str, str], list[tuple[float, float]]],
                     model: Mapping[tuple[str, str], list[tuple[float, float]]] | None
                     ) -> dict[str, np.ndarray]:
    """The regime map: one row per (source, direction), a bar per band; returns the bands
    drawn as ``"map:<source>:<direction>:<regime>"`` -> (k, 2) arrays."""
    from rubexp.report.style import series

    drawn: dict[str, np.ndarray] = {}
    rows = [r for r in MAP_ROWS if r[0] == "paper" or model is not None]
    for i, (source, direction) in enumerate(rows):
        y = len(rows) - 1 - i
        bands = paper if source == "paper" else (model or {})
        for k, reg in enumerate(MAP_REGIMES):
            spans = bands.get((direction, reg), [])
            if not spans:
                continue
            colour = series(k + 1).color
            ax.broken_barh([(lo, hi - lo) for lo, hi in spans], (y - 0.35, 0.7),
                           facecolors=colour, alpha=0.75 if source == "model" else 0.45,
                           edgecolor=colour, hatch=REGIME_HATCH.get(reg, ""),
                           linewidth=0.5, label=f"{REGIME_LABELS[reg]} possible",
                           gid=f"map:{source}:{direction}:{reg}")
            drawn[f"map:{source}:{direction}:{reg}"] = np.array(spans, dtype=float)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([f"{'paper' if s == 'paper' else 'model'}, "
                        f"{'run-up' if d == 'up' else 'coast-down'}" for s, d in rows][::-1],
                       fontsize="small")
    ax.set_ylim(-0.6, len(rows) - 0.4)
    ax.grid(False)
    return drawn


def _model_lines(rig: Rig, speed: np.ndarray, model: Mapping[str, Any]
                 ) -> dict[str, np.ndarray]:
    """The model's branches as whirl lines: rolling ``-a Omega / C`` on the run-up and on the
    coast-down where the model rolls, slipping at the model's slipping whirl."""
    bands = model_regime_bands(model, float(speed[-1]))
    rolling = -rig.contact_radius_m * speed / rig.clearance_m
    lines: dict[str, np.ndarray] = {}
    for direction in ("up", "down"):
        mask = np.zeros(speed.shape, dtype=bool)
        for lo, hi in bands.get((direction, "backward_rolling"), []):
            mask |= (speed >= lo) & (speed <= hi)
        if mask.any():
            lines[f"model:backward_rolling_{direction}"] = _masked(speed, rolling, mask)
    w = model.get("backward_slipping_whirl_hz")
    slip = bands.get(("up", "backward_slipping"), [])
    if isinstance(w, (int, float)) and slip:
        mask = np.zeros(speed.shape, dtype=bool)
        for lo, hi in slip:
            mask |= (speed >= lo) & (speed <= hi)
        lines["model:backward_slipping_up"] = _masked(speed, np.full(speed.shape, float(w)),
                                                      mask)
    return lines


MODEL_LABELS: dict[str, str] = {
    "model:backward_rolling_up": "model: backward rolling, run-up",
    "model:backward_rolling_down": "model: backward rolling, coast-down",
    "model:backward_slipping_up": "model: backward slipping, run-up",
}


def plot_whirl(results: pd.DataFrame, rig: Rig, ax: Any = None, *,
               friction_coefficient: float | None = None,
               friction_source: str = "run's estimate",
               model: Mapping[str, Any] | None = None) -> FigureData:
    """Whirl frequency against rotor speed: measured windows over the theory lines.

    Parameters
    ----------
    results : DataFrame
        The run's results table (``speed_hz``, ``whirl_hz``, ``regime``,
        ``sweep_direction``).
    rig : Rig
        The rig (theory lines, title).
    ax : matplotlib Axes, optional
        Draw into these axes instead of a new figure (then without the regime map).
    friction_coefficient : float, optional
        The run's measured coefficient, for the friction-limited whirl when the rig has none
        (the rig's is used when it has one).
    friction_source : str
        What ``friction_coefficient`` is, for the legend.
    model : mapping, optional
        The model's own transitions (``to_dict()`` of
        :func:`rubexp.sim.model_transitions.model_transitions`): its branches and map rows.

    Returns
    -------
    FigureData
        ``measured``: ``speed_hz``, ``whirl_hz``, ``regime``, ``direction`` of the points
        drawn; ``theory``: the lines of :func:`whirl_theory_lines`, the model's
        (``model:*``) and the regime map's bands (``map:<source>:<direction>:<regime>``).
    """
    with report_style():
        return _draw_whirl(results, rig, ax, friction_coefficient, friction_source, model)


def _draw_whirl(results: pd.DataFrame, rig: Rig, ax: Any, mu_run: float | None,
                mu_source: str, model: Mapping[str, Any] | None) -> FigureData:
    map_ax = None
    if ax is None:
        fig, axes = new_figure(width_in=9.5, height_in=6.2)
        ax = axes[0, 0]  # the whirl plot stays the figure's first axes, the map above it
        grid = fig.add_gridspec(2, 1, height_ratios=[1.0, 4.2])
        ax.set_subplotspec(grid[1])
        map_ax = fig.add_subplot(grid[0], sharex=ax)
        map_ax.tick_params(labelbottom=False)
    else:
        fig = ax.figure
    pts = measured_points(results, "whirl_hz")
    speed = speed_grid_hz(results)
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
    if model is None:
        notes.append("the model's own transitions were not computed (no friction "
                     "coefficient, or the simulation failed): the paper's criteria only")
    labels = {**WHIRL_LABELS, "backward_slipping_friction": friction_label(mu, source)}
    labels = {k: v.replace("theory:", "paper:") for k, v in labels.items()}
    mlines = _model_lines(rig, speed, model) if model is not None else {}
    for key, xy in mlines.items():
        # the map's colour of the regime; the coast-down branch narrower, beside the run-up's
        style = theory_line_style(MAP_REGIMES.index(
            "backward_rolling" if "rolling" in key else "backward_slipping"))
        down = key.endswith("_down")
        style.update(linewidth=3.5 if down else 7.0, alpha=0.55 if down else 0.3,
                     linestyle="solid", solid_capstyle="butt")
        plot_theory_line(ax, xy[:, 0], xy[:, 1], label=MODEL_LABELS[key], gid=key, **style)
    for i, (key, xy) in enumerate(lines.items()):
        plot_theory_line(ax, xy[:, 0], xy[:, 1], label=labels[key], gid=f"theory:{key}",
                         **theory_line_style(i))
    scatter_by_regime(ax, pts, "whirl_hz")
    ax.axhline(0.0, color="black", linewidth=0.5)
    ax.set_xlim(0.0, speed[-1])
    bands: dict[str, np.ndarray] = {}
    if map_ax is not None:
        mbands = (model_regime_bands(model, float(speed[-1])) if model is not None else None)
        bands = _draw_regime_map(map_ax, paper_regime_bands(rig, speed), mbands)
        map_ax.set_ylabel("(source, sweep)", fontsize="small")
        fig.suptitle(f"Whirl frequency against rotor speed - {rig.name}")
        handles, texts = map_ax.get_legend_handles_labels()
        seen = dict(zip(texts, handles, strict=True))
        map_ax.legend(list(seen.values()), list(seen.keys()), loc="upper left",
                      bbox_to_anchor=(1.01, 1.05), fontsize="small", frameon=False)
    finish_axes(ax, xlabel="rotor speed $\\Omega$ (Hz)",
                ylabel="whirl frequency (Hz, backward < 0)",
                title=None if map_ax is not None else "Whirl frequency against rotor speed",
                rig_name=rig.name, legend_loc="outside")
    measured = {c: pts[c].to_numpy() for c in ("speed_hz", "whirl_hz", "regime", "direction")}
    return FigureData("whirl", fig, measured, {**lines, **mlines, **bands}, tuple(notes))

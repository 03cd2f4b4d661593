"""The report's figures: what each needs from the processing, and how it is drawn.

=========  ========================================  =========================================
name       shows                                     processing outputs needed
=========  ========================================  =========================================
whirl      whirl frequency against rotor speed       speed, whirl, regime
runout     runout and its whirl and 1X components    speed, runout, regime, eccentricity
forces     normal force and friction ratio           speed, regime, forces
cascade    full-spectrum cascade                     speed, spectra
orbits     orbits of chosen windows                  spectra
bode       baseline 1X amplitude and phase (Bode)    eccentricity
polar      baseline 1X vectors (polar)               eccentricity
theory     stiffness, receptance, N, T, runout       (theory only)
=========  ========================================  =========================================

:func:`outputs_for` gives the union of outputs for a set of figures, so ``rubexp report
--figure whirl`` asks the pipeline only for the whirl products. :func:`draw_figure` draws one
figure from a :class:`ReportInputs`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from rubexp._validate import RubexpError, check_option
from rubexp.report.fig_common import FigureData, new_figure, report_style
from rubexp.rig import Rig
from rubexp.vocabulary import FIGURE_NEEDS, FIGURES, OUTPUTS

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["FIGURES", "FIGURE_NEEDS", "FIGURE_COLUMNS", "ReportInputs", "outputs_for",
           "resolve_figures", "figure_table", "draw_figure", "plot_theory"]

assert tuple(FIGURE_NEEDS) == FIGURES, "FIGURE_NEEDS must name every figure, in order"

_SWEEP = ("record", "t_start_s", "sweep_direction")  # the sweep direction of each row
#: The results-table columns of the figures drawn from the table alone (with the rig and the
#: run's eccentricity and friction): each is handed only these, so that a change to the
#: other columns leaves it as it is (its key in the report's manifest hashes these).
FIGURE_COLUMNS: dict[str, tuple[str, ...]] = {
    "whirl": ("speed_hz", "whirl_hz", "regime", *_SWEEP),
    "runout": ("speed_hz", "whirl_hz", "regime", *_SWEEP, "rotor_runout_mm",
               "stator_runout_mm", "stator_noise_floor_mm", "rotor_whirl_line_mm",
               "x1_forward_mm"),
    "forces": ("speed_hz", "whirl_hz", "regime", *_SWEEP, "normal_force_n", "friction_ratio",
               "normal_force_p5_n", "normal_force_p95_n", "kinetic_friction_ratio"),
}


@dataclass(frozen=True, eq=False)
class ReportInputs:
    """What the figures are drawn from.

    Attributes
    ----------
    rig : Rig
        The run's rig (its eccentricity replaced by the run's fitted one when there is one).
    results : DataFrame
        The results table.
    arrays : mapping
        Per-window spectra and orbits (``RunResults.arrays``).
    eccentricity_m : float or None
        The eccentricity used for theory (baseline fit, else the rig's).
    records : tuple of str
        Records chosen for the orbit figure (empty: one per regime).
    run_level : mapping
        The run-level results (``run.json``): the eccentricity fit and its baseline vectors
        (Bode, polar), the run's friction coefficient (whirl, runout, forces).
    model : mapping or None
        The model's own transitions (whirl figure), None when not computed.
    """

    rig: Rig
    results: pd.DataFrame
    arrays: Mapping[str, Mapping[str, np.ndarray]] = field(default_factory=dict)
    eccentricity_m: float | None = None
    records: tuple[str, ...] = field(default_factory=tuple)
    run_level: Mapping[str, Any] = field(default_factory=dict)
    model: Mapping[str, Any] | None = None

    @property
    def friction(self) -> Mapping[str, Any] | None:
        """``run.json["friction_coefficient"]``, when the forces were computed."""
        f = self.run_level.get("friction_coefficient")
        return f if isinstance(f, Mapping) else None


def resolve_figures(figures: Iterable[str] | str | None) -> tuple[str, ...]:
    """Validated figure names in report order (all when None); comma lists allowed."""
    if figures is None:
        return FIGURES
    names = [figures] if isinstance(figures, str) else list(figures)
    flat = [n.strip() for item in names for n in str(item).split(",") if n.strip()]
    if not flat:
        return FIGURES
    for n in flat:
        check_option(n, FIGURES, "figure")
    return tuple(f for f in FIGURES if f in flat)


def outputs_for(figures: Iterable[str] | str | None) -> tuple[str, ...]:
    """Union of the processing outputs the figures need, in pipeline order."""
    need = {o for f in resolve_figures(figures) for o in FIGURE_NEEDS[f]}
    return tuple(o for o in OUTPUTS if o in need)


def figure_table(name: str, results: pd.DataFrame) -> pd.DataFrame:
    """The columns of ``results`` that figure ``name`` is drawn from
    (:data:`FIGURE_COLUMNS`, those the table has, in its order); the whole table for the
    others."""
    if name not in FIGURE_COLUMNS:
        return results
    wanted = set(FIGURE_COLUMNS[name])
    return results[[c for c in results.columns if c in wanted]]


def plot_theory(rig: Rig) -> FigureData:
    """The rig's theory page (paper Figs. 2-6): dynamic stiffness, receptance, N and T, runout.

    Drawn with :mod:`rubexp.report.theory_figures`; ``theory`` holds every line as an (n, 2)
    array under ``"<panel>:<line>"`` (panels ``stiffness``, ``receptance``, ``forces``,
    ``runout``).
    """
    from rubexp.report import theory_figures as tf

    with report_style():
        fig, axes = new_figure(2, 2, width_in=10.0, height_in=9.0)
        panels: Sequence[tuple[str, Callable[..., object], dict[str, object]]] = (
            ("stiffness", tf.plot_stiffness, {"kind": "stiffness"}),
            ("receptance", tf.plot_stiffness, {"kind": "receptance"}),
            ("forces", tf.plot_forces, {}),
            ("runout", tf.plot_runout, {}),
        )
        lines: dict[str, np.ndarray] = {}
        for ax, (panel, fn, kw) in zip(axes.ravel(), panels, strict=True):
            plot = fn(rig, ax=ax, **kw)
            tf.as_page_panel(ax, rig)
            for key, (x, y) in plot.data.items():  # type: ignore[attr-defined]
                lines[f"{panel}:{key}"] = np.column_stack([x, y])
        fig.suptitle(f"Theory (Choi 1994, Eq. 4-7) - {rig.name}")
    return FigureData("theory", fig, {}, lines)


def draw_figure(name: str, inputs: ReportInputs) -> FigureData:
    """Draw the figure ``name`` from ``inputs``.

    Raises
    ------
    RubexpError
        For an unknown figure name or when the results lack what the figure needs.
    """
    check_option(name, FIGURES, "figure")
    if name == "theory":
        return plot_theory(inputs.rig)
    if name == "whirl":
        from rubexp.report.fig_whirl import plot_whirl

        est = (inputs.friction or {}).get("estimate")
        return plot_whirl(figure_table(name, inputs.results), inputs.rig,
                          friction_coefficient=est, model=inputs.model)
    if name == "runout":
        from rubexp.analysis.eccentricity_aniso import run_json_free_radius_m
        from rubexp.report.fig_runout import plot_runout

        return plot_runout(figure_table(name, inputs.results), inputs.rig,
                           eccentricity_m=inputs.eccentricity_m,
                           friction_coefficient=(inputs.friction or {}).get("estimate"),
                           free_radius_m=run_json_free_radius_m(
                               inputs.run_level.get("eccentricity")))
    if name == "forces":
        from rubexp.report.fig_forces import plot_forces

        return plot_forces(figure_table(name, inputs.results), inputs.rig,
                           eccentricity_m=inputs.eccentricity_m,
                           friction=inputs.friction)
    if name in ("bode", "polar"):
        from rubexp.report.fig_bently import plot_bode, plot_polar

        ecc = inputs.run_level.get("eccentricity")
        return (plot_bode if name == "bode" else plot_polar)(
            ecc, inputs.rig.name, inputs.rig.report_amplitude)
    from rubexp.report.fig_spectra import (
        choose_orbit_windows,
        plot_cascade,
        plot_orbits,
        read_window_arrays,
    )

    if not inputs.arrays:
        raise RubexpError("no per-window arrays for the spectra figures", field=name)
    if name == "cascade":
        windows = read_window_arrays(inputs.arrays, inputs.results, prefixes=("rotor",),
                                     kinds=("spectrum",))
        return plot_cascade(windows, inputs.rig)
    chosen = choose_orbit_windows(inputs.results, inputs.records or None)
    windows = read_window_arrays(inputs.arrays, inputs.results, chosen, kinds=("orbit",))
    order = {w: i for i, w in enumerate(chosen)}
    windows.sort(key=lambda w: order.get((w.record, w.window), 0))
    return plot_orbits(windows, inputs.rig)

"""The theory figures: analogues of the paper's Figs. 2-8, drawn from :mod:`rubexp.theory`.

Every ``plot_*`` takes a rig (and optionally an axes to draw into) and returns a
:class:`TheoryPlot` holding the figure, the axes and the exact arrays it plotted, so a test
(or the report) can check the lines against the model.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rubexp import theory
from rubexp.report import style
from rubexp.report.fig_common import place_legend
from rubexp.rig import Rig

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = [
    "TheoryPlot",
    "plot_forces",
    "plot_runout",
    "plot_stiffness",
    "plot_eccentric_runout",
    "plot_eccentric_force",
    "plot_regimes",
    "THEORY_FIGURES",
    "save_theory_figures",
]


@dataclass
class TheoryPlot:
    """A drawn theory figure and the data behind each line.

    Attributes
    ----------
    figure : matplotlib.figure.Figure
    ax : matplotlib.axes.Axes
    data : dict
        ``{line name: (x, y)}`` arrays exactly as plotted (SI-converted units of the axes:
        Hz, N, mm, N/m), plus scalars under ``marks``.
    """

    figure: Any
    ax: Any
    data: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    marks: dict[str, float | None] = field(default_factory=dict)


def _axes(ax: Axes | None) -> tuple[Any, Any]:
    if ax is None:
        return style.new_figure()
    return ax.figure, ax


def _kw(i: int, y: np.ndarray) -> dict[str, Any]:
    """Line style of series ``i``; markers spaced along the line only when it has one to
    draw (matplotlib's fractional ``markevery`` fails on a line without finite points)."""
    kw = style.series(i).kwargs()
    if np.count_nonzero(np.isfinite(y)) < 2:
        kw["markevery"] = None
    return kw


def _whirl_grid(rig: Rig, n: int = 2001) -> np.ndarray:
    top = 2.5 * max(theory.crossing_frequencies(rig)[0], rig.stator_natural_frequency_hz,
                    rig.rotor_natural_frequency_hz)
    return np.linspace(-top, top, n)


def _clip_limits(ax: Axes, *ys: np.ndarray) -> None:
    vals = np.concatenate([np.abs(y[np.isfinite(y)]) for y in ys])
    if vals.size:
        lim = 1.15 * np.percentile(vals, 97)
        ax.set_ylim(-lim if any((y < 0).any() for y in ys) else 0, lim)


def plot_forces(rig: Rig, ax: Axes | None = None, whirl_hz: np.ndarray | None = None
                ) -> TheoryPlot:
    """Normal and tangential force of steady full rub against signed whirl (paper Fig. 2).

    Marks ``+-w_rs+`` and, when the rig has a friction coefficient, the friction-limited
    slipping whirl (:func:`rubexp.theory.slipping_whirl_friction_hz`).
    """
    fig, ax = _axes(ax)
    w = _whirl_grid(rig) if whirl_hz is None else np.asarray(whirl_hz, dtype=float)
    fr = theory.full_rub(rig, w)
    out = TheoryPlot(fig, ax)
    for i, (key, y, label) in enumerate((
            ("normal_force", fr.normal_force_n, "normal force N"),
            ("tangential_force", fr.tangential_force_n, "tangential force T = mu N"))):
        ax.plot(w, y, label=label, **_kw(i, y))
        out.data[key] = (w, y)
    _clip_limits(ax, fr.normal_force_n, fr.tangential_force_n)
    ax.axhline(0.0, color="0.3", linewidth=0.7)
    plus, minus = theory.crossing_frequencies(rig)
    for s in (-1, 1):
        ax.axvline(s * plus, color="0.4", linestyle=":", linewidth=0.8,
                   label="+-w_rs+" if s < 0 else None)
    slip = (None if rig.friction_coefficient is None
            else theory.slipping_whirl_friction_hz(rig))
    if slip is not None:
        ax.axvline(slip, color="0.2", linestyle="--", linewidth=0.9,
                   label=f"T/N = mu = {rig.friction_coefficient:g}: w = {slip:.2f} Hz")
    out.marks.update(w_rs_plus_hz=plus, w_rs_minus_hz=minus, slipping_whirl_friction_hz=slip)
    ax.set_xlabel("whirl speed w (Hz, negative = backward)")
    ax.set_ylabel("contact force on the stator (N)")
    style.title(ax, "Steady full rub: forces against whirl (e = 0)", rig.name)
    place_legend(ax, fontsize="small")
    return out


def plot_runout(rig: Rig, ax: Axes | None = None, whirl_hz: np.ndarray | None = None
                ) -> TheoryPlot:
    """Rotor and stator runout of steady full rub against signed whirl (paper Figs. 3-4)."""
    fig, ax = _axes(ax)
    w = _whirl_grid(rig) if whirl_hz is None else np.asarray(whirl_hz, dtype=float)
    fr = theory.full_rub(rig, w)
    out = TheoryPlot(fig, ax)
    for i, (key, y, label) in enumerate((
            ("rotor_runout", fr.rotor_runout_m * 1e3, "rotor runout r_r"),
            ("stator_runout", fr.stator_runout_m * 1e3, "stator runout r_s"))):
        ax.plot(w, y, label=label, **_kw(i, y))
        out.data[key] = (w, y)
    adm = np.where(fr.admissible, fr.rotor_runout_m * 1e3, np.nan)
    ax.plot(w, adm, color="black", linewidth=3.0, alpha=0.35, label="admissible (N > 0)")
    out.data["rotor_runout_admissible"] = (w, adm)
    _clip_limits(ax, fr.rotor_runout_m * 1e3, fr.stator_runout_m * 1e3)
    ax.axhline(rig.clearance_m * 1e3, color="0.3", linewidth=0.8, linestyle=(0, (1, 2)),
               label="clearance C")
    ax.set_xlabel("whirl speed w (Hz, negative = backward)")
    ax.set_ylabel("runout, 0-peak (mm)")
    style.title(ax, "Steady full rub: runout against whirl (e = 0)", rig.name)
    place_legend(ax, fontsize="small")
    return out


def plot_stiffness(rig: Rig, ax: Axes | None = None, kind: str = "stiffness",
                   whirl_hz: np.ndarray | None = None) -> TheoryPlot:
    """Dynamic stiffness (paper Fig. 5) or receptance (Fig. 6) of rotor and stator, ``|.|``."""
    fig, ax = _axes(ax)
    w = _whirl_grid(rig) if whirl_hz is None else np.asarray(whirl_hz, dtype=float)
    w = w[w >= 0]
    d = (theory.dynamic_stiffness(rig, w) if kind == "stiffness"
         else theory.receptance(rig, w))
    out = TheoryPlot(fig, ax)
    for i, (key, y, label) in enumerate((("rotor", np.abs(d.rotor), "rotor"),
                                         ("stator", np.abs(d.stator), "stator"))):
        ax.semilogy(w, y, label=label, **_kw(i, y))
        out.data[key] = (w, y)
    plus, minus = theory.crossing_frequencies(rig)
    # the crossings are named in the legend: a label written along the line would run
    # across the curves
    for (name, f), dash in zip((("w_rs+", plus), ("w_rs-", minus)), (":", (0, (4, 2, 1, 2))),
                               strict=True):
        if f is not None:
            ax.axvline(f, color="0.4", linestyle=dash, linewidth=0.9,
                       label=f"{name} = {f:.2f} Hz")
    out.marks.update(w_rs_plus_hz=plus, w_rs_minus_hz=minus)
    ax.set_xlabel("whirl speed |w| (Hz)")
    ax.set_ylabel("|dynamic stiffness| (N/m)" if kind == "stiffness" else "|receptance| (m/N)")
    style.title(ax, "Dynamic stiffness" if kind == "stiffness" else "Receptance", rig.name)
    place_legend(ax, fontsize="small")
    return out


def _speed_grid(rig: Rig, lo: float, hi: float, n: int = 241) -> np.ndarray:
    return np.linspace(lo, hi, n)


def plot_eccentric_runout(rig: Rig, ax: Axes | None = None, speed_hz: np.ndarray | None = None
                          ) -> TheoryPlot:
    """Rotor runout band over the unbalance phase during backward rolling (paper Fig. 7)."""
    fig, ax = _axes(ax)
    t = theory.transitions(rig)
    lo = t.backward_rolling_from_hz or 0.5
    s = (_speed_grid(rig, 0.9 * lo, 4 * lo) if speed_hz is None
         else np.asarray(speed_hz, dtype=float))
    band = theory.eccentric_band(rig, s)
    e0 = theory.full_rub(rig, theory.rolling_whirl_hz(rig, s)).rotor_runout_m * 1e3
    out = TheoryPlot(fig, ax)
    for i, (key, y, label) in enumerate((
            ("runout_min", band.rotor_runout_min_m * 1e3, "min over phase"),
            ("runout_max", band.rotor_runout_max_m * 1e3, "max over phase"),
            ("runout_e0", e0, "e = 0"))):
        ax.plot(s, y, label=label, **_kw(i, y))
        out.data[key] = (s, y)
    ax.fill_between(s, band.rotor_runout_min_m * 1e3, band.rotor_runout_max_m * 1e3,
                    color="0.6", alpha=0.3, linewidth=0)
    _clip_limits(ax, band.rotor_runout_max_m * 1e3)
    ax.set_xlabel("rotor speed (Hz)")
    ax.set_ylabel("rotor runout, 0-peak (mm)")
    style.title(ax, "Backward rolling with eccentricity: runout band", rig.name)
    place_legend(ax, fontsize="small")
    return out


def plot_eccentric_force(rig: Rig, ax: Axes | None = None, speed_hz: np.ndarray | None = None
                         ) -> TheoryPlot:
    """Normal force band over the unbalance phase while slipping at ``-w_rs+`` (paper Fig. 8)."""
    fig, ax = _axes(ax)
    plus = theory.crossing_frequencies(rig)[0]
    o_slip = theory.omega_slip_hz(rig) if rig.eccentricity_m is not None else None
    top = 1.5 * (o_slip or 2 * rig.clearance_m * plus / rig.contact_radius_m)
    s = _speed_grid(rig, 0.0, top) if speed_hz is None else np.asarray(speed_hz, dtype=float)
    band = theory.eccentric_band(rig, s, np.full(s.shape, -plus))
    out = TheoryPlot(fig, ax)
    for i, (key, y, label) in enumerate((
            ("normal_force_min", band.normal_force_min_n, "min over phase"),
            ("normal_force_max", band.normal_force_max_n, "max over phase"))):
        ax.plot(s, y, label=label, **_kw(i, y))
        out.data[key] = (s, y)
    ax.axhline(0.0, color="0.3", linewidth=0.7)
    if o_slip is not None:
        ax.axvline(o_slip, color="0.2", linestyle="--", linewidth=0.9,
                   label=f"Omega_slip = {o_slip:.2f} Hz")
    out.marks["omega_slip_hz"] = o_slip
    ax.set_xlabel("rotor speed (Hz)")
    ax.set_ylabel("normal force N (N)")
    style.title(ax, f"Slipping at w = -{plus:.2f} Hz with eccentricity: N band", rig.name)
    place_legend(ax, fontsize="small")
    return out


def plot_regimes(rig: Rig, ax: Axes | None = None, speed_hz: np.ndarray | None = None,
                 criterion: str = "receptance") -> TheoryPlot:
    """Regimes the theory allows against rotor speed, run-up above and coast-down below."""
    own = ax is None
    fig, ax = _axes(ax)
    top = 3 * max(rig.rotor_natural_frequency_hz, rig.stator_natural_frequency_hz)
    s = np.linspace(0, top, 1201) if speed_hz is None else np.asarray(speed_hz, dtype=float)
    out = TheoryPlot(fig, ax)
    names = theory.REGIME_NAMES
    for row, direction in enumerate(("up", "down")):
        reg = theory.regimes_at(rig, s, direction, criterion)  # type: ignore[arg-type]
        for i, name in enumerate(names):
            y0 = row * (len(names) + 1) + i
            on = reg[name]
            out.data[f"{direction}_{name}"] = (s, on.astype(float))
            ax.fill_between(s, y0 - 0.4, y0 + 0.4, where=on, step="mid",
                            facecolor=style.series(i).color, alpha=0.35,
                            hatch=style.HATCHES[i % len(style.HATCHES)],
                            edgecolor=style.series(i).color, linewidth=0.0)
    ticks = [row * (len(names) + 1) + i for row in range(2) for i in range(len(names))]
    labels = [f"{d}: {n.replace('_', ' ')}" for d in ("run-up", "coast-down") for n in names]
    ax.set_yticks(ticks, labels)
    ax.grid(False, axis="y")
    ax.set_xlabel("rotor speed (Hz)")
    # over the whole figure, not the axes: the long tick labels leave the axes narrower
    # than the title, which would then run off the canvas
    what = f"Regimes the theory allows ({criterion} criterion)"
    if own:
        fig.suptitle(f"{what} - {rig.name}", fontsize=style.RC["axes.titlesize"])
    else:
        style.title(ax, what, rig.name)
    return out


def as_page_panel(ax: Axes, rig: Rig) -> None:
    """Make a theory plot one panel of a page titled with the rig's name: its own title
    without the name (the page's title carries it once) and its legend below the axes, off
    the curves (inside, it covered the forces and runouts near +-w_rs+ on case 1)."""
    what = ax.get_title()
    suffix = f" - {rig.name}"
    if what.endswith(suffix):
        ax.set_title(what[: -len(suffix)], fontsize=style.RC["axes.titlesize"])
    leg = ax.get_legend()
    if leg is not None:
        handles, labels = ax.get_legend_handles_labels()
        leg.remove()
        ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.16),
                  ncols=2, fontsize="small", frameon=False)


#: Figure name -> drawing function, for :func:`save_theory_figures`.
THEORY_FIGURES: dict[str, Callable[[Rig], TheoryPlot]] = {
    "theory_forces": plot_forces,
    "theory_runout": plot_runout,
    "theory_stiffness": plot_stiffness,
    "theory_receptance": lambda rig: plot_stiffness(rig, kind="receptance"),
    "theory_eccentric_runout": plot_eccentric_runout,
    "theory_eccentric_force": plot_eccentric_force,
    "theory_regimes": plot_regimes,
}


def save_theory_figures(rig: Rig, directory: str | Path) -> list[Path]:
    """Draw every theory figure of ``rig`` and write PNG and PDF files into ``directory``.

    Figures that need the eccentricity are skipped when the rig has none.
    """
    paths: list[Path] = []
    for name, fn in THEORY_FIGURES.items():
        if name.startswith("theory_eccentric") and rig.eccentricity_m is None:
            continue
        plot = fn(rig)
        paths += style.save_figure(plot.figure, directory, name)
    return paths

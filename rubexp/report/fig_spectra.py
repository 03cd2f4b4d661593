"""Figures from the per-window arrays of ``results.h5``: full-spectrum cascade and orbits.

``results.h5`` holds, per analysed window, ``records/<record>/window_<k>/`` with
``<who>_spectrum_freq_hz``, ``<who>_spectrum_amplitude_m`` (0-peak, signed frequency) and
``<who>_orbit_m`` (complex, spin frame, mean removed) for ``who`` in rotor, stator, relative.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rubexp._validate import RubexpError
from rubexp.record import REGIMES
from rubexp.report.fig_common import (
    BELOW_FLOOR_COLOR,
    REGIME_LABELS,
    FigureData,
    finish_axes,
    new_figure,
    plot_theory_line,
    report_style,
    theory_line_style,
)
from rubexp.report.fig_whirl import WHIRL_LABELS, whirl_theory_lines
from rubexp.results import WindowStore
from rubexp.rig import Rig

__all__ = ["WindowArrays", "read_window_arrays", "choose_orbit_windows", "plot_cascade",
           "plot_orbits", "cascade_scale_hz_per_mm"]

CASCADE_NEEDS: tuple[str, ...] = ("speed", "spectra")
#: Columns of the results row carried with a window's arrays.
ROW_VALUES: tuple[str, ...] = ("stator_runout_mm", "stator_noise_floor_mm")
ORBITS_NEEDS: tuple[str, ...] = ("spectra",)
_MM = 1e3


@dataclass(frozen=True, eq=False)
class WindowArrays:
    """The stored arrays of one analysed window, with its row of the results table."""

    record: str
    window: int
    speed_hz: float
    regime: str
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    #: numbers of the window's row the figures use (``stator_runout_mm``,
    #: ``stator_noise_floor_mm``), NaN when absent
    values: dict[str, float] = field(default_factory=dict)
    #: sweep direction of the window's row: ``"up"``, ``"down"`` or ``""``
    direction: str = ""

    @property
    def key(self) -> str:
        """``<record>/window_<k>``, the group name in ``results.h5``."""
        return f"{self.record}/window_{self.window}"


def read_window_arrays(store: Mapping[str, Mapping[str, np.ndarray]], results: pd.DataFrame,
                       windows: Sequence[tuple[str, int]] | None = None,
                       prefixes: Sequence[str] = ("rotor", "stator", "relative"),
                       kinds: Sequence[str] = ("spectrum", "orbit")) -> list[WindowArrays]:
    """The per-window arrays of a run's results for the rows of ``results`` (in table order).

    Parameters
    ----------
    store : mapping
        ``RunResults.arrays``: ``"<record>/window_<k>"`` -> named arrays.
    results : DataFrame
        The results table (``record``, ``window``, ``speed_hz``, ``regime``).
    windows : sequence of (record, window), optional
        Only these windows (default: every row).
    prefixes, kinds : sequence of str
        Which arrays to read (``<prefix>_<kind>...``).

    Raises
    ------
    RubexpError
        When the results hold no per-window arrays (processed without ``spectra``).
    """
    if len(store) == 0:
        raise RubexpError("no per-window arrays (process with the spectra output)",
                          field="results.h5")
    wanted = None if windows is None else {(str(r), int(w)) for r, w in windows}

    def selected(key: str) -> bool:
        if key == "orbit_sample_rate_hz":
            return "orbit" in kinds
        return "_" in key and key.split("_")[0] in prefixes and key.split("_")[1] in kinds

    from rubexp.analysis.transitions import sweep_directions

    dirs = sweep_directions(results)
    rows, row_dirs = [], []
    for (_, row), d in zip(results.iterrows(), dirs, strict=True):
        if wanted is None or (str(row["record"]), int(row["window"])) in wanted:
            rows.append(row)
            row_dirs.append(str(d))
    names = [f"{row['record']}/window_{int(row['window'])}" for row in rows]
    if isinstance(store, WindowStore):  # only the arrays asked for, the file opened once
        read = store.read_selected(names, selected)
    else:
        read = {n: dict(store[n]) for n in names if n in store}
    out: list[WindowArrays] = []
    for row, name, direction in zip(rows, names, row_dirs, strict=True):
        rec, k = str(row["record"]), int(row["window"])
        if name not in read:
            continue
        arrays = {key: np.asarray(v) for key, v in read[name].items() if selected(key)}
        values = {c: float(pd.to_numeric(row.get(c, np.nan), errors="coerce"))
                  for c in ROW_VALUES}
        out.append(WindowArrays(rec, k, float(row["speed_hz"]), str(row.get("regime", "")),
                                arrays, values, direction))
    return out


def choose_orbit_windows(results: pd.DataFrame, records: Sequence[str] | None = None,
                         max_windows: int = 5) -> list[tuple[str, int]]:
    """Windows for the orbit figure: the named records, else one per regime found.

    For a record the window of highest confidence is taken; per regime (in
    :data:`rubexp.record.REGIMES` order) the most confident window of that regime. A record
    name matches the ``record`` column with or without its file suffix.

    Raises
    ------
    RubexpError
        When a named record is not in the results.
    """
    df = results.copy()
    conf = (pd.to_numeric(df["confidence"], errors="coerce") if "confidence" in df
            else pd.Series(0.0, index=df.index))
    df["_conf"] = conf.fillna(0.0)
    chosen: list[tuple[str, int]] = []
    if records:
        stems = df["record"].astype(str).map(lambda s: Path(s).stem)
        for name in records:
            sel = df[(df["record"].astype(str) == name) | (stems == Path(name).stem)]
            if sel.empty:
                raise RubexpError(f"{name!r} is not in the results", field="records",
                                  expected="one of " + ", ".join(
                                      sorted(set(df["record"].astype(str)))[:10]))
            best = sel.sort_values("_conf", ascending=False, kind="stable").iloc[0]
            chosen.append((str(best["record"]), int(best["window"])))
        return chosen
    regime = df["regime"].fillna("").astype(str) if "regime" in df else pd.Series("", df.index)
    for reg in [*REGIMES, ""]:
        sel = df[regime == reg]
        if sel.empty:
            continue
        best = sel.sort_values("_conf", ascending=False, kind="stable").iloc[0]
        chosen.append((str(best["record"]), int(best["window"])))
        if len(chosen) >= max_windows:
            break
    return chosen


def cascade_scale_hz_per_mm(windows: Sequence[WindowArrays], who: str = "rotor") -> float:
    """Vertical scale of the cascade: the largest line spans 2.5 speed steps (Hz per mm)."""
    speeds = np.sort([w.speed_hz for w in windows])
    top_speed = max(float(speeds[-1]), 1.0) if speeds.size else 1.0
    gaps = np.diff(speeds)
    gaps = gaps[gaps > 0.01 * top_speed]  # windows at one nominal speed are one level
    step = float(np.median(gaps)) if gaps.size else top_speed / 5
    peaks = [float(np.max(w.arrays[f"{who}_spectrum_amplitude_m"])) * _MM for w in windows
             if f"{who}_spectrum_amplitude_m" in w.arrays]
    top = max(peaks) if peaks else 1.0
    return 2.5 * step / top if top > 0 else 1.0


def plot_cascade(windows: Sequence[WindowArrays], rig: Rig, *, who: str = "rotor",
                 freq_limit_hz: float | None = None) -> FigureData:
    """Full-spectrum cascade: one spectrum per window, rotor speed against signed frequency.

    Each window's spectrum is drawn at height ``speed_hz + amplitude_mm * scale`` (scale from
    :func:`cascade_scale_hz_per_mm`, written in the title), over the theory's whirl lines.

    Returns
    -------
    FigureData
        ``measured``: ``speed_hz`` per window, ``scale_hz_per_mm``, and per window
        ``<record>/window_<k>`` an (n, 2) array (frequency Hz, amplitude mm) of what was drawn;
        ``theory``: (whirl Hz, speed Hz) lines ``backward_rolling``, ``backward_slipping``,
        ``1x``.
    """
    with report_style():
        return _draw_cascade(windows, rig, who, freq_limit_hz)


def _draw_cascade(windows: Sequence[WindowArrays], rig: Rig, who: str,
                  freq_limit_hz: float | None) -> FigureData:
    usable = [w for w in windows if f"{who}_spectrum_freq_hz" in w.arrays]
    # run-up and coast-down on their own baselines, side by side (the hysteresis: the same
    # speed can whirl differently on the way up and on the way down)
    groups = [(d, [w for w in usable if w.direction == d]) for d in ("up", "down")]
    groups = [g for g in groups if g[1]]
    other = [w for w in usable if w.direction not in ("up", "down")]
    if other or not groups:
        groups = [("", usable)] if not groups else groups + [("", other)]
    fig, axes = new_figure(1, len(groups), width_in=5.0 + 4.0 * len(groups), height_in=5.5,
                           sharey=True)
    return _cascade_panels(fig, axes[0], groups, usable, rig, who, freq_limit_hz)


#: Panel titles of the cascade by sweep direction.
CASCADE_PANELS: dict[str, str] = {"up": "run-up", "down": "coast-down", "": "sweep unknown"}


def _cascade_panels(fig: Any, axes: Any, groups: list[tuple[str, list[WindowArrays]]],
                    usable: list[WindowArrays], rig: Rig, who: str,
                    freq_limit_hz: float | None) -> FigureData:
    notes: list[str] = []
    if not usable:
        notes.append(f"no {who} spectra in results.h5")
    speeds = np.array([w.speed_hz for w in usable], dtype=float)
    top_speed = float(np.nanmax(speeds)) * 1.05 if speeds.size else 1.0
    grid = np.linspace(0.0, top_speed, 801)
    lines_sw = whirl_theory_lines(rig, grid)
    if freq_limit_hz is None:
        roll = np.abs(lines_sw["backward_rolling"][:, 1])
        freq_limit_hz = 1.15 * max(top_speed, float(np.nanmax(roll, initial=0.0)),
                                   abs(float(np.nanmin(lines_sw["backward_slipping"][:, 1],
                                                       initial=0.0))), 5.0)
        freq_limit_hz = min(freq_limit_hz, rig.lowpass_hz)
    scale = cascade_scale_hz_per_mm(usable, who) if usable else 1.0
    measured: dict[str, np.ndarray] = {"speed_hz": speeds, "scale_hz_per_mm": np.array([scale])}
    theory: dict[str, np.ndarray] = {}
    labels = {**WHIRL_LABELS, "1x": "1X"}
    for ax, (direction, group) in zip(axes, groups, strict=True):
        areas = []  # under each spectrum, white over the grid: one collection for all
        for w in sorted(group, key=lambda w: w.speed_hz, reverse=True):
            f = np.asarray(w.arrays[f"{who}_spectrum_freq_hz"], dtype=float)
            a = np.asarray(w.arrays[f"{who}_spectrum_amplitude_m"], dtype=float) * _MM
            sel = np.abs(f) <= freq_limit_hz
            measured[w.key] = np.column_stack([f[sel], a[sel]])
            y = w.speed_hz + scale * a[sel]
            areas.append(np.concatenate([
                np.column_stack([f[sel], np.full(y.shape, w.speed_hz)]),
                np.column_stack([f[sel], y])[::-1]]))
            ax.plot(f[sel], y, color="black", linewidth=0.7, gid=f"measured:{w.key}",
                    zorder=4)
        measured[f"direction:{direction or 'unknown'}"] = np.array(
            sorted(w.speed_hz for w in group))
        if areas:
            from matplotlib.collections import PolyCollection

            ax.add_collection(PolyCollection(areas, facecolors="white", edgecolors="none",
                                             zorder=3), autolim=False)
        for i, (key, xy) in enumerate(lines_sw.items()):
            swapped = xy[:, ::-1].copy()
            theory[key] = swapped
            plot_theory_line(ax, swapped[:, 0], swapped[:, 1], label=labels[key],
                             gid=f"theory:{key}", zorder=5, **theory_line_style(i))
        ax.plot([], [], color="black", linewidth=0.7, label=f"measured {who} full spectrum")
        ax.axvline(0.0, color="0.5", linewidth=0.5)
        ax.set_xlim(-freq_limit_hz, freq_limit_hz)
        ax.set_ylim(0.0, top_speed + 3 * (scale * 0.4))
        last = ax is axes[-1]
        finish_axes(ax, xlabel="whirl frequency (Hz, backward < 0)",
                    ylabel=(f"rotor speed (Hz); spectrum: 1 mm = {scale:.3g} Hz"
                            if ax is axes[0] else ""), legend=last, legend_loc="outside")
        ax.set_title(CASCADE_PANELS[direction], fontsize="small")
    fig.suptitle(f"Full-spectrum cascade ({who}) - {rig.name}")
    return FigureData("cascade", fig, measured, theory, tuple(notes))


def plot_orbits(windows: Sequence[WindowArrays], rig: Rig) -> FigureData:
    """Orbits of chosen windows: rotor, stator, relative (with the clearance circle), in mm.

    The stator panel carries the accelerometers' noise floor (a circle of radius
    ``stator_noise_floor_mm``, when known); a stator orbit whose runout lies below it is
    drawn in grey: it is integrated noise, not motion. One legend for the figure, below the
    panels (never over an orbit).

    Returns
    -------
    FigureData
        ``measured``: ``<record>/window_<k>/<who>`` an (n, 2) array of (x, y) mm drawn,
        ``<record>/window_<k>/stator_below_floor`` (bool, 0-d); ``theory``: ``clearance``
        (the circle of radius C, mm) and ``<record>/window_<k>/noise_floor`` (circles).
    """
    with report_style():
        return _draw_orbits(windows, rig)


def _circle(radius: float) -> np.ndarray:
    phi = np.linspace(0.0, 2 * np.pi, 361)
    return np.column_stack([radius * np.cos(phi), radius * np.sin(phi)])


def precession(z: np.ndarray) -> str:
    """``"forward"`` when the orbit turns with the spin (counter-clockwise in the spin frame:
    its mean angular rate ``Im(conj(z) dz)`` is positive), else ``"backward"``."""
    z = np.asarray(z, dtype=complex)
    return "forward" if float(np.sum((np.conj(z[:-1]) * np.diff(z)).imag)) >= 0 else "backward"


def keyphasor_indices(n_samples: int, sample_rate_hz: float, speed_hz: float) -> np.ndarray:
    """Samples one revolution apart from the orbit's first (the shaft's angle at the window's
    start, which the gear carries: 60 teeth without a once-per-revolution mark, so the
    reference is the window's own start, not a fixed mark on the shaft)."""
    if not (sample_rate_hz > 0 and speed_hz > 0):
        return np.zeros(0, dtype=int)
    per_rev = sample_rate_hz / speed_hz
    return np.round(np.arange(0.0, n_samples - 0.5, per_rev)).astype(int)


def orbit_amplitude_mm(xy: np.ndarray, amplitude: str) -> float:
    """The orbit's size as the report gives it: 0-peak (the 99th percentile of the radius,
    as ``*_runout_mm``) or peak-to-peak (the widest extent over 180 directions)."""
    if amplitude == "pp":
        ang = np.linspace(0.0, np.pi, 180, endpoint=False)
        proj = xy @ np.vstack([np.cos(ang), np.sin(ang)])
        return float(np.max(proj.max(axis=0) - proj.min(axis=0)))
    return float(np.percentile(np.hypot(xy[:, 0], xy[:, 1]), 99))


def _mark_orbit(ax: Any, w: WindowArrays, who: str, xy: np.ndarray, colour: str,
                measured: dict[str, np.ndarray]) -> None:
    """The keyphasor-like dots (rotor orbit) and the precession arrow on one orbit."""
    if who == "rotor":
        fs = float(np.asarray(w.arrays.get("orbit_sample_rate_hz", np.nan)))
        idx = keyphasor_indices(len(xy), fs, w.speed_hz)
        if idx.size:
            ax.plot(xy[idx, 0], xy[idx, 1], linestyle="none", marker="o", markersize=3.5,
                    markerfacecolor="white", markeredgecolor=colour, zorder=5,
                    gid=f"keyphasor:{w.key}", label="once per revolution (gear angle "
                    "at the window's start)")
            measured[f"{w.key}/keyphasor"] = xy[idx]
    if len(xy) > 8:
        # from the right-most point along the path for a tenth of the orbit's size: the
        # arrow points up (forward, anticlockwise) or down (backward)
        k = int(np.argmax(xy[:, 0]))
        k = min(k, len(xy) - 2)
        size = float(np.ptp(xy[:, 0]) + np.ptp(xy[:, 1])) / 2
        step = np.hypot(*(xy[k + 1:] - xy[k]).T)
        far = np.flatnonzero(step >= 0.1 * size)
        j = k + 1 + (int(far[0]) if far.size else len(step) - 1)
        if j != k and j < len(xy):
            ax.annotate("", xy=(xy[j, 0], xy[j, 1]), xytext=(xy[k, 0], xy[k, 1]),
                        arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 1.2,
                                    "mutation_scale": 12}, zorder=6,
                        gid=f"precession:{w.key}/{who}")


def _draw_orbits(windows: Sequence[WindowArrays], rig: Rig) -> FigureData:
    n = max(len(windows), 1)
    fig, axes = new_figure(n, 3, width_in=7.5, height_in=2.5 * n + 1.0)
    c_mm = rig.clearance_m * _MM
    circle = _circle(c_mm)
    measured: dict[str, np.ndarray] = {}
    theory: dict[str, np.ndarray] = {"clearance": circle}
    notes: list[str] = [] if windows else ["no windows chosen"]
    for i, w in enumerate(windows):
        floor = w.values.get("stator_noise_floor_mm", np.nan)
        runout = w.values.get("stator_runout_mm", np.nan)
        noise = bool(np.isfinite(floor) and np.isfinite(runout) and runout <= floor)
        senses: dict[str, str] = {}
        for j, who in enumerate(("rotor", "stator", "relative")):
            ax = axes[i, j]
            z = w.arrays.get(f"{who}_orbit_m")
            grey = who == "stator" and noise
            if z is None:
                ax.text(0.5, 0.5, f"no {who} orbit", transform=ax.transAxes, ha="center")
                notes.append(f"{w.key}: no {who} orbit")
            else:
                xy = np.column_stack([np.real(z), np.imag(z)]) * _MM
                measured[f"{w.key}/{who}"] = xy
                colour = BELOW_FLOOR_COLOR if grey else "black"
                ax.plot(xy[:, 0], xy[:, 1], color=colour, linewidth=0.6,
                        gid=f"measured:{w.key}/{who}",
                        label="orbit below the noise floor (grey): noise" if grey else "orbit")
                _mark_orbit(ax, w, who, xy, colour, measured)
                sense = precession(z)
                size = orbit_amplitude_mm(xy, rig.report_amplitude)
                measured[f"{w.key}/{who}/precession"] = np.asarray(sense)
                measured[f"{w.key}/{who}/amplitude_mm"] = np.asarray(size)
                unit = "pp" if rig.report_amplitude == "pp" else "0-pk"
                senses[who] = f"{sense}, {size:.3g} mm {unit}"
            if who == "stator" and np.isfinite(floor):
                ring = _circle(floor)
                theory[f"{w.key}/noise_floor"] = ring
                ax.plot(ring[:, 0], ring[:, 1], color="0.45", linewidth=0.9,
                        linestyle=(0, (2, 2)), gid=f"theory:{w.key}/noise_floor",
                        label="accelerometer noise floor (radius)")
            if who == "relative":
                ax.plot(circle[:, 0], circle[:, 1], gid="theory:clearance",
                        label="clearance C", **theory_line_style(0))
            ax.set_aspect("equal", adjustable="datalim")
            head = (f"{w.record} ({w.speed_hz:.2f} Hz, "
                    f"{REGIME_LABELS.get(w.regime, w.regime or 'unclassified')})")
            finish_axes(ax, xlabel="x (mm)", ylabel="y (mm)" if j == 0 else "", legend=False)
            what = f"{who}" + (" (noise)" if grey else "")
            if who in senses:
                what += f": {senses[who]}"
            # the window's name on a line of its own above the row (it is wider than a panel)
            ax.set_title((f"{head}\n" if j == 0 else "") + what, fontsize="small",
                         loc="left" if j == 0 else "center")
        measured[f"{w.key}/stator_below_floor"] = np.asarray(noise)
    _figure_legend(fig, axes, c_mm)
    fig.suptitle(f"Orbits (spin frame, x towards y) - {rig.name}")
    return FigureData("orbits", fig, measured, theory, tuple(notes))


def _figure_legend(fig: Any, axes: Any, c_mm: float) -> None:
    """One legend below the panels, entries without duplicates."""
    seen: dict[str, Any] = {}
    for ax in axes.ravel():
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab == "clearance C":
                lab = f"clearance C = {c_mm:.3g} mm"
            if lab and not lab.startswith("_") and lab not in seen:
                seen[lab] = h
    if seen:
        fig.legend(list(seen.values()), list(seen.keys()), loc="outside lower center",
                   ncols=min(len(seen), 3), fontsize="small", frameon=False)

"""What the report's figures share: the figure record, markers per regime, bands, saving.

Every figure function returns a :class:`FigureData`: the matplotlib figure plus the arrays it
plotted (``measured``) and the theory lines it drew (``theory``), so tests and users can check
what a figure shows without reading pixels. Artists that carry data have a ``gid``
(``"measured:<series>"`` or ``"theory:<line>"``) for the same purpose.

matplotlib is imported inside the functions (Agg backend, no import side effects).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rubexp.record import REGIMES

__all__ = [
    "FigureData",
    "REGIME_LABELS",
    "REGIME_MARKERS",
    "DIRECTION_FILL",
    "new_figure",
    "report_style",
    "paused_gc",
    "theory_line_style",
    "save_figure",
    "contiguous_bands",
    "shade_bands",
    "finish_axes",
    "plot_theory_line",
    "place_legend",
    "legend_overlap",
    "clear_top",
    "frame_runs",
    "DIRECTION_MARKER",
    "BELOW_FLOOR_COLOR",
]

#: Regime names for people.
REGIME_LABELS: dict[str, str] = {
    "no_rub": "no rub",
    "partial_rub": "partial rub",
    "forward_whirl": "forward whirl",
    "backward_rolling": "backward rolling",
    "backward_slipping": "backward slipping",
}
#: One marker shape per regime: the regimes stay apart in black-and-white print.
REGIME_MARKERS: dict[str, str] = {
    "no_rub": "o",
    "partial_rub": "v",
    "forward_whirl": "^",
    "backward_rolling": "s",
    "backward_slipping": "D",
}
#: Run-up filled markers, coast-down open markers (readable without colour).
DIRECTION_FILL: dict[str, str] = {"up": "full", "down": "none", "": "full"}
#: Marker size and drawing order by sweep direction: the coast-down's open marker is larger
#: and drawn above, so that where both sweeps give the same value it rings the run-up's
#: filled one instead of hiding under it.
DIRECTION_MARKER: dict[str, dict[str, float]] = {
    "up": {"markersize": 4.5, "zorder": 3.0},
    "down": {"markersize": 8.0, "zorder": 3.5},
    "": {"markersize": 4.5, "zorder": 3.0},
}
#: Colour of measured values that lie below the noise floor (noise, not motion).
BELOW_FLOOR_COLOR = "0.65"
#: Hatches for the theory's regime bands (grey in print, still told apart by hatch).
REGIME_HATCH: dict[str, str] = {
    "no_rub": "",
    "partial_rub": "..",
    "forward_whirl": "\\\\",
    "backward_rolling": "//",
    "backward_slipping": "xx",
}


@dataclass(frozen=True, eq=False)
class FigureData:
    """A drawn figure and the data behind it.

    Attributes
    ----------
    name : str
        Figure name (``whirl``, ``runout``, ``cascade``, ``orbits``, ``theory``).
    figure : matplotlib.figure.Figure
        The figure (Agg canvas).
    measured : dict of str to ndarray
        Arrays plotted from the results, by series (e.g. ``"speed_hz"``, ``"whirl_hz"``).
    theory : dict of str to ndarray
        Theory lines drawn, each an ``(n, 2)`` array of (x, y) in the axes' units.
    notes : tuple of str
        What was left out and why (e.g. no eccentricity known: no eccentricity band).
    """

    name: str
    figure: Any
    measured: dict[str, np.ndarray] = field(default_factory=dict)
    theory: dict[str, np.ndarray] = field(default_factory=dict)
    notes: tuple[str, ...] = ()


@contextlib.contextmanager
def report_style() -> Iterator[None]:
    """matplotlib rcParams of the shared style (:data:`rubexp.report.style.RC`) in a block."""
    import matplotlib

    from rubexp.report.style import RC

    with matplotlib.rc_context(RC):  # type: ignore[arg-type]  # RC keys are valid rc names
        yield


@contextlib.contextmanager
def paused_gc() -> Iterator[None]:
    """Python's cyclic garbage collector off in a block, as it was after it.

    Drawing a figure allocates a hundred thousand small objects (artists, transforms, text
    layouts), and each few hundred set off a collection that walks every object tracked:
    about 5 % of a report's CPU, for no garbage, as a figure's cycles are only freed once
    it is cleared (after the block). Reference counting still frees everything else at once.
    """
    import gc

    was_on = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_on:
            gc.enable()


def new_figure(nrows: int = 1, ncols: int = 1, *, width_in: float = 7.0,
               height_in: float = 4.5, **kwargs: Any) -> tuple[Any, Any]:
    """A new figure on an Agg canvas (not registered with pyplot) and its axes (2-d array).

    Call inside :func:`report_style` so that text drawn later gets the shared style too.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    with report_style():
        fig = Figure(figsize=(width_in, height_in), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(nrows, ncols, squeeze=False, **kwargs)
    return fig, axes


def save_figure(fig: Any, out_dir: str | Path, name: str, *, dpi: float = 150.0,
                formats: Sequence[str] = ("png", "pdf")) -> tuple[Path, ...]:
    """Save ``name.<ext>`` in ``out_dir`` atomically for each of ``formats`` (in that order);
    return their paths."""
    from matplotlib.layout_engine import PlaceHolderLayoutEngine

    from rubexp.atomic import atomic_path

    out = Path(out_dir)
    paths = []
    rasterize_dense(fig)
    with report_style():
        engine = fig.get_layout_engine()
        if engine is not None and not isinstance(engine, PlaceHolderLayoutEngine):
            # the layout solved once, at the PNG's resolution (as savefig would), and the
            # engine then removed: a figure with any engine (even "none") is drawn twice by
            # each savefig, once to lay it out; without, each format is one pass (21 % less)
            dpi0 = fig.dpi
            fig.set_dpi(dpi)
            engine.execute(fig)
            fig.set_dpi(dpi0)
        fig.set_layout_engine(None)
        for ext in formats:
            path = out / f"{name}.{ext}"
            with atomic_path(path) as tmp:
                # vector formats embed their rasterized (dense) artists at print resolution;
                # no creation date in a PDF: the same inputs give the same bytes
                if ext == "png":  # zlib level 3: a third faster than 6, files no larger
                    fig.savefig(tmp, format=ext, dpi=dpi, pil_kwargs={"compress_level": 3})
                else:
                    fig.savefig(tmp, format=ext, dpi=max(dpi, PDF_DPI),
                                metadata={"CreationDate": None})
            paths.append(path)
    return tuple(paths)


#: Measured data of more points than this in one panel are rasterized in vector formats
#: (PDF): an orbit of a 2 s window holds 10 000 points and a cascade 74 spectra of a
#: thousand, which a PDF viewer redraws slowly, with nothing to gain from zooming in.
DENSE_POINTS = 5000
#: Resolution of the rasterized artists in a PDF (print quality).
PDF_DPI = 300.0


def rasterize_dense(fig: Any, min_points: int = DENSE_POINTS) -> int:
    """Mark the measured data (artists whose ``gid`` starts with ``measured``) of each panel
    of ``fig`` holding more than ``min_points`` points as rasterized: vector output only;
    text, axes, theory curves and sparse data stay vectors. Returns how many were marked."""
    def size(art: Any) -> int:
        if hasattr(art, "get_xdata"):
            return len(art.get_xdata())
        return sum(len(p.vertices) for p in art.get_paths())

    n = 0
    for ax in fig.get_axes():
        dense = [a for a in (*ax.lines, *ax.collections)
                 if str(a.get_gid() or "").startswith("measured")]
        if sum(size(a) for a in dense) > min_points:
            for a in dense:
                a.set_rasterized(True)
            n += len(dense)
    return n


def theory_line_style(i: int) -> dict[str, Any]:
    """Plot keywords of theory line ``i``: the shared series colour and dash, no markers."""
    from rubexp.report.style import series

    s = series(i + 1)  # series 0 (black, solid) is left to the measured points
    return {"color": s.color, "linestyle": s.linestyle, "linewidth": 1.3}


def contiguous_bands(x: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """``(x_low, x_high)`` of each run of True in ``mask`` over the sorted grid ``x``."""
    x = np.asarray(x, dtype=float)
    m = np.asarray(mask, dtype=bool)
    bands = []
    i = 0
    while i < m.size:
        if m[i]:
            j = i
            while j + 1 < m.size and m[j + 1]:
                j += 1
            bands.append((float(x[i]), float(x[j])))
            i = j + 1
        else:
            i += 1
    return bands


def shade_bands(ax: Any, speed_hz: np.ndarray, possible: Mapping[str, np.ndarray],
                regimes: Sequence[str] = REGIMES, *, vertical: bool = True
                ) -> dict[str, list[tuple[float, float]]]:
    """Shade the rotor-speed bands where the theory allows each regime (hatched, light grey).

    Returns the bands drawn, by regime. ``vertical`` spans along x (speed on x), otherwise
    along y (speed on y).
    """
    drawn: dict[str, list[tuple[float, float]]] = {}
    for k, reg in enumerate(r for r in regimes if r in possible and r != "no_rub"):
        bands = contiguous_bands(speed_hz, possible[reg])
        drawn[reg] = bands
        for i, (lo, hi) in enumerate(bands):
            kw = dict(facecolor=(0.5, 0.5, 0.5, 0.08 + 0.04 * k), edgecolor=(0.4, 0.4, 0.4, 0.5),
                      hatch=REGIME_HATCH.get(reg, ""), linewidth=0.0, zorder=0,
                      label=f"theory: {REGIME_LABELS[reg]} possible" if i == 0 else None,
                      gid=f"band:{reg}")
            (ax.axvspan if vertical else ax.axhspan)(lo, hi, **kw)
    return drawn


def finish_axes(ax: Any, *, xlabel: str, ylabel: str, title: str | None = None,
                rig_name: str = "", legend: bool = True, legend_loc: str = "best") -> None:
    """Labels with units, the title ``"<title> - <rig name>"``, a legend without duplicates.

    ``legend_loc="outside"`` puts the legend right of the axes (never over the data).
    """
    from rubexp.report import style

    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        style.title(ax, title, rig_name)
    if legend:
        handles, labels = ax.get_legend_handles_labels()
        seen: dict[str, Any] = {}
        for h, lab in zip(handles, labels, strict=True):
            if lab and not lab.startswith("_") and lab not in seen:
                seen[lab] = h
        if seen:
            if legend_loc == "outside":
                ax.legend(list(seen.values()), list(seen.keys()), loc="upper left",
                          bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
            else:
                ax.legend(list(seen.values()), list(seen.keys()), loc=legend_loc,
                          fontsize="small", framealpha=0.85)


def plot_theory_line(ax: Any, x: np.ndarray, y: np.ndarray, *, label: str, gid: str,
                     **style: Any) -> Any:
    """Draw a theory line only when it has a finite point, x and y (else nothing, and no
    legend entry for a line that is not there); returns the line or None."""
    xx, yy = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if not (np.isfinite(xx) & np.isfinite(yy)).any():
        return None
    kw = {"zorder": 2, **style}
    (line,) = ax.plot(xx, yy, label=label, gid=gid, **kw)
    return line


#: Headroom above the highest value the axes must show, and the band around the top edge in
#: which no theory line may run (a line there sits on the frame: half of it is cut off in the
#: PNG and all of it in the PDF) over more than FRAME_RUN of the x range (a line that crosses
#: the edge, as a resonance does, passes the band in a sliver of x).
TOP_HEADROOM = 1.12
FRAME_BAND = 0.04
FRAME_RUN = 0.02


def frame_runs(xy: np.ndarray, top: float, *, band: float = FRAME_BAND
               ) -> list[tuple[float, float]]:
    """The x extents over which a line runs within ``band`` of ``top`` (relative)."""
    a = np.asarray(xy, dtype=float)
    if a.ndim != 2 or len(a) == 0:
        return []
    x, y = a[:, 0], a[:, 1]
    near = np.isfinite(y) & (np.abs(y - top) <= band * top)
    return contiguous_bands(x, near)


def clear_top(data_top: float, lines: Sequence[np.ndarray], *, bounded: float = 2.5) -> float:
    """The upper y limit: the data with headroom, raised over every theory line that stays
    below ``bounded`` times the data (the others run off the top, across the frame, as a
    resonance does), and never where a line runs along the frame.

    Parameters
    ----------
    data_top : float
        The highest value that must show (measured points, the clearance, ...).
    lines : sequence of (n, 2) arrays
        Theory lines as drawn (x, y); NaN where a line does not apply.
    bounded : float
        Lines whose highest finite value is within this factor of ``data_top`` are shown
        whole.
    """
    top = TOP_HEADROOM * max(float(data_top), 1e-12)
    arrays = [np.asarray(xy, dtype=float) for xy in lines if len(xy)]
    xs = np.concatenate([a[:, 0] for a in arrays]) if arrays else np.zeros(1)
    span = float(np.nanmax(xs) - np.nanmin(xs)) or 1.0
    for a in arrays:
        fin = a[:, 1][np.isfinite(a[:, 1])]
        if fin.size and fin.max() <= bounded * data_top:
            top = max(top, TOP_HEADROOM * float(fin.max()))
    for _ in range(8):  # a line running along the top edge: lift the edge over it
        raise_to = top
        for a in arrays:
            for lo, hi in frame_runs(a, top):
                if hi - lo >= FRAME_RUN * span:
                    sel = (a[:, 0] >= lo) & (a[:, 0] <= hi)
                    raise_to = max(raise_to, TOP_HEADROOM * float(np.nanmax(a[sel, 1])))
        if raise_to == top:
            break
        top = raise_to
    return top


#: Where :func:`place_legend` may put a legend inside the axes, in order of preference.
LEGEND_PLACES: tuple[str, ...] = ("upper right", "upper left", "lower right", "lower left",
                                  "upper center", "lower center", "center right",
                                  "center left")


def _curve_points(ax: Any, step_px: float = 2.0) -> np.ndarray:
    """The drawn lines of ``ax`` as points every ``step_px`` pixels (display coordinates):
    a steep segment between two vertices counts as much as its length, not as its ends."""
    pts = []
    box = ax.get_window_extent()
    lo = np.array([box.x0, box.y0]) - 4 * step_px
    hi = np.array([box.x1, box.y1]) + 4 * step_px
    for ln in ax.get_lines():
        if not ln.get_visible() or len(ln.get_xydata()) < 2:
            continue
        with np.errstate(invalid="ignore", over="ignore"):
            xy = ax.transData.transform(np.asarray(ln.get_xydata(), dtype=float))
        # what lies beyond the axes is held just outside them (no legend sits there): the
        # points needed stay of the axes' size, whatever a resonance reaches
        xy = np.where(np.isfinite(xy), np.clip(xy, lo, hi), np.nan)
        for seg in np.split(xy, np.flatnonzero(~np.isfinite(xy).all(axis=1))):
            seg = seg[np.isfinite(seg).all(axis=1)]
            if len(seg) < 2:
                pts.append(seg)
                continue
            d = np.hypot(*np.diff(seg, axis=0).T)
            s = np.concatenate([[0.0], np.cumsum(d)])
            t = np.arange(0.0, s[-1] + step_px, step_px)
            pts.append(np.column_stack([np.interp(t, s, seg[:, 0]), np.interp(t, s, seg[:, 1])]))
    return np.concatenate(pts) if pts else np.zeros((0, 2))


def legend_overlap(ax: Any, legend: Any | None = None) -> int:
    """How many points of the axes' drawn lines (every 2 pixels) lie under its legend."""
    leg = legend if legend is not None else ax.get_legend()
    if leg is None:
        return 0
    renderer = ax.figure.canvas.get_renderer()
    box = leg.get_window_extent(renderer)
    pts = _curve_points(ax)
    return int(np.count_nonzero((pts[:, 0] >= box.x0) & (pts[:, 0] <= box.x1)
                                & (pts[:, 1] >= box.y0) & (pts[:, 1] <= box.y1)))


def place_legend(ax: Any, **kwargs: Any) -> Any:
    """A legend inside the axes where it covers the fewest points of the drawn lines
    (matplotlib's ``"best"`` weighs only the lines' vertices, so a steep resonance between
    two vertices may run under it)."""
    # no draw first: before the layout the axes and its legend are placed alike, so the
    # count ranks the places as it would after
    best, best_n = None, None
    for loc in LEGEND_PLACES:
        leg = ax.legend(loc=loc, **kwargs)
        n = legend_overlap(ax, leg)
        if best_n is None or n < best_n:
            best, best_n = loc, n
        if n == 0:
            break
    return ax.legend(loc=best, **kwargs)

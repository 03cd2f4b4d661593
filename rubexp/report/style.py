"""One figure style for every rubexp figure.

Readable in black and white: each series has its own line style and marker, not only a colour;
axis labels carry units; titles carry the rig name. Figures are made with
:class:`matplotlib.figure.Figure` on the Agg canvas (no pyplot, no global backend switch), and
matplotlib is imported only when a figure is made.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["SeriesStyle", "SERIES", "HATCHES", "RC", "apply_style", "use", "series",
           "new_figure", "title", "save_figure", "FIGURE_FORMATS", "REPORT_FORMATS",
           "DEFAULT_REPORT_FORMATS", "report_formats"]

#: File formats written by :func:`save_figure`.
FIGURE_FORMATS: tuple[str, ...] = ("png", "pdf")

#: File formats a run's report may write its figures in, PNG first: ``summary.html`` shows
#: the PNGs, so every report has them; the PDFs (a paper's figures) are written on request.
REPORT_FORMATS: tuple[str, ...] = ("png", "pdf")
#: The formats of a report when none are asked for: what is looked at on screen.
DEFAULT_REPORT_FORMATS: tuple[str, ...] = ("png",)


def report_formats(formats: Iterable[str] | str | bool | None) -> tuple[str, ...]:
    """The figure formats of a report, validated, in :data:`REPORT_FORMATS` order with PNG
    always among them (None, True or an empty selection: :data:`DEFAULT_REPORT_FORMATS`).

    Raises
    ------
    SettingsError
        For a format other than those of :data:`REPORT_FORMATS`.
    """
    from rubexp._validate import SettingsError, check_option

    if formats is None or isinstance(formats, bool):
        return DEFAULT_REPORT_FORMATS
    names = [formats] if isinstance(formats, str) else list(formats)
    flat = {str(n).strip().lower().lstrip(".") for item in names for n in str(item).split(",")
            if str(n).strip()}
    for n in sorted(flat):
        check_option(n, REPORT_FORMATS, "formats", error=SettingsError)
    return tuple(f for f in REPORT_FORMATS if f in flat or f == "png")


@dataclass(frozen=True)
class SeriesStyle:
    """Line style of one series: colour (colour-blind safe), dash pattern and marker."""

    color: str
    linestyle: str
    marker: str

    def kwargs(self, markevery: int | float | None = 0.08) -> dict[str, Any]:
        """Keyword arguments for ``Axes.plot``."""
        return {"color": self.color, "linestyle": self.linestyle, "marker": self.marker,
                "markevery": markevery, "markersize": 4.5, "linewidth": 1.4,
                "markerfacecolor": "white"}


# Okabe-Ito colours, each paired with a distinct dash and marker
SERIES: tuple[SeriesStyle, ...] = (
    SeriesStyle("#000000", "-", "o"),
    SeriesStyle("#0072B2", "--", "s"),
    SeriesStyle("#D55E00", "-.", "^"),
    SeriesStyle("#009E73", ":", "D"),
    SeriesStyle("#CC79A7", (0, (5, 1, 1, 1, 1, 1)), "v"),  # type: ignore[arg-type]
    SeriesStyle("#E69F00", (0, (8, 2)), "x"),  # type: ignore[arg-type]
)

#: Hatches for shaded bands (regimes), in the same order as the series.
HATCHES: tuple[str, ...] = ("", "//", "\\\\", "xx", "..", "++")

#: rcParams applied to every figure.
RC: dict[str, Any] = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "axes.grid": True,
    "grid.color": "0.85",
    "grid.linewidth": 0.6,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "savefig.dpi": 150,
    "figure.dpi": 100,
    # Type 3 glyphs: text stays text, and saving is ~5x faster than subsetting TrueType (42)
    "pdf.fonttype": 3,
}


def apply_style() -> None:
    """Apply :data:`RC` to matplotlib's global rcParams (for code that builds its own figures).

    Called explicitly, never at import.
    """
    import matplotlib

    matplotlib.rcParams.update(RC)  # type: ignore[arg-type]  # RC keys are valid rc names


#: Alias of :func:`apply_style`.
use = apply_style


def series(i: int) -> SeriesStyle:
    """The style of series number ``i`` (cycles)."""
    return SERIES[i % len(SERIES)]


def new_figure(width_in: float = 6.0, height_in: float = 3.8) -> tuple[Figure, Axes]:
    """A new Agg-backed figure with one axes, in the rubexp style."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    with matplotlib.rc_context(RC):  # type: ignore[arg-type]
        fig = Figure(figsize=(width_in, height_in), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
    _apply_axes_style(ax)
    return fig, ax


def _apply_axes_style(ax: Axes) -> None:
    ax.grid(True, color=RC["grid.color"], linewidth=RC["grid.linewidth"])
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    ax.tick_params(labelsize=RC["font.size"])
    ax.xaxis.label.set_fontsize(RC["axes.labelsize"])
    ax.yaxis.label.set_fontsize(RC["axes.labelsize"])


def title(ax: Axes, what: str, rig_name: str) -> None:
    """Set the title ``"<what> - <rig name>"``."""
    ax.set_title(f"{what} - {rig_name}", fontsize=RC["axes.titlesize"])


def save_figure(fig: Figure, directory: str | Path, name: str,
                formats: tuple[str, ...] = FIGURE_FORMATS) -> list[Path]:
    """Write ``fig`` as ``<directory>/<name>.<fmt>`` for each format; returns the paths."""
    import matplotlib

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    with matplotlib.rc_context(RC):  # type: ignore[arg-type]
        for fmt in formats:
            p = out / f"{name}.{fmt}"
            fig.savefig(p, format=fmt)
            paths.append(p)
    return paths

"""The theory-vs-experiment report of one run, drawn from its :class:`~rubexp.results.RunResults`.

:func:`make_report` reads nothing but the results object (it never processes): it draws each
figure in PNG and PDF, compares the measured regime transitions with the theory's and writes a
self-contained ``summary.html`` (figures embedded as PNG, warnings and failures listed), all
under ``<results>/report/``, and last ``manifest.json`` with the size and hash of every file
and the inputs each figure was drawn from. :func:`report_staleness` says whether a report on
disk is whole and drawn from these results; a report cut short by a kill is redrawn.
"""

from __future__ import annotations

import base64
import dataclasses
import hashlib
import html
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import pandas as pd

import rubexp
from rubexp.report.fig_common import FigureData, save_figure
from rubexp.report.figures import FIGURE_NEEDS, ReportInputs, draw_figure, resolve_figures
from rubexp.results import RunResults, file_digest, read_json, write_json
from rubexp.rig import Rig

__all__ = ["ReportResult", "make_report", "report_staleness", "render_summary_html",
           "TABLE_COLUMNS", "REPORT_DIR", "MANIFEST"]

REPORT_DIR = "report"
MANIFEST = "manifest.json"
#: Columns of the results table shown in the summary (those present).
TABLE_COLUMNS: tuple[str, ...] = (
    "record", "window", "sweep_direction", "speed_hz", "whirl_hz", "regime", "confidence",
    "rotor_runout_mm", "stator_runout_mm", "relative_runout_mm",
)


@dataclass(frozen=True)
class ReportResult:
    """What :func:`make_report` wrote.

    Attributes
    ----------
    report_dir : str
        The report folder (``<results>/report``).
    status : {"written", "failed"}
        ``failed`` when there were no results to draw (``message`` says why).
    figures : dict
        ``{name: (png path, pdf path)}`` of the figures drawn now.
    summary_html, transitions_csv : str or None
        The summary page and the measured-vs-predicted transition table.
    message : str
    notes : tuple of str
        What figures left out and why.
    figure_data : dict
        ``{name: FigureData}`` when ``keep_figures=True`` (else empty).
    """

    report_dir: str
    status: Literal["written", "failed"]
    figures: dict[str, tuple[str, str]] = field(default_factory=dict)
    summary_html: str | None = None
    transitions_csv: str | None = None
    message: str = ""
    notes: tuple[str, ...] = ()
    figure_data: dict[str, FigureData] = field(default_factory=dict, compare=False, repr=False)


def run_rig(results: RunResults) -> Rig:
    """The rig the results were made with (from their provenance)."""
    from rubexp.rig import _rig_from_tables

    params = results.provenance.get("rig_parameters")
    if not isinstance(params, Mapping):
        from rubexp.results import ResultsError

        raise ResultsError("no rig in the provenance", source=results.out_dir,
                           field="provenance.json")
    return _rig_from_tables(dict(params), f"{results.out_dir}/provenance.json")


def _theory_rig(results: RunResults, rig: Rig) -> tuple[Rig, float | None, str]:
    ecc = results.eccentricity or {}
    value = ecc.get("eccentricity_mm")
    if isinstance(value, (int, float)) and math.isfinite(value) and value >= 0:
        try:
            fitted = dataclasses.replace(rig, eccentricity_m=float(value) * 1e-3)
        except rubexp.RubexpError:  # outside the physical range: not used for theory
            pass
        else:
            return fitted, float(value) * 1e-3, str(ecc.get("source", "results"))
    if rig.eccentricity_m is not None:
        return rig, rig.eccentricity_m, "rig"
    return rig, None, "none"


def _results_id(results: RunResults) -> str:
    """What a figure drawn from these results depends on: their fingerprint and files."""
    prov = results.provenance
    blob = json.dumps({"fingerprint": prov.get("fingerprint"), "files": prov.get("files")},
                      sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def _figure_key(name: str, results: RunResults, rig: Rig, dpi: float) -> str:
    """The inputs of figure ``name``: the rig alone for ``theory``, else the results."""
    base = {"figure": name, "dpi": dpi, "version": rubexp.__version__}
    if name == "theory":
        base["rig"] = rig.to_dict()
    else:
        base["results"] = _results_id(results)
    return hashlib.sha256(json.dumps(base, sort_keys=True, default=str).encode()).hexdigest()


def _drawable(results: RunResults) -> tuple[str, ...]:
    have = set(results.outputs)
    return tuple(n for n in resolve_figures(None) if set(FIGURE_NEEDS[n]) <= have)


def report_staleness(results: RunResults, figures: Iterable[str] | str | None = None,
                     *, dpi: float = 150.0) -> str | None:
    """Why the report on disk is not whole and drawn from ``results``, or None when it is."""
    report_dir = Path(results.out_dir) / REPORT_DIR
    man = read_json(report_dir / MANIFEST)
    if man is None:
        return "no report yet"
    try:
        rig = run_rig(results)
    except rubexp.RubexpError as exc:
        return str(exc)
    names = _drawable(results) if figures is None else resolve_figures(figures)
    have = man.get("figures", {})
    for name in names:
        entry = have.get(name)
        if not isinstance(entry, Mapping) or entry.get("key") != _figure_key(
                name, results, rig, dpi):
            return f"figure {name} not drawn from these results"
    if man.get("results_id") != _results_id(results):
        return "summary not drawn from these results"
    for rel, want in man.get("files", {}).items():
        p = report_dir / rel
        if not p.is_file() or file_digest(p) != want:
            return f"{rel} missing or changed"
    return None


def make_report(
    results: RunResults,
    figures: Iterable[str] | str | None = None,
    *,
    records: Sequence[str] | None = None,
    dpi: float = 150.0,
    keep_figures: bool = False,
    redraw: bool = False,
) -> ReportResult:
    """Write the report of ``results`` under ``<results>/report/``.

    Parameters
    ----------
    results : RunResults
        From :func:`rubexp.process_run` or :func:`rubexp.read_results`.
    figures : str or iterable of str, optional
        Figures to draw among ``whirl``, ``runout``, ``cascade``, ``orbits``, ``theory``
        (default: all that the results' outputs allow). Figures already on disk and drawn
        from the same inputs are kept, not drawn again; the summary shows every fresh one.
    records : sequence of str, optional
        Records for the orbit figure (default one per regime found).
    dpi : float
        PNG resolution.
    keep_figures : bool
        Return the drawn :class:`FigureData` in ``figure_data`` (for checks); every asked
        figure is then drawn.
    redraw : bool
        Draw every asked figure even when a fresh one is on disk (``--force``).

    Returns
    -------
    ReportResult

    Raises
    ------
    RubexpError
        For an unknown figure name or record name.
    """
    report_dir = Path(results.out_dir) / REPORT_DIR
    if results.status == "failed":
        return ReportResult(str(report_dir), "failed", message=results.message)
    rig = run_rig(results)
    theory_rig, ecc_m, ecc_source = _theory_rig(results, rig)
    asked = _drawable(results) if figures is None else resolve_figures(figures)
    notes: list[str] = []
    have = set(results.outputs)
    for name in asked:
        missing = [o for o in FIGURE_NEEDS[name] if o not in have]
        if missing:
            notes.append(f"{name}: not drawn, the results lack {', '.join(missing)}")
    table = results.table
    inputs = ReportInputs(theory_rig, table, results.arrays, ecc_m, tuple(records or ()))
    man = read_json(report_dir / MANIFEST) or {}
    old_figs: dict[str, Any] = dict(man.get("figures", {})) if isinstance(
        man.get("figures"), Mapping) else {}
    fig_entries: dict[str, Any] = {}
    paths: dict[str, tuple[str, str]] = {}
    kept: dict[str, FigureData] = {}
    for name in resolve_figures(None):
        key = _figure_key(name, results, rig, dpi)
        drawable = set(FIGURE_NEEDS[name]) <= have
        old = old_figs.get(name)
        fresh = (isinstance(old, Mapping) and old.get("key") == key and all(
            (report_dir / f"{name}.{ext}").is_file()
            and file_digest(report_dir / f"{name}.{ext}") == old.get(ext)
            for ext in ("png", "pdf")))
        redo = keep_figures or redraw or not fresh or (name == "orbits" and bool(records))
        if name in asked and drawable and redo:
            if name != "theory" and table.empty:
                notes.append(f"{name}: no results to draw")
                continue
            data = draw_figure(name, inputs)
            png, pdf = save_figure(data.figure, report_dir, name, dpi=dpi)
            paths[name] = (str(png), str(pdf))
            notes.extend(f"{name}: {n}" for n in data.notes)
            fig_entries[name] = {"key": key, "png": file_digest(png), "pdf": file_digest(pdf)}
            if keep_figures:
                kept[name] = data
            else:
                data.figure.clear()
        elif fresh and drawable:
            fig_entries[name] = old
    trans_table, trans_csv = _transition_table(theory_rig, results, report_dir)
    pngs = {n: (report_dir / f"{n}.png").read_bytes() for n in resolve_figures(None)
            if n in fig_entries}
    page = render_summary_html(rig, results, trans_table, pngs, ecc_m, ecc_source, notes)
    from rubexp.atomic import atomic_path

    summary = report_dir / "summary.html"
    with atomic_path(summary) as tmp:
        tmp.write_text(page, encoding="utf-8")
    files = {f"{n}.{ext}": fig_entries[n][ext] for n in fig_entries for ext in ("png", "pdf")}
    files["summary.html"] = file_digest(summary)
    for extra in ("transitions.csv", "transitions.json"):
        if (report_dir / extra).is_file() and trans_csv is not None:
            files[extra] = file_digest(report_dir / extra)
    write_json(report_dir / MANIFEST, {"rubexp_version": rubexp.__version__,
                                       "results_id": _results_id(results),
                                       "figures": fig_entries, "files": files})
    return ReportResult(str(report_dir), "written", paths, str(summary), trans_csv,
                        f"{len(paths)} figure(s) drawn, {len(fig_entries)} in the summary",
                        tuple(notes), kept)


def _transition_table(rig: Rig, results: RunResults, report_dir: Path
                      ) -> tuple[pd.DataFrame | None, str | None]:
    """Measured against predicted transitions; written as transitions.csv and .json."""
    from rubexp import theory
    from rubexp.analysis.transitions import transition_table
    from rubexp.atomic import atomic_path

    measured = results.transitions
    if measured is None:
        return None, None
    predicted = theory.transitions(rig).to_dict()
    table = transition_table(measured, predicted)
    path = report_dir / "transitions.csv"
    with atomic_path(path) as tmp:
        table.to_csv(tmp, index=False, float_format="%.6g")
    with atomic_path(report_dir / "transitions.json") as tmp:
        tmp.write_text(json.dumps({"measured": measured, "predicted": predicted},
                                  indent=2, default=str) + "\n")
    return table, str(path)


def _fmt(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "&ndash;"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.3f}"
    return html.escape(str(v))


def _html_table(df: pd.DataFrame) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    body = "".join("<tr>" + "".join(f"<td>{_fmt(v)}</td>" for v in row) + "</tr>"
                   for row in df.itertuples(index=False))
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _rig_rows(rig: Rig) -> pd.DataFrame:
    rows = [("rotor mass", rig.rotor_mass_kg, "kg"),
            ("rotor natural frequency", rig.rotor_natural_frequency_hz, "Hz"),
            ("rotor loss factor", rig.rotor_loss_factor, ""),
            ("contact radius a", rig.contact_radius_m * 1e3, "mm"),
            ("stator mass", rig.stator_mass_kg, "kg"),
            ("stator natural frequency", rig.stator_natural_frequency_hz, "Hz"),
            ("stator loss factor", rig.stator_loss_factor, ""),
            ("clearance C", rig.clearance_m * 1e3, "mm"),
            ("eccentricity (rig.toml)",
             None if rig.eccentricity_m is None else rig.eccentricity_m * 1e3, "mm"),
            ("friction coefficient", rig.friction_coefficient, ""),
            ("gear teeth", rig.gear_teeth, ""), ("low-pass", rig.lowpass_hz, "Hz"),
            ("spin", rig.spin, "")]
    return pd.DataFrame(rows, columns=["parameter", "value", "unit"])


_CSS = ("body{font-family:sans-serif;max-width:1100px;margin:1em auto;font-size:13px}"
        "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #999;"
        "padding:2px 6px;text-align:right}th{background:#eee}img{max-width:100%}"
        "figure{margin:1em 0}.warn{background:#fff3cd;border:1px solid #d39e00;"
        "padding:.4em .8em}.fail{background:#f8d7da;border:1px solid #b02a37;"
        "padding:.4em .8em}")


def _pairs(items: Sequence[Sequence[Any]]) -> str:
    return "<ul>" + "".join(
        f"<li><code>{html.escape(str(a))}</code>: {html.escape(str(b))}</li>"
        for a, b in items) + "</ul>"


def render_summary_html(rig: Rig, results: RunResults, transitions: pd.DataFrame | None,
                        pngs: Mapping[str, bytes], eccentricity_m: float | None,
                        eccentricity_source: str, notes: Sequence[str] = ()) -> str:
    """The self-contained summary page (figures embedded as base64 PNG)."""
    prov = results.provenance
    name = html.escape(rig.name)
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>rubexp report - "
             f"{name}</title><style>{_CSS}</style></head><body>",
             f"<h1>Rotor/stator rub: theory against experiment - {name}</h1>"]
    ecc = ("unknown" if eccentricity_m is None
           else f"{eccentricity_m * 1e3:.4g} mm ({html.escape(eccentricity_source)})")
    parts.append(f"<p>rubexp {_fmt(prov.get('rubexp_version'))}, settings hash "
                 f"<code>{_fmt(prov.get('settings_hash'))}</code>, fingerprint "
                 f"<code>{_fmt(prov.get('fingerprint'))}</code>, processed "
                 f"{_fmt(prov.get('created_utc'))}. Eccentricity used for theory: "
                 f"{ecc}.</p>")
    if results.failures:
        parts.append(f"<div class='fail'><b>{len(results.failures)} input(s) failed</b> "
                     "and are not in the results:" + _pairs(results.failures) + "</div>")
    if results.warnings:
        parts.append(f"<div class='warn'><b>{len(results.warnings)} warning(s)</b>:"
                     + _pairs(results.warnings) + "</div>")
    parts.append("<h2>Regime transitions: measured against predicted</h2>")
    if transitions is None:
        parts.append("<p>No classified windows: no measured transitions.</p>")
    else:
        parts.append(_html_table(transitions.drop(columns=["key"])))
        parts.append("<p>Measured: first/last speed at which the regime was seen; the "
                     "bracket is the pair of tested speeds between which the transition "
                     "lies. Predicted: <code>rubexp.theory.transitions</code> (receptance "
                     "criterion).</p>")
    for fig_name, data in pngs.items():
        b64 = base64.b64encode(data).decode("ascii")
        parts.append(f"<figure><img alt='{fig_name}' src='data:image/png;base64,{b64}'>"
                     f"<figcaption>{fig_name} (<a href='{fig_name}.pdf'>PDF</a>)"
                     f"</figcaption></figure>")
    if notes:
        parts.append("<ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in notes) + "</ul>")
    parts.append("<h2>Rig</h2>" + _html_table(_rig_rows(rig)))
    parts.append("<h2>Results</h2>")
    table = results.table
    if table.empty:
        parts.append("<p>No results.</p>")
    else:
        cols = [c for c in TABLE_COLUMNS if c in table.columns]
        parts.append(_html_table(table[cols]))
    parts.append("</body></html>")
    return "\n".join(parts)

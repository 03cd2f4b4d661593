"""The theory-vs-experiment report of one run: figures, transition table and ``summary.html``.

:func:`make_report` asks the processing only for the outputs the chosen figures need
(incremental: it reuses results already computed), draws each figure in PNG and PDF, compares
the measured regime transitions with the theory's and writes a self-contained one-page
``summary.html`` (figures embedded as PNG), all under ``<results>/report/``.
"""

from __future__ import annotations

import base64
import dataclasses
import html
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import pandas as pd

from rubexp._validate import RubexpError
from rubexp.report.fig_common import FigureData, save_figure
from rubexp.report.figures import ReportInputs, draw_figure, outputs_for, resolve_figures
from rubexp.rig import Rig

__all__ = ["ReportResult", "make_report", "render_summary_html", "TABLE_COLUMNS"]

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
    run_dir, report_dir : str
        The run and the report folder (``<results>/report``).
    status : {"written", "failed"}
        ``failed`` when the run could not be processed at all (``message`` says why).
    figures : dict
        ``{name: (png path, pdf path)}``.
    summary_html, transitions_csv : str or None
        The summary page and the measured-vs-predicted transition table.
    computed : tuple of str
        Products the processing computed for this report (empty when it reused results).
    n_failed : int
        Records that failed in the processing.
    message : str
    notes : tuple of str
        What figures left out and why.
    figure_data : dict
        ``{name: FigureData}`` when ``keep_figures=True`` (else empty).
    """

    run_dir: str
    report_dir: str
    status: Literal["written", "failed"]
    figures: dict[str, tuple[str, str]] = field(default_factory=dict)
    summary_html: str | None = None
    transitions_csv: str | None = None
    computed: tuple[str, ...] = ()
    n_failed: int = 0
    message: str = ""
    notes: tuple[str, ...] = ()
    figure_data: dict[str, FigureData] = field(default_factory=dict, compare=False, repr=False)


def _read_results(out: Path) -> tuple[pd.DataFrame | None, dict[str, Any]]:
    from rubexp.pipeline.outputs import read_json

    csv = out / "results.csv"
    text_cols = {"record": str, "regime": str, "sweep_direction": str, "reasons": str}
    df = pd.read_csv(csv, dtype=text_cols) if csv.is_file() else None
    if df is not None and "regime" in df.columns:
        df["regime"] = df["regime"].fillna("").astype(str)
    if df is not None and "sweep_direction" in df.columns:
        df["sweep_direction"] = df["sweep_direction"].fillna("").astype(str)
    return df, read_json(out / "provenance.json") or {}


def _eccentricity(prov: Mapping[str, Any], rig: Rig) -> tuple[float | None, str]:
    ecc = prov.get("eccentricity")
    if isinstance(ecc, Mapping) and ecc.get("eccentricity_mm") is not None:
        value = float(ecc["eccentricity_mm"]) * 1e-3
        if math.isfinite(value) and value >= 0:
            return value, str(ecc.get("source", "results"))
    if rig.eccentricity_m is not None:
        return rig.eccentricity_m, "rig"
    return None, "none"


def make_report(
    run_dir: str | Path,
    out_dir: str | Path | None = None,
    figures: Iterable[str] | str | None = None,
    *,
    settings: Any = None,
    records: Sequence[str] | None = None,
    dpi: float = 150.0,
    keep_figures: bool = False,
    processed: Any = None,
) -> ReportResult:
    """Write the report of a run directory under ``<out_dir>/report/``.

    Parameters
    ----------
    run_dir : str or Path
        The run directory.
    out_dir : str or Path, optional
        The results folder (default ``RUN_DIR/results``); the report goes to its ``report/``.
    figures : str or iterable of str, optional
        Figures to draw among ``whirl``, ``runout``, ``cascade``, ``orbits``, ``theory``
        (default all). Only their processing outputs are computed.
    settings : ProcessSettings or mapping, optional
        Processing settings, passed to :func:`rubexp.pipeline.process.process_run`.
    records : sequence of str, optional
        Records for the orbit figure (default one per regime found).
    dpi : float
        PNG resolution.
    keep_figures : bool
        Return the drawn :class:`FigureData` in ``figure_data`` (for checks).
    processed : RunResult, optional
        The result of a :func:`~rubexp.pipeline.process.process_run` that has just written
        every output to ``out_dir`` (how ``process_run(report=True)`` calls this): the report
        then draws from it without asking the processing again (no second hashing of the
        inputs, and the run's own settings stay in force).

    Returns
    -------
    ReportResult

    Raises
    ------
    RubexpError
        For an unknown figure name, bad settings or an unknown record name.
    """
    from rubexp.pipeline.process import process_run
    from rubexp.rig import load_rig

    run_path = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else run_path / "results"
    report_dir = out / "report"
    names = resolve_figures(figures)
    outputs = outputs_for(names)
    computed: tuple[str, ...] = ()
    n_failed = 0
    if outputs and processed is not None:
        computed, n_failed = tuple(processed.computed), processed.n_failed
    elif outputs:
        res = process_run(run_path, out_dir=out, settings=settings, only=outputs)
        if res.status == "failed":
            return ReportResult(str(run_path), str(report_dir), "failed",
                                message=res.message, n_failed=res.n_failed)
        computed, n_failed = tuple(res.computed), res.n_failed
    try:
        rig = load_rig(run_path)
    except RubexpError as exc:
        return ReportResult(str(run_path), str(report_dir), "failed", message=str(exc))
    results, prov = _read_results(out)
    ecc_m, ecc_source = _eccentricity(prov, rig)
    theory_rig = rig if ecc_m is None else dataclasses.replace(rig, eccentricity_m=ecc_m)
    inputs = ReportInputs(theory_rig, results if results is not None else pd.DataFrame(),
                          out / "results.h5" if (out / "results.h5").is_file() else None,
                          ecc_m, tuple(records or ()))
    paths: dict[str, tuple[str, str]] = {}
    kept: dict[str, FigureData] = {}
    notes: list[str] = []
    pngs: dict[str, bytes] = {}
    for name in names:
        if name != "theory" and (results is None or results.empty):
            notes.append(f"{name}: no results to draw")
            continue
        data = draw_figure(name, inputs)
        png, pdf = save_figure(data.figure, report_dir, name, dpi=dpi)
        paths[name] = (str(png), str(pdf))
        pngs[name] = png.read_bytes()
        notes.extend(f"{name}: {n}" for n in data.notes)
        if keep_figures:
            kept[name] = data
        else:
            data.figure.clear()
    table, trans_csv = _transition_table(theory_rig, results, report_dir)
    page = render_summary_html(rig, results, table, pngs, prov, ecc_m, ecc_source, notes)
    from rubexp.io._common import atomic_path

    summary = report_dir / "summary.html"
    with atomic_path(summary) as tmp:
        tmp.write_text(page, encoding="utf-8")
    return ReportResult(str(run_path), str(report_dir), "written", paths, str(summary),
                        trans_csv, computed, n_failed,
                        f"{len(paths)} figure(s), summary.html", tuple(notes), kept)


def _transition_table(rig: Rig, results: pd.DataFrame | None, report_dir: Path
                      ) -> tuple[pd.DataFrame | None, str | None]:
    """Measured against predicted transitions; written as transitions.csv and .json."""
    from rubexp import theory
    from rubexp.analysis.transitions import measured_transitions, transition_table
    from rubexp.io._common import atomic_path

    if results is None or "regime" not in results.columns or not (results["regime"] != "").any():
        return None, None
    predicted = theory.transitions(rig).to_dict()
    measured = measured_transitions(results, source=str(report_dir.parent / "results.csv"))
    table = transition_table(measured, predicted)
    path = report_dir / "transitions.csv"
    with atomic_path(path) as tmp:
        table.to_csv(tmp, index=False, float_format="%.6g")
    with atomic_path(report_dir / "transitions.json") as tmp:
        tmp.write_text(json.dumps({"measured": measured.to_dict(), "predicted": predicted},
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
        "figure{margin:1em 0}")


def render_summary_html(rig: Rig, results: pd.DataFrame | None,
                        transitions: pd.DataFrame | None, pngs: Mapping[str, bytes],
                        provenance: Mapping[str, Any], eccentricity_m: float | None,
                        eccentricity_source: str, notes: Sequence[str] = ()) -> str:
    """The self-contained summary page (figures embedded as base64 PNG)."""
    name = html.escape(rig.name)
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>rubexp report - "
             f"{name}</title><style>{_CSS}</style></head><body>",
             f"<h1>Rotor/stator rub: theory against experiment - {name}</h1>"]
    ecc = ("unknown" if eccentricity_m is None
           else f"{eccentricity_m * 1e3:.4g} mm ({html.escape(eccentricity_source)})")
    parts.append(f"<p>rubexp {_fmt(provenance.get('rubexp_version'))}, settings hash "
                 f"<code>{_fmt(provenance.get('settings_hash'))}</code>, input hash "
                 f"<code>{_fmt(provenance.get('input_hash'))}</code>, processed "
                 f"{_fmt(provenance.get('created_utc'))}. Eccentricity used for theory: "
                 f"{ecc}.</p>")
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
    if results is None or results.empty:
        parts.append("<p>No results.</p>")
    else:
        cols = [c for c in TABLE_COLUMNS if c in results.columns]
        parts.append(_html_table(results[cols]))
    failures = provenance.get("failures") or []
    if failures:
        parts.append("<h2>Failed inputs</h2><ul>" + "".join(
            f"<li>{html.escape(' '.join(map(str, f)))}</li>" for f in failures) + "</ul>")
    parts.append("</body></html>")
    return "\n".join(parts)

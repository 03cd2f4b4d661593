"""The theory-vs-experiment report of one run, drawn from its :class:`~rubexp.results.RunResults`.

:func:`make_report` reads nothing but the results object (it never processes): it draws each
figure in PNG (and in PDF when asked: ``formats``), compares the measured regime transitions
with the theory's and writes ``summary.html`` (the PNGs beside it shown and linked, warnings
and failures listed), all under ``<results>/report/``, and last ``manifest.json``
with the size and hash of every file and the inputs each figure was drawn from.
:func:`report_staleness` says whether a report on disk is whole and drawn from these results;
a report cut short by a kill is redrawn.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import pandas as pd

import rubexp
from rubexp.report import theory_cache
from rubexp.report.current import MANIFEST, REPORT_DIR, code_id, drawable, results_id
from rubexp.report.fig_common import FigureData, paused_gc, save_figure
from rubexp.report.figures import (
    FIGURE_COLUMNS,
    FIGURE_NEEDS,
    ReportInputs,
    draw_figure,
    figure_table,
    resolve_figures,
)
from rubexp.report.style import REPORT_FORMATS, report_formats
from rubexp.report.summary_html import TABLE_COLUMNS, render_summary_html
from rubexp.results import RunResults, file_digest, read_json, write_json
from rubexp.rig import Rig

__all__ = ["ReportResult", "make_report", "report_staleness", "render_summary_html",
           "TABLE_COLUMNS", "REPORT_DIR", "MANIFEST", "draw_saved"]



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
        ``{name: (png path, ...)}`` of the figures drawn now: a path per format written,
        PNG first (then the PDF when it was asked for).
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
    figures: dict[str, tuple[str, ...]] = field(default_factory=dict)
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


def model_rig(results: RunResults, rig: Rig) -> Rig | None:
    """The rig whose model transitions the report shows: rig.toml's (its eccentricity, else
    the run's fitted one; its friction coefficient, else the run's measured one), so that
    every run of one rig shares one computation; None without a friction coefficient."""
    theory_rig = _theory_rig(results, rig)[0]
    use = rig if rig.eccentricity_m is not None else theory_rig
    if use.friction_coefficient is None:
        fit = results.run_level.get("friction_coefficient")
        est = fit.get("estimate") if isinstance(fit, Mapping) else None
        if not isinstance(est, (int, float)) or not math.isfinite(est) or est < 0:
            return None
        try:
            use = dataclasses.replace(use, friction_coefficient=float(est))
        except rubexp.RubexpError:
            return None
    return use


def report_model(results: RunResults, rig: Rig) -> dict[str, Any] | None:
    """The model's own transitions for the report (:func:`model_rig`; computed once per rig
    fingerprint, :mod:`rubexp.report.model_cache`), or None without a friction coefficient
    or when the simulation fails on the rig's values."""
    from rubexp.report.model_cache import cached_model_transitions

    use = model_rig(results, rig)
    if use is None:
        return None
    try:
        model = cached_model_transitions(use, jobs=2)
    except rubexp.RubexpError:  # a simulation the rig's values make fail: the paper's only
        return None
    model.pop("cached", None)  # the report is the same whether it was computed now or not
    return model


def _results_id(results: RunResults) -> str:
    """What a figure drawn from these results depends on: their fingerprint and files."""
    return results_id(results.provenance)


#: Figures that depend on the rig alone (and the eccentricity the theory uses): drawn once
#: per rig and shared between reports (:mod:`rubexp.report.theory_cache`).
RIG_ONLY: frozenset[str] = frozenset({"theory"})
#: Figures drawn from the run-level eccentricity fit alone (its baseline vectors) and the
#: rig's name (:func:`~rubexp.report.figures.draw_figure` hands them nothing else): kept
#: when the rub records change and the baseline does not.
FIT_ONLY: frozenset[str] = frozenset({"bode", "polar"})
#: Figures that draw the model's own transitions (their key holds its fingerprint).
MODEL_FIGURES: frozenset[str] = frozenset({"whirl"})


def _figure_key(name: str, results: RunResults, rig: Rig, dpi: float) -> str:
    """The inputs of figure ``name`` and the code that draws it: for ``theory`` the rig the
    theory is evaluated for (with the eccentricity the run measured), for ``bode`` and
    ``polar`` the eccentricity fit and the rig's name, for the figures of
    :data:`~rubexp.report.figures.FIGURE_COLUMNS` their columns of the table with that rig
    and the run's friction, else the results."""
    base: dict[str, Any] = {"figure": name, "dpi": dpi, "code": code_id()}
    if name in RIG_ONLY:
        base["rig"] = _theory_rig(results, rig)[0].to_dict()
    elif name in FIT_ONLY:
        base["fit"] = results.run_level.get("eccentricity")
        base["rig_name"] = rig.name
        base["amplitude"] = rig.report_amplitude
    elif name in FIGURE_COLUMNS:
        theory_rig, ecc_m, _ = _theory_rig(results, rig)
        cols = figure_table(name, results.table)
        if name in MODEL_FIGURES:
            from rubexp.report.model_cache import model_key

            use = model_rig(results, rig)
            base["model"] = None if use is None else model_key(use)
        if name == "runout":  # an anisotropic fit draws the free rotor's semi-major axis
            ecc = results.run_level.get("eccentricity")
            base["anisotropic_fit"] = (ecc if isinstance(ecc, Mapping) and ecc.get("anisotropic")
                                       else None)
        base.update(rig=theory_rig.to_dict(), eccentricity_m=ecc_m,
                    friction=results.run_level.get("friction_coefficient"),
                    dtypes=[(c, str(t)) for c, t in cols.dtypes.items()],
                    table=hashlib.sha256(cols.to_csv(index=False, float_format="%.17g")
                                         .encode()).hexdigest())
    else:
        base["results"] = _results_id(results)
    return hashlib.sha256(json.dumps(base, sort_keys=True, default=str).encode()).hexdigest()


def _drawable(results: RunResults) -> tuple[str, ...]:
    return drawable(results.outputs)


def report_staleness(results: RunResults, figures: Iterable[str] | str | None = None,
                     *, dpi: float = 150.0, formats: Iterable[str] | None = None) -> str | None:
    """Why the report on disk is not whole and drawn from ``results`` in each of ``formats``
    (default: :data:`~rubexp.report.style.DEFAULT_REPORT_FORMATS`), or None when it is."""
    report_dir = Path(results.out_dir) / REPORT_DIR
    man = read_json(report_dir / MANIFEST)
    if man is None:
        return "no report yet"
    try:
        rig = run_rig(results)
    except rubexp.RubexpError as exc:
        return str(exc)
    names = _drawable(results) if figures is None else resolve_figures(figures)
    exts = report_formats(formats)
    have = man.get("figures", {})
    for name in names:
        entry = have.get(name)
        if not isinstance(entry, Mapping) or entry.get("key") != _figure_key(
                name, results, rig, dpi):
            return f"figure {name} not drawn from these results"
        missing = [ext for ext in exts if not entry.get(ext)]
        if missing:
            return f"figure {name} not written as {', '.join(missing)}"
    if man.get("results_id") != _results_id(results):
        return "summary not drawn from these results"
    for rel, want in man.get("files", {}).items():
        p = report_dir / rel
        if not p.is_file() or file_digest(p) != want:
            return f"{rel} missing or changed"
    return None


def _remove_unlisted(report_dir: Path, listed: Mapping[str, Any]) -> list[str]:
    """Delete the figure files of the figures the summary no longer lists (stale: drawn from
    results since replaced), so that the folder holds what the summary shows; their names."""
    removed = []
    for name in resolve_figures(None):
        if name in listed:
            continue
        files = [report_dir / f"{name}.{ext}" for ext in ("png", "pdf")]
        if any(f.exists() for f in files):
            for f in files:
                f.unlink(missing_ok=True)
            removed.append(name)
    return removed


def make_report(
    results: RunResults,
    figures: Iterable[str] | str | None = None,
    *,
    records: Sequence[str] | None = None,
    dpi: float = 150.0,
    keep_figures: bool = False,
    redraw: bool = False,
    map_fn: Callable[[Callable[[Any], Any], Iterable[Any]], Iterable[Any]] | None = None,
    formats: Iterable[str] | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> ReportResult:
    """Write the report of ``results`` under ``<results>/report/``.

    Parameters
    ----------
    results : RunResults
        From :func:`rubexp.process_run` or :func:`rubexp.read_results`.
    figures : str or iterable of str, optional
        Figures to draw among :data:`rubexp.vocabulary.FIGURES` (default: all that the
        results' outputs allow). Figures already on disk and drawn from the same inputs are
        kept, not drawn again; the summary shows every fresh one, and the files of the
        figures it no longer shows are removed (a note names them).
    records : sequence of str, optional
        Records for the orbit figure (default one per regime found).
    dpi : float
        PNG resolution.
    keep_figures : bool
        Return the drawn :class:`FigureData` in ``figure_data`` (for checks); every asked
        figure is then drawn.
    redraw : bool
        Draw every asked figure even when a fresh one is on disk (``--force``).
    map_fn : callable, optional
        A ``map(function, items)`` that runs elsewhere (a process pool's ``map``): the
        figures to draw are then drawn by it, each by :func:`draw_saved` from the results
        set on disk, which must be the one ``results`` was read from or written as. Default:
        drawn here, one after the other.
    formats : iterable of str, optional
        The figures' file formats among ``"png"`` and ``"pdf"`` (PNG always: the summary
        shows it; default PNG only, :data:`~rubexp.report.style.DEFAULT_REPORT_FORMATS`).
        A figure redrawn without its PDF loses the PDF of its earlier inputs.
    progress : callable, optional
        ``progress(n_done, n_total, figure)`` after each figure drawn here (a ``map_fn``
        tells its own, :func:`rubexp.pipeline.task_pool.pool_map`'s ``on_done``).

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
    exts = report_formats(formats)
    theory_rig, ecc_m, ecc_source = _theory_rig(results, rig)
    asked = _drawable(results) if figures is None else resolve_figures(figures)
    notes: list[str] = []
    have = set(results.outputs)
    for name in asked:
        missing = [o for o in FIGURE_NEEDS[name] if o not in have]
        if missing:
            notes.append(f"{name}: not drawn, the results lack {', '.join(missing)}")
    table = results.table
    model = (report_model(results, rig) if results.transitions is not None or any(
        n in MODEL_FIGURES for n in asked) else None)
    inputs = _inputs(results, theory_rig, ecc_m, tuple(records or ()), model)
    man = read_json(report_dir / MANIFEST) or {}
    old_figs: dict[str, Any] = dict(man.get("figures", {})) if isinstance(
        man.get("figures"), Mapping) else {}
    fig_entries: dict[str, Any] = {}
    paths: dict[str, tuple[str, ...]] = {}
    kept: dict[str, FigureData] = {}
    fig_notes: dict[str, list[str]] = {}
    keys: dict[str, str] = {}
    todo: list[str] = []
    for name in resolve_figures(None):
        key = keys[name] = _figure_key(name, results, rig, dpi)
        drawable = set(FIGURE_NEEDS[name]) <= have
        old = old_figs.get(name)
        # the formats of the figure on disk that are still the ones its entry hashed
        whole = {ext: old[ext] for ext in REPORT_FORMATS if isinstance(old, Mapping)
                 and old.get(ext) and (report_dir / f"{name}.{ext}").is_file()
                 and file_digest(report_dir / f"{name}.{ext}") == old[ext]}
        fresh = (isinstance(old, Mapping) and old.get("key") == key
                 and all(ext in whole for ext in exts))
        redo = keep_figures or redraw or not fresh or (name == "orbits" and bool(records))
        if name in asked and drawable and redo:
            if name != "theory" and table.empty:
                fig_notes[name] = ["no results to draw"]
                continue
            shared = None if keep_figures or name not in RIG_ONLY else theory_cache.fetch(
                key, report_dir, name, exts)
            if shared is not None:  # drawn for this rig before: the same figure, copied
                _drop_other_formats(report_dir, name, exts)
                paths[name] = tuple(str(report_dir / f"{name}.{ext}") for ext in exts)
                fig_notes[name] = list(shared)
                continue
            todo.append(name)
        elif fresh and drawable:
            assert isinstance(old, Mapping)
            fig_entries[name] = {"key": old["key"], **whole}
    if keep_figures or map_fn is None or len(todo) < 2:
        drawn: list[tuple[str, tuple[str, ...], tuple[str, ...]]] = []
        for k, name in enumerate(todo, 1):
            data, done = _draw_one(name, inputs, report_dir, dpi, exts, keep=keep_figures)
            drawn.append(done)
            if progress is not None:
                progress(k, len(todo), name)
            if keep_figures:
                kept[name] = data
    else:  # each figure drawn by a worker from the results on disk (the same set)
        # the costliest first, so that the workers end together
        todo.sort(key=lambda n: DRAW_ORDER.index(n) if n in DRAW_ORDER else len(DRAW_ORDER))
        jobs = [(name, results.out_dir, float(dpi), tuple(records or ()), exts)
                for name in todo]
        drawn = list(map_fn(draw_saved, jobs))
    for name, written, fnotes in drawn:
        paths[name] = written
        fig_notes[name] = list(fnotes)
        if name in RIG_ONLY:
            theory_cache.store(keys[name], report_dir, name, tuple(fnotes), exts)
    for name in paths:
        fig_entries[name] = {"key": keys[name], **{
            ext: file_digest(report_dir / f"{name}.{ext}") for ext in exts}}
    fig_entries = {n: fig_entries[n] for n in resolve_figures(None) if n in fig_entries}
    notes.extend(f"{n}: {m}" for n in resolve_figures(None) for m in fig_notes.get(n, ()))
    removed = _remove_unlisted(report_dir, fig_entries)
    if removed:
        notes.append("removed the figure files no longer in the summary (drawn from other "
                     f"results): {', '.join(removed)}")
    trans_table, trans_csv = _transition_table(theory_rig, results, report_dir, model)
    png_hashes = {n: str(fig_entries[n]["png"]["sha256"]) for n in resolve_figures(None)
                  if n in fig_entries}
    pdfs = {n for n, e in fig_entries.items() if e.get("pdf")}
    page = render_summary_html(rig, results, trans_table, png_hashes, ecc_m, ecc_source, notes,
                               pdfs=pdfs)
    from rubexp.atomic import atomic_path

    summary = report_dir / "summary.html"
    with atomic_path(summary) as tmp:
        tmp.write_text(page, encoding="utf-8")
    files = {f"{n}.{ext}": fig_entries[n][ext] for n in fig_entries for ext in REPORT_FORMATS
             if ext in fig_entries[n]}
    files["summary.html"] = file_digest(summary)
    for extra in ("transitions.csv", "transitions.json"):
        if (report_dir / extra).is_file() and trans_csv is not None:
            files[extra] = file_digest(report_dir / extra)
    # the resolution and the code with the results' id: what tells a current report from
    # the files alone (rubexp.report.current)
    write_json(report_dir / MANIFEST, {"rubexp_version": rubexp.__version__,
                                       "results_id": _results_id(results),
                                       "dpi": float(dpi), "code": code_id(),
                                       "figures": fig_entries, "files": files})
    return ReportResult(str(report_dir), "written", paths, str(summary), trans_csv,
                        f"{len(paths)} figure(s) drawn, {len(fig_entries)} in the summary",
                        tuple(notes), kept)


#: The figures from the costliest to draw to the cheapest (case 1: orbits 1.4 s, cascade
#: 1.1 s, runout 0.9 s ... polar 0.2 s), the order in which workers are given them.
DRAW_ORDER: tuple[str, ...] = ("orbits", "cascade", "runout", "forces", "whirl", "theory",
                               "bode", "polar")

#: The results set a worker read last: ``(its files' names, sizes and times, the set)``.
_LAST_READ: list[tuple[tuple[Any, ...], RunResults]] = []


def _read_once(out_dir: str) -> RunResults:
    """The results set in ``out_dir``, read again only when one of its files changed
    (a worker draws several figures of the same set)."""
    from rubexp.results import read_results

    folder = Path(out_dir)
    stats = [(p.name, p.stat()) for p in folder.iterdir() if p.is_file()]
    stamp = (str(folder.resolve()), *sorted((n, st.st_size, st.st_mtime_ns) for n, st in stats))
    if _LAST_READ and _LAST_READ[0][0] == stamp:
        return _LAST_READ[0][1]
    results = read_results(out_dir)
    _LAST_READ[:] = [(stamp, results)]
    return results


def draw_saved(job: tuple[str, str, float, tuple[str, ...], tuple[str, ...]]
               ) -> tuple[str, tuple[str, ...], tuple[str, ...]]:
    """Draw and save one figure of the results set in ``out_dir`` (what a worker of
    :func:`make_report`'s ``map_fn`` runs): ``job`` is ``(name, out_dir, dpi, records,
    formats)``; returns ``(name, a path per format, notes)``."""
    name, out_dir, dpi, records, formats = job
    results = _read_once(out_dir)
    rig = run_rig(results)
    theory_rig, ecc_m, _ = _theory_rig(results, rig)
    model = report_model(results, rig) if name in MODEL_FIGURES else None
    return _draw_one(name, _inputs(results, theory_rig, ecc_m, records, model),
                     Path(out_dir) / REPORT_DIR, dpi, formats)[1]


def _inputs(results: RunResults, theory_rig: Rig, ecc_m: float | None,
            records: tuple[str, ...], model: dict[str, Any] | None = None) -> ReportInputs:
    return ReportInputs(theory_rig, results.table, results.arrays, ecc_m, records,
                        results.run_level, model)


def _draw_one(name: str, inputs: ReportInputs, report_dir: Path, dpi: float,
              formats: tuple[str, ...], *, keep: bool = False
              ) -> tuple[FigureData, tuple[str, tuple[str, ...], tuple[str, ...]]]:
    """Draw figure ``name`` and save it in each of ``formats`` (a file of another format
    left from earlier inputs is removed); its figure is cleared unless kept."""
    with paused_gc():
        data = draw_figure(name, inputs)
        files = save_figure(data.figure, report_dir, name, dpi=dpi, formats=formats)
    _drop_other_formats(report_dir, name, formats)
    if not keep:
        data.figure.clear()
    return data, (name, tuple(str(p) for p in files), tuple(data.notes))


def _drop_other_formats(report_dir: Path, name: str, formats: Sequence[str]) -> None:
    """Remove ``name``'s files in the formats other than ``formats``: they were drawn from
    earlier inputs (the manifest lists only what was written with the figure)."""
    for ext in REPORT_FORMATS:
        if ext not in formats:
            (report_dir / f"{name}.{ext}").unlink(missing_ok=True)


def _transition_table(rig: Rig, results: RunResults, report_dir: Path,
                      model: dict[str, Any] | None = None
                      ) -> tuple[pd.DataFrame | None, str | None]:
    """Measured against predicted transitions; written as transitions.csv and .json."""
    from rubexp import theory
    from rubexp.analysis.transitions import transition_table
    from rubexp.atomic import atomic_path

    measured = results.transitions
    if measured is None:
        return None, None
    predicted = theory.transitions(rig).to_dict()
    ecc = results.run_level.get("eccentricity") or {}
    if ecc.get("anisotropic") and "free_contact_band_hz" in ecc:  # the ellipse's larger axis
        predicted["free_contact_band_hz"] = ecc["free_contact_band_hz"]
    table = transition_table(measured, predicted, model)
    path = report_dir / "transitions.csv"
    with atomic_path(path) as tmp:
        table.to_csv(tmp, index=False, float_format="%.6g")
    with atomic_path(report_dir / "transitions.json") as tmp:
        tmp.write_text(json.dumps({"measured": measured, "predicted": predicted,
                                   "model": model}, indent=2, default=str) + "\n")
    return table, str(path)

"""``rubexp report``: the report of a run from its results, processing only when they are
missing or stale - and then with the settings they were made with.

The report itself (:func:`rubexp.report.summary.make_report`) only reads a
:class:`~rubexp.results.RunResults`. This module finds one: the results on disk when they are
whole and fresh for the run's current inputs, else it processes the run with the settings
recorded in ``provenance.json`` (the defaults when there is none), so results are never
overwritten with other settings than the ones they were made with, and it says so.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rubexp.pipeline.process import Progress, process_run
from rubexp.pipeline.settings import ProcessSettings
from rubexp.results import OUTPUTS, RunResults, read_json, results_dir

if TYPE_CHECKING:
    from rubexp.report.summary import ReportResult

__all__ = ["ReportRun", "report_run"]


@dataclass(frozen=True)
class ReportRun:
    """The results a report was drawn from, the report, and what had to be done first."""

    results: RunResults
    report: ReportResult
    processed_note: str  # empty when the results on disk were used as they were


def report_run(run_dir: str | Path, *, out_dir: str | Path | None = None,
               figures: Iterable[str] | str | None = None,
               records: Sequence[str] | None = None, dpi: float = 150.0,
               progress: Progress | None = None, jobs: int | None = None,
               wait: bool = True, on_wait: Callable[[str], None] | None = None,
               force: bool = False, formats: Iterable[str] | None = None) -> ReportRun:
    """Draw the report of a run (see the module notes for when it processes first); its
    figures on ``jobs`` worker processes (default: the CPUs available; 1: here), in
    ``formats`` (default PNG; ``("png", "pdf")`` for the PDFs too). The results folder is
    locked meanwhile (``wait``, ``on_wait``: as for
    :func:`~rubexp.pipeline.process.process_run`); ``force`` draws every asked figure again
    even when a fresh one is on disk.

    Raises
    ------
    RubexpError
        For an unknown figure or record name, or bad recorded settings.
    """
    from rubexp.atomic.lock import LockedError
    from rubexp.pipeline.process import results_lock
    from rubexp.report.figures import resolve_figures
    from rubexp.report.style import report_formats

    exts = report_formats(formats)
    out = results_dir(run_dir, out_dir)
    names = resolve_figures(figures)
    try:
        lock = (results_lock(out, wait=wait, on_wait=on_wait, what="rubexp report")
                if Path(run_dir).is_dir()
                else contextlib.nullcontext())
    except LockedError as exc:
        from rubexp.report.summary import ReportResult

        failed = RunResults(str(run_dir), str(out), "failed", message=str(exc.strerror))
        return ReportRun(failed, ReportResult(str(out / "report"), "failed",
                                              message=str(exc.strerror)), "")
    with lock:
        return _report_locked(run_dir, out_dir, out, names, figures, records, dpi, progress,
                              jobs, exts, force)


def _report_locked(run_dir: str | Path, out_dir: str | Path | None, out: Path,
                   names: Any, figures: Iterable[str] | str | None,
                   records: Sequence[str] | None, dpi: float, progress: Progress | None,
                   jobs: int | None, exts: tuple[str, ...], force: bool = False) -> ReportRun:
    """:func:`report_run` once the results folder is locked; ``exts``: the formats."""
    from rubexp.report.figures import outputs_for
    from rubexp.report.summary import make_report

    prov = read_json(out / "provenance.json")
    recorded = prov.get("settings") if isinstance(prov, dict) else None
    settings = (ProcessSettings.from_dict(recorded, source=out / "provenance.json")
                if isinstance(recorded, dict) else ProcessSettings())
    before = tuple(prov.get("outputs", ())) if isinstance(prov, dict) else ()
    wanted = set(outputs_for(names)) | {o for o in before if o in OUTPUTS}
    only = tuple(o for o in OUTPUTS if o in wanted) or OUTPUTS
    res = process_run(run_dir, out_dir=out_dir, settings=settings, only=only,
                      progress=progress, jobs=jobs)
    note = ""
    if res.status == "processed":
        how = "the settings recorded in provenance.json" if recorded else "the default settings"
        note = (f"results were missing or stale ({res.provenance.get('reason')}): "
                f"processed with {how}")
    if res.status == "failed":
        from rubexp.report.summary import ReportResult

        return ReportRun(res, ReportResult(str(out / "report"), "failed",
                                           message=res.message), note)
    from rubexp.pipeline.assemble import figure_progress
    from rubexp.pipeline.process import resolve_jobs

    n_jobs = resolve_jobs(jobs)
    # the records' count when they were processed now, else the figures'
    told = figure_progress(progress, res.n_records if res.status == "processed" else 0)
    if n_jobs > 1:
        from rubexp.pipeline.executors import REPORT_PRELOAD
        from rubexp.pipeline.task_pool import pool_map

        rep = make_report(res, figures, records=records, dpi=dpi, formats=exts,
                          redraw=force, progress=told,
                          map_fn=pool_map(n_jobs, REPORT_PRELOAD, on_done=told))
    else:
        rep = make_report(res, figures, records=records, dpi=dpi, formats=exts, redraw=force,
                          progress=told)
    return ReportRun(res, rep, note)

"""``rubexp report``: the report of a run from its results, processing only when they are
missing or stale - and then with the settings they were made with.

The report itself (:func:`rubexp.report.summary.make_report`) only reads a
:class:`~rubexp.results.RunResults`. This module finds one: the results on disk when they are
whole and fresh for the run's current inputs, else it processes the run with the settings
recorded in ``provenance.json`` (the defaults when there is none), so results are never
overwritten with other settings than the ones they were made with, and it says so.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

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
               formats: Iterable[str] | None = None) -> ReportRun:
    """Draw the report of a run (see the module notes for when it processes first); its
    figures on ``jobs`` worker processes (default: the CPUs available; 1: here), in
    ``formats`` (default PNG; ``("png", "pdf")`` for the PDFs too).

    Raises
    ------
    RubexpError
        For an unknown figure or record name, or bad recorded settings.
    """
    from rubexp.report.figures import outputs_for, resolve_figures
    from rubexp.report.style import report_formats
    from rubexp.report.summary import make_report

    exts = report_formats(formats)
    out = results_dir(run_dir, out_dir)
    names = resolve_figures(figures)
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
    from rubexp.pipeline.process import resolve_jobs

    n_jobs = resolve_jobs(jobs)
    if n_jobs > 1:
        from rubexp.pipeline.executors import REPORT_PRELOAD
        from rubexp.pipeline.task_pool import pool_map

        rep = make_report(res, figures, records=records, dpi=dpi, formats=exts,
                          map_fn=pool_map(n_jobs, REPORT_PRELOAD))
    else:
        rep = make_report(res, figures, records=records, dpi=dpi, formats=exts)
    return ReportRun(res, rep, note)

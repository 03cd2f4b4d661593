"""Declarative pipeline files (TOML): which runs to reprocess, with which settings.

A pipeline file names the run directories (or campaign roots) to process, relative to the file,
and the processing settings; it is validated like ``rig.toml`` (an unknown key is an error)::

    name = "choi1994"
    description = "Both sample cases of Choi (1994), with their reports"
    runs = ["../data_samples/choi1994-case1", "../data_samples/choi1994-case2"]
    report = true                 # also write each run's report (PNG figures, summary.html)
    # [report]                    # ... or, instead of `report = true`, the report with
    # formats = ["png", "pdf"]    # the figures' PDFs too (PNG always)
    # only = ["speed", "whirl"]   # outputs to make (default: all)
    # out = "../campaigns/choi1994"  # results and campaign.csv here (default: beside the runs;
    #                                 # a new or empty folder, or one a batch made)

    [settings]                    # rubexp.pipeline.settings.ProcessSettings keys
    settle_s = 0.5
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rubexp._validate import SettingsError, validate_type
from rubexp.pipeline.batch import ProcessFn, check_out_dir, run_batch
from rubexp.pipeline.batch_result import BatchResult, RunOutcome
from rubexp.pipeline.executors import ExecutorSpec

__all__ = ["Pipeline", "load_pipeline", "run_pipeline", "PIPELINE_KEYS"]

#: Top-level keys of a pipeline file: key -> (required, description).
PIPELINE_KEYS: dict[str, tuple[bool, str]] = {
    "name": (True, "a name for the pipeline"),
    "description": (False, "a line saying what it does"),
    "runs": (True, "run directories or campaign roots, relative to the file"),
    "out": (False, "folder for per-run results and campaign.csv, relative to the file (a new "
                   "or empty folder, or one a batch made)"),
    "only": (False, "outputs to make"),
    "report": (False, "also write each run's report: true, or a table [report] with "
                      "formats = [\"png\", \"pdf\"]"),
    "settings": (False, "a table of processing settings"),
}


@dataclass(frozen=True)
class Pipeline:
    """A validated pipeline file.

    Attributes
    ----------
    path : Path
        The file it was read from.
    name, description : str
        What it is called and does.
    runs : tuple of Path
        Run directories or campaign roots (absolute).
    out_dir : Path or None
        Where results and ``campaign.csv`` go (None: each run's ``results/``, the table beside
        the runs).
    only : tuple of str or None
        Outputs to make (None: all).
    report : bool
        Also write each run's report.
    report_formats : tuple of str
        The report figures' formats (``[report] formats``; default PNG only).
    settings : dict
        Plain processing settings, already validated.
    """

    path: Path
    name: str
    runs: tuple[Path, ...]
    description: str = ""
    out_dir: Path | None = None
    only: tuple[str, ...] | None = None
    report: bool = False
    settings: dict[str, Any] = field(default_factory=dict)
    report_formats: tuple[str, ...] = ("png",)


def _validate_settings(table: dict[str, Any], source: str) -> dict[str, Any]:
    from rubexp.pipeline.settings import ProcessSettings

    try:
        return dict(ProcessSettings.from_dict(table, source=source).to_dict())
    except SettingsError as exc:
        raise SettingsError(exc.problem, source=source, expected=exc.expected,
                            field=f"settings.{exc.field}" if exc.field else "settings") from None


def load_pipeline(path: str | Path) -> Pipeline:
    """Read and validate a pipeline file.

    Parameters
    ----------
    path : str or Path
        The ``.toml`` file.

    Returns
    -------
    Pipeline
        With paths resolved against the file's folder and settings validated.

    Raises
    ------
    SettingsError
        For a missing or unreadable file, bad TOML, an unknown or missing key, a value of the
        wrong type, a run path that is not a folder, or a bad setting; the message names the
        file and the key.
    """
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise SettingsError("no such pipeline file", source=src, expected="a .toml file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SettingsError(f"not valid TOML: {exc}", source=src) from exc
    for key in data:
        if key not in PIPELINE_KEYS:
            raise SettingsError("unknown key", source=src, field=key,
                                expected="one of " + ", ".join(PIPELINE_KEYS))
    for key, (required, what) in PIPELINE_KEYS.items():
        if required and key not in data:
            raise SettingsError("missing key", source=src, field=key, expected=what)
    here = path.resolve().parent
    name = validate_type(data["name"], str, "name", source=src, error=SettingsError)
    description = validate_type(data.get("description", ""), str, "description", source=src,
                                error=SettingsError)
    runs_raw = validate_type(data["runs"], list, "runs", source=src, error=SettingsError)
    if not runs_raw:
        raise SettingsError("empty list", source=src, field="runs", expected=PIPELINE_KEYS[
            "runs"][1])
    runs = []
    for i, r in enumerate(runs_raw):
        validate_type(r, str, f"runs[{i}]", source=src, error=SettingsError)
        p = (here / r).resolve()
        if not p.is_dir():
            raise SettingsError(f"no such folder {p}", source=src, field=f"runs[{i}]",
                                expected="a run directory or a folder of runs")
        runs.append(p)
    out = data.get("out")
    if out is not None:
        validate_type(out, str, "out", source=src, error=SettingsError)
    only = data.get("only")
    if only is not None:
        validate_type(only, list, "only", source=src, error=SettingsError)
        for i, o in enumerate(only):
            validate_type(o, str, f"only[{i}]", source=src, error=SettingsError)
        from rubexp.pipeline.process import resolve_outputs

        try:
            only = resolve_outputs(only)
        except SettingsError as exc:
            raise SettingsError(exc.problem, source=src, field="only",
                                expected=exc.expected) from None
    report, report_formats = _report_key(data.get("report", False), src)
    settings = validate_type(data.get("settings", {}), dict, "settings", source=src,
                             error=SettingsError)
    return Pipeline(
        path=path.resolve(), name=name, runs=tuple(runs), description=description,
        out_dir=None if out is None else (here / out).resolve(),
        only=None if only is None else tuple(only), report=report,
        settings=_validate_settings(settings, src), report_formats=report_formats,
    )


#: Keys of a pipeline file's ``[report]`` table.
REPORT_KEYS: dict[str, str] = {"formats": "the figures' file formats, e.g. [\"png\", \"pdf\"]"}


def _report_key(value: Any, src: str) -> tuple[bool, tuple[str, ...]]:
    """``report = true|false`` or a ``[report]`` table (the report is then written) as
    (write the report, its formats)."""
    from rubexp.report.style import DEFAULT_REPORT_FORMATS, report_formats

    validate_type(value, (bool, dict), "report", source=src, error=SettingsError)
    if isinstance(value, bool):
        return value, DEFAULT_REPORT_FORMATS
    for key in value:
        if key not in REPORT_KEYS:
            raise SettingsError("unknown key", source=src, field=f"report.{key}",
                                expected="one of " + ", ".join(REPORT_KEYS))
    formats = validate_type(value.get("formats", []), list, "report.formats", source=src,
                            error=SettingsError)
    for i, f in enumerate(formats):
        validate_type(f, str, f"report.formats[{i}]", source=src, error=SettingsError)
    try:
        return True, report_formats(formats)
    except SettingsError as exc:
        raise SettingsError(exc.problem, source=src, field="report.formats",
                            expected=exc.expected) from None


def run_pipeline(
    pipeline: str | Path | Pipeline,
    *,
    executor: ExecutorSpec | None = None,
    force: bool = False,
    out_dir: str | Path | None = None,
    settings: dict[str, Any] | None = None,
    only: tuple[str, ...] | None = None,
    report: bool | tuple[str, ...] | None = None,
    process_fn: ProcessFn | None = None,
    progress: Callable[[int, int, RunOutcome | None], None] | None = None,
    wait: bool = True,
    on_wait: Callable[[str], None] | None = None,
) -> BatchResult:
    """Run a pipeline file as a batch (see :func:`rubexp.pipeline.batch.run_batch`).

    Parameters
    ----------
    pipeline : str, Path or Pipeline
        The pipeline file (validated with :func:`load_pipeline`) or a loaded one.
    executor, force, process_fn, progress, wait, on_wait
        As for :func:`~rubexp.pipeline.batch.run_batch`.
    out_dir, only, report : optional
        Override the file's ``out``, ``only`` and ``report`` (True: the report in the
        file's formats; a tuple of formats: in those).
    settings : dict, optional
        Settings laid over the file's ``[settings]`` (validated again).

    Returns
    -------
    BatchResult
    """
    p = pipeline if isinstance(pipeline, Pipeline) else load_pipeline(pipeline)
    if out_dir is None and p.out_dir is not None:  # the file's `out`: refused by name
        check_out_dir(p.out_dir, source=str(p.path), field="out")
    merged = {**p.settings, **(settings or {})}
    if process_fn is None and settings:
        merged = _validate_settings(merged, str(p.path))
    return run_batch(
        list(p.runs), out_dir=out_dir if out_dir is not None else p.out_dir, settings=merged,
        only=only if only is not None else p.only, force=force,
        report=_report_arg(p, report), executor=executor,
        process_fn=process_fn, progress=progress, wait=wait, on_wait=on_wait,
    )


def _report_arg(p: Pipeline, report: bool | tuple[str, ...] | None
                ) -> bool | tuple[str, ...]:
    """``run_batch``'s ``report``: False, or the formats of the report to write."""
    if report is None:
        report = p.report
    if report is True:
        return p.report_formats
    return report

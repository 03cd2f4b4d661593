"""Batch reprocessing: find the run directories of a campaign and process them on an executor.

One loop drives any :class:`concurrent.futures.Executor` (serial, process pool, Dask:
:mod:`rubexp.pipeline.task_pool`). The unit of work is a record
(:mod:`rubexp.pipeline.batch_records`): each run is planned (an up-to-date one is skipped),
its records and its eccentricity are processed as separate tasks, taken run after run so that
unequal runs keep every worker busy, and once they are all back the run is assembled (its
results set written atomically, in record order, and its report drawn). A stand-in
``process_fn`` processes whole runs instead. Each run sends back a small
:class:`~rubexp.pipeline.batch_result.RunOutcome`. A worker that dies takes down only the tasks
in flight on its pool; those are run again, each alone on a fresh pool, so the one that crashes
is reported as failed (a record in its run, or the run) and nothing else is lost. An
interrupted batch (SIGINT, or SIGTERM through the command line) stops its workers, each
unwinding the task it is on, and returns what finished; it loses nothing already written:
run it again and finished runs are skipped. Workers never outlive the batch, even a SIGKILL
of it (:func:`~rubexp.pipeline.executors.worker_init`).

A batch writes only where it may: into each run's own ``results/``, or into an ``out`` folder
it made (marked with :data:`OUT_MARKER`) or that was empty; an existing folder with other
content is refused (:func:`claim_out_dir`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import time
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rubexp._validate import RubexpError, SettingsError
from rubexp.atomic import atomic_write_text, os_error_message, remove_tmp_files
from rubexp.pipeline.batch_campaign import CAMPAIGN_CSV, build_campaign, write_campaign
from rubexp.pipeline.batch_result import BatchResult, RunOutcome, outcome_from_result
from rubexp.pipeline.executors import ExecutorSpec

__all__ = [
    "is_run_dir", "discover_runs", "process_one", "run_batch", "ProcessFn",
    "BatchResult", "RunOutcome", "claim_out_dir", "check_out_dir", "OUT_MARKER",
]

#: The file that marks a folder as a batch's own output folder (``--out``, pipeline ``out``).
OUT_MARKER = ".rubexp-batch"

#: The processing function a batch calls: ``process_run`` or a stand-in with its signature
#: ``fn(run_dir, *, out_dir, settings, only, force, report) -> RunResult``.
ProcessFn = Callable[..., Any]
_NOT_RUNS = {"results", "records", "baseline", "__pycache__"}


def is_run_dir(path: str | Path) -> bool:
    """True when ``path`` is a run directory: it holds ``rig.toml`` and a ``records/`` folder."""
    p = Path(path)
    return (p / "rig.toml").is_file() and (p / "records").is_dir()


def discover_runs(root: str | Path) -> tuple[Path, ...]:
    """Every run directory at or under ``root``, sorted by path.

    A run's own folders, ``results/`` folders and hidden folders are not searched; symbolic
    links to folders are followed (once: a link cycle is not walked twice).

    Raises
    ------
    SettingsError
        When ``root`` is not a directory.
    """
    root = Path(root)
    if not root.is_dir():
        raise SettingsError("no such directory", source=root,
                            expected="a run directory or a folder of run directories")
    found: list[Path] = []
    seen: set[str] = set()
    stack = [root]
    while stack:
        d = stack.pop()
        real = os.path.realpath(d)
        if real in seen:
            continue
        seen.add(real)
        if is_run_dir(d):
            found.append(d)
            continue
        try:
            entries = list(os.scandir(d))
        except OSError:
            continue
        for e in entries:
            if e.name.startswith(".") or e.name in _NOT_RUNS:
                continue
            if e.is_dir(follow_symlinks=True):
                stack.append(Path(e.path))
    return tuple(sorted(found, key=lambda p: p.as_posix()))


def _run_name(run_dir: Path, base: Path) -> str:
    try:
        return Path(os.path.relpath(run_dir, base)).as_posix()
    except ValueError:  # pragma: no cover - different drives on Windows
        return run_dir.as_posix()


def process_one(
    process_fn: ProcessFn | None,
    run: str,
    run_dir: str,
    out_dir: str | None,
    settings: dict[str, Any] | None,
    only: tuple[str, ...] | None,
    force: bool,
    report: Any,
) -> RunOutcome:
    """Process one run in a worker and return its small summary (never raises for a bad run).

    Parameters
    ----------
    process_fn : callable or None
        The processing function (None: ``rubexp.pipeline.process.process_run``, with the plain
        ``settings`` turned into ``ProcessSettings`` here, in the worker).
    run : str
        The run's name in the batch.
    run_dir, out_dir : str
        The run directory and where its results go (None: the run's ``results/``).
    settings : dict or None
        Plain processing settings.
    only, force, report
        Passed to the processing function.

    Returns
    -------
    RunOutcome
        ``failed`` with the reason when the function raised; otherwise built from its result.
    """
    t0 = time.perf_counter()
    try:
        if process_fn is None:
            from rubexp.pipeline.process import ProcessSettings, process_run

            fn: ProcessFn = process_run
            arg: Any = (None if settings is None
                        else ProcessSettings.from_dict(settings, source="batch settings"))
        else:
            fn, arg = process_fn, settings
        extra: dict[str, Any] = {"jobs": 1} if process_fn is None else {}  # in a worker
        result = fn(run_dir, out_dir=out_dir, settings=arg, only=only, force=force,
                    report=report, **extra)
    except RubexpError as exc:
        return RunOutcome(run, run_dir, out_dir, "failed", str(exc),
                          elapsed_s=time.perf_counter() - t0)
    except OSError as exc:  # the environment (disk full, read-only, permission)
        return RunOutcome(run, run_dir, out_dir, "failed", os_error_message(exc),
                          elapsed_s=time.perf_counter() - t0)
    except Exception as exc:  # a bug on one run must not cost the others
        where = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
        at = f" (at {Path(where.filename).name}:{where.lineno})" if where else ""
        return RunOutcome(run, run_dir, out_dir, "failed",
                          f"internal error {type(exc).__name__}: {exc}{at}",
                          elapsed_s=time.perf_counter() - t0)
    return outcome_from_result(run, run_dir, result, time.perf_counter() - t0)


@dataclass(frozen=True)
class _Task:
    run: str
    run_dir: str
    out_dir: str | None


_CRASH_REASON = "the worker process died while processing this run (crash, os._exit or kill)"


def _run_whole_runs(tasks: Sequence[_Task], spec: ExecutorSpec, args: Callable[[_Task], tuple],
                    done_cb: Callable[[RunOutcome], None]) -> str:
    """Run each run as one task (a stand-in ``process_fn``) on executors of ``spec``."""
    from rubexp.pipeline.task_pool import Task, TaskQueue, run_tasks

    by_run = {t.run: t for t in tasks}

    def failed(task: Task, why: str) -> None:
        t = by_run[task.tag]
        done_cb(RunOutcome(t.run, t.run_dir, t.out_dir, "failed", why))

    queue = TaskQueue(Task(process_one, args(t), t.run) for t in tasks)
    return run_tasks(queue, spec, lambda task, result: done_cb(result),
                     lambda task: failed(task, _CRASH_REASON), failed)


def _lock_runs(tasks: Sequence[_Task], locks: contextlib.ExitStack, wait: bool,
               on_wait: Callable[[str], None] | None, done: Callable[[RunOutcome], None]
               ) -> list[_Task]:
    """Lock each run's results folder into ``locks``; returns the runs locked (a run whose
    folder another process holds, with ``wait`` False, is a failed outcome given to ``done``)."""
    from rubexp.atomic.lock import LockedError
    from rubexp.pipeline.process import results_lock
    from rubexp.results import results_dir

    free = []
    for t in tasks:
        if not Path(t.run_dir).is_dir():
            free.append(t)
            continue
        try:
            locks.enter_context(results_lock(results_dir(t.run_dir, t.out_dir), wait=wait,
                                             on_wait=on_wait, what="rubexp batch"))
        except LockedError as exc:
            done(RunOutcome(t.run, t.run_dir, t.out_dir, "failed", str(exc.strerror)))
            continue
        free.append(t)
    return free


def _plain_settings(settings: Any, process_fn: ProcessFn | None) -> dict[str, Any] | None:
    if settings is None:
        return None
    if hasattr(settings, "to_dict") and not isinstance(settings, Mapping):
        return dict(settings.to_dict())
    if not isinstance(settings, Mapping):
        raise SettingsError(f"got {type(settings).__name__}", field="settings",
                            expected="a mapping or ProcessSettings")
    if process_fn is None:  # validate now, once, rather than in every worker
        from rubexp.pipeline.process import ProcessSettings

        return dict(ProcessSettings.from_dict(dict(settings), source="settings").to_dict())
    return dict(settings)


def check_out_dir(out_dir: str | Path, *, source: str | None = None,
                  field: str = "out_dir") -> Path:
    """Refuse an output folder that is not the batch's to write into (see
    :func:`claim_out_dir`); returns it as a Path.

    Raises
    ------
    SettingsError
        For an existing folder with other content and no :data:`OUT_MARKER`, or a path that
        is not a folder (``field`` and ``source`` name where the path was given).
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise SettingsError(f"{out} is not a folder", source=source, field=field,
                            expected="a folder for the batch's results")
    if out.is_dir() and not (out / OUT_MARKER).is_file():
        held = sorted(p.name for p in out.iterdir())
        if held:
            shown = ", ".join(held[:3]) + (", ..." if len(held) > 3 else "")
            raise SettingsError(
                f"{out} already holds other files ({shown}) and is not a results folder of "
                "rubexp batch", source=source, field=field,
                expected="a new or empty folder, or one an earlier `rubexp batch` made")
    return out


def claim_out_dir(out_dir: str | Path, *, source: str | None = None,
                  field: str = "out_dir") -> Path:
    """Make ``out_dir`` the batch's output folder, or refuse it.

    A folder that does not exist is created and marked (:data:`OUT_MARKER`); one that exists
    is taken when it carries the marker (an earlier batch made it) or is empty, and refused
    otherwise (:func:`check_out_dir`): a batch never writes beside what a folder holds.

    Raises
    ------
    SettingsError
        As :func:`check_out_dir`.
    OSError
        When the folder or its marker cannot be written.
    """
    out = check_out_dir(out_dir, source=source, field=field)
    if not (out / OUT_MARKER).is_file():
        atomic_write_text(out / OUT_MARKER, json.dumps({"made_by": "rubexp batch"}) + "\n")
    return out


def _collect_runs(runs: str | Path | Iterable[str | Path]) -> tuple[list[Path], Path]:
    if isinstance(runs, str | Path):
        root = Path(runs)
        found = list(discover_runs(root))
        return found, (root.parent if is_run_dir(root) else root)
    found = []
    for r in runs:
        found.extend(discover_runs(r))
    if not found:
        return [], Path.cwd()
    base = Path(os.path.commonpath([os.path.abspath(p.parent) for p in found]))
    return found, base


def run_batch(
    runs: str | Path | Iterable[str | Path],
    *,
    out_dir: str | Path | None = None,
    settings: Mapping[str, Any] | Any | None = None,
    only: Sequence[str] | None = None,
    force: bool = False,
    report: Any = None,
    executor: ExecutorSpec | None = None,
    process_fn: ProcessFn | None = None,
    progress: Callable[[int, int, RunOutcome | None], None] | None = None,
    campaign: bool = True,
    wait: bool = True,
    on_wait: Callable[[str], None] | None = None,
) -> BatchResult:
    """Reprocess every run directory under a root (or in a list) and join their results.

    Parameters
    ----------
    runs : str, Path or iterable of them
        A campaign root searched with :func:`discover_runs`, or several roots / run
        directories. Run names are paths relative to the root (for a list: to the deepest
        folder holding them all).
    out_dir : str or Path, optional
        Write each run's results to ``out_dir/<run name>/`` and the campaign table to
        ``out_dir``; by default each run writes to its ``results/`` and the table goes to
        the root.
    settings : mapping or ProcessSettings, optional
        Processing settings, validated here (for the default ``process_fn``) and sent to the
        workers as a plain dict.
    only : sequence of str, optional
        Products to make (None: all).
    force : bool
        Reprocess runs whose results are up to date.
    report : bool or iterable of str, optional
        Passed to ``process_run``'s ``report`` argument (True: the report with PNG figures;
        formats such as ``("png", "pdf")``: with those).
    executor : ExecutorSpec, optional
        Where to run (default: a local process pool with one worker per CPU).
    process_fn : callable, optional
        The processing function (default ``rubexp.pipeline.process.process_run``); a
        module-level function, so that it pickles by reference.
    progress : callable, optional
        ``progress(n_done, n_total, outcome)``, called in this process once before the first
        run (``n_done=0``, ``outcome=None``) and then with each :class:`RunOutcome` as it
        arrives.
    campaign : bool
        Write the campaign table ``campaign.csv``.
    wait, on_wait
        As :func:`~rubexp.pipeline.process.process_run`: each run's results folder is
        locked for the batch (waiting while another process writes it, or with
        ``wait=False`` that run fails at once, naming the other process).

    Returns
    -------
    BatchResult
        One outcome per run that finished, in run order, and the campaign table's path. A
        ``KeyboardInterrupt`` (or the command line's SIGTERM, a subclass) stops the workers
        and ends the batch early with ``interrupted=True``.

    Raises
    ------
    SettingsError
        For bad settings, a root that is not a folder, an ``out_dir`` that is not the
        batch's (:func:`claim_out_dir`), or an executor that cannot be opened.
    """
    t0 = time.perf_counter()
    spec = executor if executor is not None else ExecutorSpec()
    plain = _plain_settings(settings, process_fn)
    if isinstance(only, str):
        only = [only]
    only_t = None if only is None else tuple(str(p) for p in only)
    if process_fn is None and only_t is not None:  # refuse an unknown output before starting
        from rubexp.pipeline.process import resolve_outputs

        only_t = resolve_outputs(only_t)
    if process_fn is None and report is not None and not isinstance(report, bool):
        from rubexp.report.style import report_formats

        report = report_formats(report)  # a bad format refused before starting
    found, base = _collect_runs(runs)
    out = None if out_dir is None or not found else claim_out_dir(out_dir)
    if found:
        remove_tmp_files(out or base, name=CAMPAIGN_CSV)  # a table cut short by a kill
    tasks = []
    for run_dir in found:
        name = _run_name(run_dir, base)
        run_out = None if out is None else str(out / name)
        tasks.append(_Task(name, str(run_dir), run_out))
    if process_fn is None and spec.kind == "process":
        # rubexp's own tasks only (a stand-in may live in the caller's __main__)
        spec = dataclasses.replace(spec, import_main=False)
        if tasks and spec.mp_context == "forkserver":
            from rubexp.pipeline.executors import BATCH_PRELOAD, prestart_pool

            prestart_pool(BATCH_PRELOAD)  # its workers run whole runs (a no-op once it runs)

    outcomes: dict[str, RunOutcome] = {}

    def done(outcome: RunOutcome) -> None:
        outcomes[outcome.run] = outcome
        if progress is not None:
            progress(len(outcomes), len(tasks), outcome)

    interrupted = ""
    description = spec.describe()
    if progress is not None:
        progress(0, len(tasks), None)
    locks = contextlib.ExitStack()
    try:
        if tasks and process_fn is None:  # records are the unit of work
            from rubexp.pipeline.batch_records import RunJob, run_record_batch

            free = _lock_runs(tasks, locks, wait, on_wait, done)
            description = run_record_batch(
                [RunJob(t.run, t.run_dir, t.out_dir, plain, only_t, force, report)
                 for t in free], spec, done)
        elif tasks:  # a stand-in processes whole runs
            description = _run_whole_runs(tasks, spec, lambda t: (
                process_fn, t.run, t.run_dir, t.out_dir, plain, only_t, force, report), done)
    except KeyboardInterrupt as exc:  # SIGINT, or SIGTERM mapped by the command line
        interrupted = str(getattr(exc, "signal_name", "SIGINT"))
    finally:
        locks.close()
    ordered = tuple(outcomes[t.run] for t in tasks if t.run in outcomes)
    notes: tuple[str, ...] = ()
    csv_path, campaign_error = None, ""
    if campaign and ordered and not interrupted:
        table, notes = build_campaign(ordered)
        if len(table):
            try:
                csv_path = str(write_campaign(table, (out or base) / CAMPAIGN_CSV))
            except OSError as exc:
                campaign_error = "campaign table not written: " + os_error_message(exc)
    elif interrupted:
        notes = ("campaign table not written: the batch was interrupted",)
    return BatchResult(root=str(base), outcomes=ordered, campaign_csv=csv_path,
                       executor=description, elapsed_s=time.perf_counter() - t0,
                       interrupted=bool(interrupted), notes=notes, n_runs=len(tasks),
                       interrupted_by=interrupted, campaign_error=campaign_error)

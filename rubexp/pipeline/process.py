"""Processing of one run directory: records -> speed, whirl, runout, regime (+ provenance).

:func:`process_run` is the Python API behind ``rubexp process RUN_DIR``. It fingerprints
everything it will read (rig, records, baseline, settings, version), returns the results
already on disk when they are whole and fresh, and otherwise reads the run lazily, asks the
product graph only for what the requested outputs need, reuses per-record products cached
for unchanged records, and writes the results set as one unit (:class:`~rubexp.results.
ResultsWriter`). A bad record is reported and skipped; the others are processed.

A record is the unit of work (:mod:`rubexp.pipeline.record_work`): with ``jobs`` > 1 the
records (and the eccentricity's baseline records, as one more unit) are processed on a local
pool of guarded workers (:class:`~rubexp.pipeline.executors.GuardedProcessPool`) while this
process streams their outcomes into the results set in record order; the run-level steps
follow their records (:mod:`rubexp.pipeline.assemble`). The results are those of processing
the records one after the other, to the byte.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from rubexp._validate import RubexpError, SettingsError, check_number
from rubexp.atomic import os_error_message
from rubexp.atomic.lock import LockedError
from rubexp.pipeline.assemble import (
    EccentricityOutcome,
    Progress,
    RunAssembler,
    RunPlan,
    catch_write_failure,
    compute_eccentricity,
    draw_report,
    eccentricity_failed,
    load_cached,
)
from rubexp.pipeline.fingerprint import fingerprint_run
from rubexp.pipeline.freshness import freshness, is_up_to_date, resolve_outputs
from rubexp.pipeline.record_work import RecordOutcome, compute_record, record_outputs
from rubexp.pipeline.settings import ProcessSettings
from rubexp.results import (
    ResultsError,
    RunResults,
    clean_leftovers,
    read_json,
    read_results,
    results_dir,
)

__all__ = ["process_run", "resolve_outputs", "freshness", "is_up_to_date", "Progress",
           "plan_run", "assemble_run", "resolve_jobs", "results_lock"]

#: Record outcome of a worker that died on it.
CRASHED = "the worker process died while processing this record (crash, os._exit or kill)"


def process_run(
    run_dir: str | Path,
    *,
    out_dir: str | Path | None = None,
    settings: ProcessSettings | Mapping[str, Any] | None = None,
    only: Iterable[str] | str | None = None,
    force: bool = False,
    report: bool | Iterable[str] | None = None,
    progress: Progress | None = None,
    jobs: int | None = None,
    wait: bool = True,
    on_wait: Callable[[str], None] | None = None,
) -> RunResults:
    """Process one run directory.

    Parameters
    ----------
    run_dir : str or Path
        A run directory (``rig.toml``, ``records/``, optional ``baseline/``).
    out_dir : str or Path, optional
        Where results go (default ``RUN_DIR/results``).
    settings : ProcessSettings or mapping, optional
        Processing settings (defaults when omitted; ``rubexp settings`` lists them).
    only : str or iterable of str, optional
        Outputs to produce, among :data:`rubexp.pipeline.settings.OUTPUTS`; the product graph
        computes nothing else. Default: all.
    force : bool
        Redo everything, even what is fresh (no cache, no skip).
    report : bool or iterable of str, optional
        Also write the report (``results/report/``); default False. True: its figures in
        PNG (:data:`~rubexp.report.style.DEFAULT_REPORT_FORMATS`); formats such as
        ``("png", "pdf")``: in those (PNG always). A report whose files are missing,
        damaged, older than the results or lacking a format asked for is drawn again.
    progress : callable, optional
        ``progress(n_done, n_total, record_name)`` after each record.
    jobs : int, optional
        Worker processes for the records (default: the CPUs this process may use; 1: all in
        this process). Never more than there are records to compute; the results are the
        same whatever the number.
    wait : bool
        While another process writes the same results folder (its lock,
        :class:`~rubexp.atomic.lock.FolderLock`), wait for it (default) and then carry on
        (usually finding its results fresh); with False the run fails at once, naming it.
    on_wait : callable, optional
        ``on_wait(line)``, called once when this call has to wait, with a line naming the
        process it waits for.

    Returns
    -------
    RunResults
        ``status`` is ``"skipped"`` when the results on disk were fresh (read back),
        ``"failed"`` when the run as a whole could not be processed (``message`` says why;
        nothing was written), else ``"processed"``; failed records are in ``failures``.

    Raises
    ------
    RubexpError
        For bad arguments (unknown or no output, bad settings).

    Examples
    --------
    >>> import rubexp, tempfile, pathlib
    >>> run = rubexp.simulate_run("choi1994-case1", pathlib.Path(tempfile.mkdtemp()) / "run",
    ...                           speeds_hz=[5.0, 12.0], sweep="up", baseline=False)
    >>> res = rubexp.process_run(run, only=["whirl", "regime"])
    >>> res.status, res.n_failed, len(res.table)
    ('processed', 0, 2)
    >>> rubexp.process_run(run, only="whirl").status    # fresh: read back, nothing computed
    'skipped'
    """
    t0 = time.perf_counter()
    n_jobs = resolve_jobs(jobs)
    report = _report_arg(report)
    out = results_dir(run_dir, out_dir)
    try:
        # (no run directory: nothing to lock, and plan_run says so)
        lock = (results_lock(out, wait=wait, on_wait=on_wait) if Path(run_dir).is_dir()
                else contextlib.nullcontext())
    except LockedError as exc:
        return _failed(Path(run_dir), out, settings if isinstance(settings, ProcessSettings)
                       else ProcessSettings(), str(exc.strerror))
    with lock:
        return _process_locked(run_dir, out_dir, settings, only, force, report, progress,
                               n_jobs, t0)


def results_lock(out: Path, *, wait: bool = True, on_wait: Callable[[str], None] | None = None,
                 what: str = "rubexp process") -> contextlib.AbstractContextManager[Any]:
    """The lock of results folder ``out``, held (:class:`~rubexp.atomic.lock.FolderLock`);
    a folder where no lock can be made (read-only, no permission) is not locked: nothing can
    be written there, which the writer reports. ``what``: what this process does, for the
    line another writer shows.

    Raises
    ------
    LockedError
        When another process holds it and ``wait`` is False.
    """
    from rubexp.atomic.lock import FolderLock

    lock = FolderLock(out, wait=wait, on_wait=on_wait, what=what)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)  # (the writer makes it anyway)
        lock.acquire()
    except LockedError:
        raise
    except OSError:
        return contextlib.nullcontext()
    return lock


def _process_locked(run_dir: str | Path, out_dir: str | Path | None, settings: Any,
                    only: Iterable[str] | str | None, force: bool,
                    report: bool | tuple[str, ...],
                    progress: Progress | None, n_jobs: int, t0: float) -> RunResults:
    """:func:`process_run` once its results folder is locked."""
    with EarlyEccentricity(enabled=n_jobs > 1 and _server_ready()) as early:
        planned = plan_run(run_dir, out_dir=out_dir, settings=settings, only=only,
                           force=force, report=report, prestart=n_jobs > 1, jobs=n_jobs,
                           early=early)
        if isinstance(planned, RunResults):
            return planned.replace(elapsed_s=time.perf_counter() - t0)
        ahead = None
        if n_jobs > 1:
            from rubexp.pipeline.import_ahead import ASSEMBLY_MODULES, REPORT_MODULES, import_ahead

            # what the serial steps after the records import, while this process waits for
            # the pool's server and the workers
            ahead = import_ahead(ASSEMBLY_MODULES + (REPORT_MODULES if report else ()))
        res = assemble_run(planned, jobs=n_jobs, progress=progress, early=early)
        if ahead is not None:
            # (its imports done before this process goes on; not when the run was
            # interrupted: the unwinding must not wait on it, the daemon ends with the process)
            ahead.join(60.0)
    if report and res.status != "failed":
        if progress is not None:  # the figures take seconds: say what is going on
            progress(planned.n_records, planned.n_records, "drawing the report")
        res = draw_report(res, planned.outputs, force=force, jobs=n_jobs, formats=report,
                          progress=progress)
    return res.replace(elapsed_s=time.perf_counter() - t0)


def _report_arg(report: bool | Iterable[str] | None) -> bool | tuple[str, ...]:
    """``process_run``'s ``report`` validated: a bool, or the report's formats."""
    if report is None or isinstance(report, bool):
        return bool(report)
    from rubexp.report.style import report_formats

    return report_formats(report)


#: A pool server this old has its preload imported (this machine: about 1 s, 2 s loaded).
SERVER_BOOT_S = 3.0


def _server_ready() -> bool:
    """Whether the pool's server is up (started more than :data:`SERVER_BOOT_S` ago): a
    worker asked of a server that is still importing blocks this process until it is done,
    and the records are better opened meanwhile."""
    from rubexp.pipeline.executors import pool_server_age_s

    age = pool_server_age_s()
    return age is not None and age > SERVER_BOOT_S


def resolve_jobs(jobs: int | None) -> int:
    """Worker processes for ``jobs`` (None: the CPUs available), validated; never more than
    the CPUs available (the command line says so when it caps ``--jobs``)."""
    from rubexp.pipeline.executors import default_jobs

    if jobs is None:
        return default_jobs()
    check_number(jobs, "jobs", integer=True, minimum=1, error=SettingsError)
    return min(int(jobs), default_jobs())


def plan_run(
    run_dir: str | Path,
    *,
    out_dir: str | Path | None = None,
    settings: ProcessSettings | Mapping[str, Any] | None = None,
    only: Iterable[str] | str | None = None,
    force: bool = False,
    report: bool | Iterable[str] | None = None,
    prestart: bool = False,
    jobs: int = 1,
    early: EarlyEccentricity | None = None,
) -> RunPlan | RunResults:
    """The first step of :func:`process_run`: what to process, or the finished results.

    Returns the results on disk (``"skipped"``, with the report drawn when asked and stale)
    when they are whole and fresh, a ``"failed"`` :class:`RunResults` when the run cannot be
    processed at all, and otherwise the :class:`~rubexp.pipeline.assemble.RunPlan`.
    ``prestart``: start the local pool's server while the run is being opened (its records
    are to be processed on it); ``jobs``: workers for a stale report's figures; ``early``:
    where the eccentricity is fitted while the records are opened (:class:`EarlyEccentricity`).
    """
    t0, t0_wall = time.perf_counter(), time.time()
    run_path = Path(run_dir)
    if not isinstance(settings, ProcessSettings):
        settings = ProcessSettings.from_dict(settings or {})
    outputs = resolve_outputs(only)
    out = results_dir(run_path, out_dir)
    settings_hash = settings.settings_hash()

    def failed(message: str) -> RunResults:
        return _failed(run_path, out, settings, message, time.perf_counter() - t0)

    from rubexp.io import read_run
    from rubexp.io.run import open_baseline
    from rubexp.rig import load_rig

    if not run_path.is_dir():
        return failed(f"{run_path}: no such run directory (expected a folder with rig.toml "
                      "and records/)")
    try:
        rig = load_rig(run_path)
        fp = fingerprint_run(run_path, rig, settings_hash)
    except RubexpError as exc:
        return failed(str(exc))
    except OSError as exc:  # an input that cannot be read (permission, I/O error)
        return failed(os_error_message(exc))
    clean_leftovers(out)  # what a killed writer left (never a live one's; never raises)
    stale = "forced" if force else freshness(out, fp, outputs)
    if stale is None:
        try:
            res = read_results(out).replace(status="skipped", message="up to date")
        except ResultsError as exc:  # changed between the check and the read
            stale = str(exc)
        else:
            if report:
                res = draw_report(res, outputs, force=False, jobs=jobs, formats=report)
            return res.replace(elapsed_s=time.perf_counter() - t0)
    if prestart and sum(1 for k in fp.files if k.startswith("records/")) > 1:
        from rubexp.pipeline.executors import REPORT_PRELOAD, prestart_pool

        # the pool's server imports while the run is opened (matplotlib too when the
        # report's figures are to be drawn on it)
        prestart_pool(REPORT_PRELOAD if report else ())
    try:
        baseline = None
        if early is not None and early.enabled and "eccentricity" in outputs:
            # the baseline first: its fit runs on a worker while the records are opened here
            baseline = open_baseline(run_path, rig)
            early.submit(rig, settings, baseline[0])
        run = read_run(run_path, baseline=baseline)
    except RubexpError as exc:
        return failed(str(exc))
    except OSError as exc:
        return failed(os_error_message(exc))
    if not run.records and not run.failures:
        return failed(f"{run_path / 'records'}: no records (expected one record file per "
                      "acquisition: .h5, .csv + .toml or .mat)")
    return RunPlan(
        run_dir=str(run_path), out_dir=str(out), rig=run.rig, settings=settings,
        outputs=outputs, fingerprint=fp, reason=stale, force=force, records=run.records,
        baseline=run.baseline, open_failures=tuple((str(p), str(e)) for p, e in run.failures),
        n_records=len(run.records) + sum(1 for p, _ in run.failures
                                         if Path(p).parent.name == "records"),
        t0_wall=t0_wall, notes=replaced_outputs(out, outputs))


def replaced_outputs(out: Path, outputs: tuple[str, ...]) -> tuple[tuple[str, str], ...]:
    """A warning when the results about to be written hold fewer outputs than those on disk
    (``--only`` over a full set): what the new set no longer holds, so that a narrower set
    never replaces a fuller one without a word."""
    prov = read_json(out / "provenance.json")
    before = prov.get("outputs") if isinstance(prov, dict) else None
    if not isinstance(before, list):
        return ()
    lost = [str(o) for o in before if o not in outputs]
    if not lost:
        return ()
    return ((str(out), f"replaces results that also held {', '.join(lost)} (now only "
                       f"{', '.join(outputs)}): process without --only to have them again"),)


def _failed(run_path: Path, out: Path, settings: ProcessSettings, message: str,
            elapsed_s: float = 0.0) -> RunResults:
    return RunResults(str(run_path), str(out), "failed", message=message,
                      provenance={"settings": settings.to_dict(),
                                  "settings_hash": settings.settings_hash()},
                      elapsed_s=elapsed_s)


def assemble_run(plan: RunPlan, *, jobs: int = 1, progress: Progress | None = None,
                 early: EarlyEccentricity | None = None) -> RunResults:
    """Process a planned run's records (``jobs`` > 1: on a local pool) and write its results.

    Records whose cache entry is fresh are read from it; the others, and the eccentricity
    (unless ``early`` fitted it already), are computed. A results set that cannot be written
    is a ``"failed"`` result (one line: the file and why; the earlier set untouched).
    """
    ecc_early = early is not None and early.submitted and plan.wants_eccentricity
    out = Path(plan.out_dir)
    n = len(plan.records)
    cached = [load_cached(plan, i) for i in range(n)]
    todo = [i for i in range(n) if cached[i] is None and record_outputs(plan.outputs)]
    n_units = len(todo) + (1 if plan.wants_eccentricity and not ecc_early else 0)
    with catch_write_failure(out) as caught, RunAssembler(plan, progress) as asm:
        for i in range(n):
            entry = cached[i]
            cached[i] = None
            if entry is not None:
                # written now when every record before it is; else read again when it is due
                # (so that memory holds no more than the records in flight)
                asm.add(entry if asm.n_done == i else RecordOutcome(i, cached=True,
                                                                     deferred=True))
            elif not record_outputs(plan.outputs):  # the record adds nothing
                asm.add(RecordOutcome(i))
        if min(jobs, n_units) > 1:
            ecc = _on_pool(plan, todo, asm, min(jobs, n_units), eccentricity=not ecc_early)
        else:
            for i in todo:
                asm.add(compute_record(plan.task(i)))
            ecc = (compute_eccentricity(plan.rig, plan.settings, plan.baseline)
                   if plan.wants_eccentricity and not ecc_early else None)
        if ecc_early:
            assert early is not None
            ecc = early.outcome(plan)
        res = asm.finish(ecc)
    if caught:  # no space, read-only, permission, or not a results folder: nothing replaced
        return _failed(Path(plan.run_dir), out, plan.settings, caught[0])
    return res


def _on_pool(plan: RunPlan, todo: list[int], asm: RunAssembler, n_workers: int, *,
             eccentricity: bool = True) -> EccentricityOutcome | None:
    """Compute records ``todo`` (and the eccentricity, when asked for) on a local pool,
    adding each outcome to ``asm`` as it arrives; returns the eccentricity."""
    from rubexp.pipeline.executors import ExecutorSpec
    from rubexp.pipeline.task_pool import Task, TaskQueue, run_tasks

    ecc: list[EccentricityOutcome] = []
    queue = TaskQueue()
    if plan.wants_eccentricity and eccentricity:  # first: the baseline is a longer unit
        queue.push(Task(compute_eccentricity, (plan.rig, plan.settings, plan.baseline),
                        "eccentricity", (0,)))
    for i in todo:
        queue.push(Task(compute_record, (plan.task(i),), i, (1, i)))

    def done(task: Task, result: Any) -> None:
        if task.tag == "eccentricity":
            ecc.append(result)
        else:
            asm.add(result)

    def lost(task: Task, why: str = CRASHED) -> None:
        if task.tag == "eccentricity":
            ecc.append(eccentricity_failed(plan, why))
        else:
            asm.add(RecordOutcome(task.tag, failure=(plan.records[task.tag].source, why)))

    spec = ExecutorSpec(kind="process", jobs=n_workers, import_main=False)
    run_tasks(queue, spec, done, lost, lost)
    return ecc[0] if ecc else None


class EarlyEccentricity:
    """The eccentricity fitted on a worker of its own while the run's records are opened.

    Opening the records (their metadata) takes this process about 0.3 s for the case-1
    sample, during which a pool would have nothing to do: the baseline is opened first and
    its fit (:func:`~rubexp.pipeline.assemble.compute_eccentricity`) submitted to a
    one-worker pool, which ends with the context. Used once the pool's server is up (a
    worker asked of a server still importing would hold this process until it is, instead
    of opening the records meanwhile). Disabled (``enabled=False``) it does
    nothing and the eccentricity is computed with the records as before. The outcome is the
    same either way; a worker that died on it or an error gives the eccentricity's failure.
    """

    def __init__(self, *, enabled: bool) -> None:
        self.enabled = enabled
        self._stack: Any = None
        self._future: Any = None

    @property
    def submitted(self) -> bool:
        """Whether the fit was given to the worker."""
        return self._future is not None

    def __enter__(self) -> EarlyEccentricity:
        import contextlib

        self._stack = contextlib.ExitStack()
        return self

    def __exit__(self, *exc: Any) -> None:
        # the exception goes on to the pool's context (interrupted: its worker is stopped)
        self._stack.__exit__(*exc)

    def submit(self, rig: Any, settings: ProcessSettings, baseline: tuple[Any, ...]) -> None:
        """Fit the eccentricity from ``baseline`` on the worker (once)."""
        from rubexp.pipeline.executors import ExecutorSpec, open_executor

        if self._future is not None or self._stack is None:
            return
        handle = self._stack.enter_context(open_executor(
            ExecutorSpec(kind="process", jobs=1, import_main=False)))
        self._future = handle.executor.submit(compute_eccentricity, rig, settings, baseline)

    def outcome(self, plan: RunPlan) -> EccentricityOutcome:
        """The fit's outcome (waits for it)."""
        from rubexp.pipeline.task_pool import is_crash

        exc = self._future.exception()
        if exc is None:
            return self._future.result()  # type: ignore[no-any-return]
        why = CRASHED if is_crash(exc) else f"executor error {type(exc).__name__}: {exc}"
        return eccentricity_failed(plan, why)

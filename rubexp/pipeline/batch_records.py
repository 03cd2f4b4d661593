"""A batch whose unit of work is a record: every run planned, its records processed, assembled.

The tasks of a run (all on the batch's executor: serial, the local pool or Dask, through
:func:`rubexp.pipeline.task_pool.run_tasks`):

1. its plan (:func:`plan_task`): fingerprints, freshness (an up-to-date run ends here:
   skipped, its report drawn when asked), the run opened, cached records found;
2. one task per record to compute (:func:`~rubexp.pipeline.record_work.compute_record`;
   on Dask, chunks of consecutive records, :func:`record_chunks`, each record of a chunk
   that killed its worker tried again alone) and one for the eccentricity from its baseline
   records;
3. once all of them are back, its assembly (:func:`assemble_task`): the results set written
   in record order, the run-level steps, the report.

Records are taken run after run, so that a long run and a short one keep every worker busy
to the end, and the assembly of a finished run goes before any other task (its outcomes
leave this process's memory). A task that kills its worker even when run alone fails only
itself: a record is reported as failed in its run, which is still assembled; a plan or an
assembly fails its run.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rubexp._validate import RubexpError
from rubexp.atomic import os_error_message
from rubexp.pipeline.assemble import (
    EccentricityOutcome,
    RunAssembler,
    RunPlan,
    catch_write_failure,
    compute_eccentricity,
    draw_report,
    eccentricity_failed,
    load_cached,
)
from rubexp.pipeline.batch_result import RunOutcome, outcome_from_result
from rubexp.pipeline.executors import ExecutorSpec
from rubexp.pipeline.record_work import (
    RecordOutcome,
    compute_record,
    compute_records,
    internal_error,
)
from rubexp.pipeline.task_pool import Task, TaskQueue, run_tasks

__all__ = ["RunJob", "plan_task", "assemble_task", "run_record_batch"]

_CRASH_RECORD = "the worker process died while processing this record (crash, os._exit or kill)"
_CRASH_RUN = "the worker process died while processing this run (crash, os._exit or kill)"
_CRASH_ECC = ("the worker process died while fitting the eccentricity from the baseline "
              "records (crash, os._exit or kill)")
# which task goes first: a run's assembly, its eccentricity, its records, the next plan
_ASSEMBLE, _ECC, _RECORD, _PLAN = range(4)
#: On Dask, records go in chunks of at most this many records and this much signal, at
#: least eight chunks a run: the scheduler and client cost the batch's process about 7 ms of
#: CPU per task, as much as a fifth of a short record's processing (the local pool: 0.3 ms).
CHUNK_RECORDS = 4
CHUNK_SECONDS = 10.0
MIN_CHUNKS = 8


def record_chunks(durations_s: Sequence[float], todo: Sequence[int], chunked: bool
                  ) -> list[tuple[int, ...]]:
    """``todo`` (record indices) in consecutive chunks (see :data:`CHUNK_RECORDS`); one
    record a chunk when ``chunked`` is False."""
    if not chunked:
        return [(i,) for i in todo]
    most = max(1, min(CHUNK_RECORDS, len(todo) // MIN_CHUNKS))
    chunks: list[tuple[int, ...]] = []
    cur: list[int] = []
    length = 0.0
    for i in todo:
        d = float(durations_s[i])
        if cur and (len(cur) >= most or length + d > CHUNK_SECONDS):
            chunks.append(tuple(cur))
            cur, length = [], 0.0
        cur.append(i)
        length += d
    if cur:
        chunks.append(tuple(cur))
    return chunks


@dataclass(frozen=True)
class RunJob:
    """One run of the batch: its name, folder, output folder and the processing asked for."""

    run: str
    run_dir: str
    out_dir: str | None
    settings: dict[str, Any] | None
    only: tuple[str, ...] | None
    force: bool
    report: Any


def _failed(job: RunJob, reason: str, t0: float) -> RunOutcome:
    return RunOutcome(job.run, job.run_dir, job.out_dir, "failed", reason,
                      elapsed_s=time.perf_counter() - t0)


def _guard(job: RunJob, t0: float, fn: Callable[[], Any]) -> Any:
    """``fn()``, or the run's failed outcome when it raised (never raises for a bad run)."""
    try:
        return fn()
    except RubexpError as exc:
        return _failed(job, str(exc), t0)
    except OSError as exc:  # the environment (disk full, read-only, permission)
        return _failed(job, os_error_message(exc), t0)
    except Exception as exc:  # a bug on one run must not cost the others
        return _failed(job, internal_error(exc), t0)


def plan_task(job: RunJob) -> RunOutcome | tuple[RunPlan, tuple[int, ...]]:
    """Plan one run in a worker: its finished outcome (skipped, failed), or the plan and the
    records to compute (those without a fresh cache entry)."""
    from rubexp.pipeline.process import plan_run
    from rubexp.pipeline.record_work import record_outputs
    from rubexp.pipeline.settings import ProcessSettings

    t0 = time.perf_counter()

    def plan() -> RunOutcome | tuple[RunPlan, tuple[int, ...]]:
        settings = (None if job.settings is None
                    else ProcessSettings.from_dict(job.settings, source="batch settings"))
        planned = plan_run(job.run_dir, out_dir=job.out_dir, settings=settings, only=job.only,
                           force=job.force, report=job.report)
        if not isinstance(planned, RunPlan):
            return outcome_from_result(job.run, job.run_dir, planned,
                                       time.perf_counter() - t0)
        todo = () if not record_outputs(planned.outputs) else tuple(
            i for i in range(len(planned.records)) if load_cached(planned, i) is None)
        return planned, todo

    return _guard(job, t0, plan)  # type: ignore[no-any-return]


def assemble_task(job: RunJob, plan: RunPlan, outcomes: Sequence[RecordOutcome],
                  eccentricity: EccentricityOutcome | None) -> RunOutcome:
    """Write one run's results from its records' outcomes (the records not among them are
    read from their cache entries), then its report when asked."""
    t0 = time.perf_counter()

    def assemble() -> RunOutcome:
        given: dict[int, RecordOutcome | None] = {o.index: o for o in outcomes}
        with catch_write_failure(Path(plan.out_dir)) as caught, RunAssembler(plan) as asm:
            for i in range(len(plan.records)):
                asm.add(given.pop(i, None) or RecordOutcome(i, cached=True, deferred=True))
            res = asm.finish(eccentricity)
        if caught:
            return _failed(job, caught[0], t0)
        if job.report and res.status != "failed":
            res = draw_report(res, plan.outputs, force=job.force, formats=job.report)
        return outcome_from_result(job.run, job.run_dir, res, time.perf_counter() - t0)

    return _guard(job, t0, assemble)  # type: ignore[no-any-return]


@dataclass
class _State:
    """A run in flight: its plan and what came back for it."""

    index: int
    job: RunJob
    plan: RunPlan | None = None
    outcomes: dict[int, RecordOutcome] = field(default_factory=dict)
    eccentricity: EccentricityOutcome | None = None
    pending: int = 0


def run_record_batch(jobs: Sequence[RunJob], spec: ExecutorSpec,
                     done_run: Callable[[RunOutcome], None]) -> str:
    """Process ``jobs`` record by record on executors of ``spec`` (see the module); calls
    ``done_run`` with each run's outcome as it finishes. Returns the executor's description.
    """
    states = [_State(i, job) for i, job in enumerate(jobs)]
    queue = TaskQueue(Task(plan_task, (s.job,), ("plan", s.index), (_PLAN, s.index))
                      for s in states)

    def push_records(st: _State, chunk: tuple[int, ...]) -> None:
        assert st.plan is not None
        if len(chunk) == 1:
            i = chunk[0]
            queue.push(Task(compute_record, (st.plan.task(i),), ("record", st.index, i),
                            (_RECORD, st.index, i)))
        else:
            queue.push(Task(compute_records, (tuple(st.plan.task(i) for i in chunk),),
                            ("records", st.index, chunk), (_RECORD, st.index, chunk[0])))

    def assemble(st: _State) -> None:
        assert st.plan is not None
        outs = [st.outcomes[i] for i in sorted(st.outcomes)]
        st.outcomes = {}
        queue.push(Task(assemble_task, (st.job, st.plan, outs, st.eccentricity),
                        ("assemble", st.index), (_ASSEMBLE, st.index)))

    def planned(st: _State, result: Any) -> None:
        if isinstance(result, RunOutcome):
            done_run(result)
            return
        plan, todo = result
        st.plan = plan
        if plan.wants_eccentricity:
            st.pending += 1
            queue.push(Task(compute_eccentricity, (plan.rig, plan.settings, plan.baseline),
                            ("eccentricity", st.index), (_ECC, st.index)))
        durations = [r.duration_s for r in plan.records]
        for chunk in record_chunks(durations, todo, chunked=spec.kind == "dask"):
            st.pending += len(chunk)
            push_records(st, chunk)
        if not st.pending:
            assemble(st)

    def arrived(st: _State, kind: str, item: Any, result: Any) -> None:
        if kind == "eccentricity":
            st.eccentricity = result
        else:
            st.outcomes[item] = result
        st.pending -= 1
        if not st.pending:
            assemble(st)

    def done(task: Task, result: Any) -> None:
        kind, index, *rest = task.tag
        st = states[index]
        if kind == "plan":
            planned(st, result)
        elif kind == "assemble":
            done_run(result)
        elif kind == "records":
            for i, outcome in zip(rest[0], result, strict=True):
                arrived(st, "record", i, outcome)
        else:  # a record, the eccentricity
            arrived(st, kind, rest[0] if rest else None, result)

    def failed(task: Task, why: str) -> None:
        kind, index, *rest = task.tag
        st = states[index]
        if kind in ("plan", "assemble"):
            done_run(RunOutcome(st.job.run, st.job.run_dir, st.job.out_dir, "failed", why))
            return
        assert st.plan is not None
        if kind == "eccentricity":
            arrived(st, kind, None, eccentricity_failed(st.plan, why))
            return
        for i in rest[0] if kind == "records" else rest[:1]:
            arrived(st, "record", i, RecordOutcome(i, failure=(st.plan.records[i].source, why)))

    def crashed(task: Task) -> None:
        kind, index, *rest = task.tag
        if kind == "records":  # one of them kills its worker: each again on its own
            for i in rest[0]:
                push_records(states[index], (i,))
            return
        failed(task, {"record": _CRASH_RECORD, "eccentricity": _CRASH_ECC}.get(kind,
                                                                             _CRASH_RUN))

    return run_tasks(queue, spec, done, crashed, failed)

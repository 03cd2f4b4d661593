"""Run tasks on an executor, recovering from worker deaths; tasks may add tasks as they finish.

One loop drives any :class:`concurrent.futures.Executor` opened from an
:class:`~rubexp.pipeline.executors.ExecutorSpec` (serial, the guarded local pool, Dask). A
:class:`Task` is a module-level function and its (picklable) arguments; the queue hands out
the task of lowest ``priority`` first, and the callbacks may put new tasks into it (a run's
records after its plan, its assembly after its records). At most ``max_in_flight`` tasks are
submitted at once, so a crashed local pool takes down only those: they are run again, each
alone on a fresh pool, so that only the task that kills its worker is reported as crashed
and no other is lost. :func:`pool_map` is the plain ``map`` of the same kind (the report's
figures): what a broken pool had not finished is done in the calling process.
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

from rubexp.pipeline.executors import ExecutorHandle, ExecutorSpec, open_executor, prestart_pool

__all__ = ["Task", "TaskQueue", "run_tasks", "is_crash", "pool_map"]


@dataclass(frozen=True)
class Task:
    """``fn(*args)`` to run on a worker; ``tag`` tells the callbacks what it was."""

    fn: Callable[..., Any]
    args: tuple[Any, ...]
    tag: Any = None
    priority: tuple[Any, ...] = field(default=(), compare=False)


class TaskQueue:
    """Tasks by ``priority`` (then first in, first out)."""

    def __init__(self, tasks: Iterable[Task] = ()) -> None:
        self._heap: list[tuple[tuple[Any, ...], int, Task]] = []
        self._seq = itertools.count()
        for t in tasks:
            self.push(t)

    def push(self, task: Task) -> None:
        """Queue ``task``."""
        heapq.heappush(self._heap, (task.priority, next(self._seq), task))

    def pop(self) -> Task:
        """The next task (lowest priority first)."""
        return heapq.heappop(self._heap)[2]

    def __len__(self) -> int:
        return len(self._heap)


def is_crash(exc: BaseException) -> bool:
    """Whether a task's exception means its worker died: a local pool breaks as a whole; Dask
    gives up on the tasks of a worker that died (KilledWorker), innocent ones included when
    they were queued on it."""
    return isinstance(exc, BrokenProcessPool) or type(exc).__name__ == "KilledWorker"


#: How often a batch with nothing finishing asks its executor whether it is stalled.
STALL_POLL_S = 2.0

Done = Callable[[Task, Any], None]
Failed = Callable[[Task, str], None]


def _drive(handle: ExecutorHandle, queue: TaskQueue, done: Done, error: Failed) -> list[Task]:
    """Run tasks from ``queue`` on one open executor; returns the tasks lost to worker deaths.

    After a local pool breaks nothing more is submitted to it (the rest stays queued). An
    executor that reports itself stalled fails every task still in flight or queued.
    """
    in_flight: dict[Future[Any], Task] = {}
    lost: list[Task] = []
    while len(queue) or in_flight:
        broken = bool(lost) and handle.breaks_on_crash
        while len(queue) and not broken and len(in_flight) < handle.max_in_flight:
            task = queue.pop()
            try:
                in_flight[handle.executor.submit(task.fn, *task.args)] = task
            except BrokenProcessPool:
                lost.append(task)
                broken = True
        if not in_flight:
            break
        finished, _ = wait(in_flight, timeout=None if handle.stalled is None else STALL_POLL_S,
                           return_when=FIRST_COMPLETED)
        if not finished and handle.stalled is not None:
            reason = handle.stalled()
            if reason is not None:
                # nothing will run these: each fails with the reason instead of waiting
                for fut, task in in_flight.items():
                    fut.cancel()
                    error(task, reason)
                in_flight.clear()
                while len(queue):
                    error(queue.pop(), reason)
        for fut in finished:
            task = in_flight.pop(fut)
            exc = fut.exception()
            if exc is None:
                done(task, fut.result())
            elif is_crash(exc):
                lost.append(task)
            else:
                error(task, f"executor error {type(exc).__name__}: {exc}")
    return lost


def run_tasks(queue: TaskQueue, spec: ExecutorSpec, done: Done, crashed: Callable[[Task], None],
              error: Failed) -> str:
    """Run every task of ``queue`` (and those the callbacks add) on executors of ``spec``.

    Parameters
    ----------
    queue : TaskQueue
        The tasks; ``done`` and ``crashed`` may push more.
    spec : ExecutorSpec
        Where to run them.
    done : callable
        ``done(task, result)`` for each task that returned.
    crashed : callable
        ``crashed(task)`` for a task that killed its worker even when run alone.
    error : callable
        ``error(task, message)`` for a task the executor failed otherwise (it raised).

    Returns
    -------
    str
        The executor's description.
    """
    suspects: deque[Task] = deque()
    description = spec.describe()
    alone = dataclasses.replace(spec, jobs=1) if spec.kind == "process" else spec
    while len(queue) or suspects:
        if len(queue):
            with open_executor(spec) as handle:
                description = handle.description
                suspects.extend(_drive(handle, queue, done, error))
        # Tasks lost when a worker died are run again one at a time (a local pool: on a fresh
        # one-worker pool after each crash), so only the task that kills its worker fails.
        if suspects:
            with open_executor(alone) as handle:
                one = dataclasses.replace(handle, max_in_flight=1)
                while suspects:
                    task = suspects.popleft()
                    if _drive(one, TaskQueue([task]), done, error):
                        crashed(task)
                        if handle.breaks_on_crash:
                            break
    return description


def pool_map(jobs: int, preload: Sequence[str] = (),
             on_done: Callable[[int, int, Any], None] | None = None
             ) -> Callable[[Callable[[Any], Any], Iterable[Any]], list[Any]]:
    """A ``map(function, items)`` that runs the items on a local pool of ``jobs`` guarded
    workers, opened for the call and closed after it (in this process when there are fewer
    than two items or jobs). A pool whose worker died is not trusted with the rest: the items
    it had not finished are then done here (those it had are kept). An exception raised by
    ``function`` is raised as by ``map``. ``function`` must be importable by the workers;
    ``preload``: modules the pool's server imports besides
    :data:`~rubexp.pipeline.executors.PRELOAD` when it is not running yet; ``on_done``:
    ``on_done(n_done, n_total, item)`` in this process as each item ends (in the order they
    end), for progress."""

    def tell(k: int, n: int, item: Any) -> None:
        if on_done is not None:
            on_done(k, n, item)

    def run(fn: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        todo = list(items)
        n = min(int(jobs), len(todo))
        if n < 2:
            out = []
            for k, x in enumerate(todo, 1):
                out.append(fn(x))
                tell(k, len(todo), x)
            return out
        from concurrent.futures import BrokenExecutor, as_completed

        if preload:
            prestart_pool(preload)
        futures: list[Future[Any]] = []
        try:
            with open_executor(ExecutorSpec(kind="process", jobs=n, import_main=False)) as h:
                futures = [h.executor.submit(fn, x) for x in todo]
                if on_done is not None:
                    index = {f: i for i, f in enumerate(futures)}
                    for k, f in enumerate(as_completed(futures), 1):
                        tell(k, len(todo), todo[index[f]])
                return [f.result() for f in futures]
        except BrokenExecutor:
            done = [_finished(f) for f in futures]
            done += [_UNFINISHED] * (len(todo) - len(done))
            return [fn(x) if r is _UNFINISHED else r for r, x in zip(done, todo, strict=True)]

    return run


_UNFINISHED = object()


def _finished(future: Future[Any]) -> Any:
    """The result of a future that completed, else :data:`_UNFINISHED` (broken, cancelled,
    failed or pending)."""
    if not future.done() or future.cancelled():
        return _UNFINISHED
    return future.result() if future.exception() is None else _UNFINISHED

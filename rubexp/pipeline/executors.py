"""Executors for batches: in-process (serial), a local process pool and Dask, behind one interface.

Every executor is a standard :class:`concurrent.futures.Executor`, so one batch loop serves all
three. :func:`open_executor` opens one from an :class:`ExecutorSpec` and closes it (and any
cluster it started) on exit. Process pools use the ``spawn`` (or ``forkserver``) start method:
h5py and ``fork`` do not mix. Dask is an optional extra, imported only by the Dask factory.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Literal

from rubexp._validate import SettingsError, check_number, check_option

__all__ = [
    "ExecutorKind", "ExecutorSpec", "ExecutorHandle", "SerialExecutor", "open_executor",
    "default_jobs", "as_spec", "check_dask_available",
]

ExecutorKind = Literal["serial", "process", "dask"]
_KINDS: tuple[str, ...] = ("serial", "process", "dask")
_MP_CONTEXTS: tuple[str, ...] = ("spawn", "forkserver")
_DASK_HINT = "pip install rubexp[dask]"


def default_jobs() -> int:
    """Worker count used when none is given: the CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


class SerialExecutor(Executor):
    """An executor that runs each task at once, in the calling process.

    ``submit`` returns an already finished :class:`~concurrent.futures.Future`; an exception
    raised by the task is stored in it, as a pool would. Nothing is isolated: a task that kills
    its process (``os._exit``) kills the caller.
    """

    def __init__(self) -> None:
        self._shutdown = False

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        """Run ``fn(*args, **kwargs)`` now and return its finished future."""
        if self._shutdown:
            raise RuntimeError("cannot submit to a SerialExecutor after shutdown")
        future: Future[Any] = Future()
        future.set_running_or_notify_cancel()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - stored like a pool would
            if isinstance(exc, KeyboardInterrupt | SystemExit):
                raise
            future.set_exception(exc)
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Refuse further tasks (nothing is ever pending)."""
        self._shutdown = True


@dataclass(frozen=True)
class ExecutorSpec:
    """Which executor a batch runs on, as plain (picklable, printable) settings.

    Parameters
    ----------
    kind : {"serial", "process", "dask"}
        In-process, a local process pool (the default) or Dask distributed.
    jobs : int, optional
        Worker processes for ``"process"`` and for a Dask LocalCluster (default: the CPUs
        available). Ignored for ``"serial"`` and for an existing Dask scheduler.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``). With ``kind="dask"`` and no
        address a LocalCluster is started and closed again.
    mp_context : {"forkserver", "spawn"}
        Start method of the process pool. ``forkserver`` (the default) imports rubexp once in
        the server and forks each worker from it: no worker pays the imports, and no HDF5 file
        is ever open in the server (the h5py + fork hazard does not arise). In ``rubexp bench
        batch`` it gave 1.57x / 1.76x over serial (2 / 20 runs) against 0.99x / 1.30x for spawn.
    memory_limit : str
        Memory limit per worker of a Dask LocalCluster (Dask syntax, e.g. ``"1GiB"``).
    connect_timeout_s : float
        How long to try to reach an existing Dask scheduler.
    """

    kind: ExecutorKind = "process"
    jobs: int | None = None
    scheduler: str | None = None
    mp_context: str = "forkserver"
    memory_limit: str = "1GiB"
    connect_timeout_s: float = 10.0

    def __post_init__(self) -> None:
        check_option(self.kind, _KINDS, "executor", error=SettingsError)
        if self.jobs is not None:
            check_number(self.jobs, "jobs", integer=True, minimum=1, error=SettingsError)
        check_option(self.mp_context, _MP_CONTEXTS, "mp_context", error=SettingsError)
        check_number(self.connect_timeout_s, "connect_timeout_s", positive=True,
                     error=SettingsError)
        if self.scheduler is not None:
            if self.kind != "dask":
                raise SettingsError("a scheduler address needs the Dask executor",
                                    field="scheduler", expected="kind='dask'")
            if not isinstance(self.scheduler, str) or not self.scheduler.strip():
                raise SettingsError(f"invalid address {self.scheduler!r}", field="scheduler",
                                    expected="a Dask scheduler address such as tcp://host:8786")

    @property
    def n_workers(self) -> int:
        """Workers used by ``"process"`` and a Dask LocalCluster."""
        return 1 if self.kind == "serial" else (self.jobs or default_jobs())

    def describe(self) -> str:
        """A short human description, e.g. ``"process pool (2 workers, spawn)"``."""
        if self.kind == "serial":
            return "serial (in-process)"
        if self.kind == "process":
            return f"process pool ({self.n_workers} workers, {self.mp_context})"
        if self.scheduler is not None:
            return f"dask ({self.scheduler})"
        return f"dask LocalCluster ({self.n_workers} workers)"


@dataclass(frozen=True)
class ExecutorHandle:
    """An open executor and how a batch loop should drive it.

    Attributes
    ----------
    executor : concurrent.futures.Executor
        Where tasks are submitted.
    max_in_flight : int
        Tasks to keep submitted at once (a bounded window: a crashed pool takes down only
        these, and results stream back in order of completion).
    breaks_on_crash : bool
        True for a local process pool, whose every pending future fails with
        ``BrokenProcessPool`` when one worker dies; the loop then opens a fresh one.
    description : str
        Human description of the executor.
    """

    executor: Executor
    max_in_flight: int
    breaks_on_crash: bool
    description: str


@contextmanager
def open_executor(spec: ExecutorSpec) -> Iterator[ExecutorHandle]:
    """Open the executor ``spec`` describes, and close it (and any cluster it started) on exit.

    Parameters
    ----------
    spec : ExecutorSpec
        The executor to open.

    Yields
    ------
    ExecutorHandle
        The executor and how to drive it.

    Raises
    ------
    SettingsError
        When Dask is asked for but not installed (the message names the extra), or the
        scheduler cannot be reached.
    """
    if spec.kind == "serial":
        ex = SerialExecutor()
        try:
            yield ExecutorHandle(ex, 1, False, spec.describe())
        finally:
            ex.shutdown()
    elif spec.kind == "process":
        ctx = multiprocessing.get_context(spec.mp_context)
        if spec.mp_context == "forkserver":
            # The server imports the processing stack once; workers fork from it (no HDF5
            # file is open in the server, so this is not the h5py + fork hazard).
            ctx.set_forkserver_preload(["rubexp.pipeline.batch", "rubexp.pipeline.process"])
        saved = _one_thread_per_worker()
        try:
            pool = ProcessPoolExecutor(max_workers=spec.n_workers, mp_context=ctx)
            try:
                yield ExecutorHandle(pool, 2 * spec.n_workers, True, spec.describe())
            except BaseException:
                # Interrupted: do not wait for the tasks running (they write atomically).
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            pool.shutdown(wait=True, cancel_futures=True)
        finally:
            _restore_env(saved)
    else:
        with _open_dask(spec) as handle:
            yield handle


#: Thread pools of the numeric libraries; a pool of worker processes runs each with one thread
#: so that N workers on N cores do not oversubscribe them (unless the user set them).
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                "NUMBA_NUM_THREADS")


def _one_thread_per_worker() -> dict[str, str | None]:
    """Set the thread variables the spawned workers inherit; return what was there."""
    saved = {k: os.environ.get(k) for k in _THREAD_VARS}
    for k in _THREAD_VARS:
        os.environ.setdefault(k, "1")
    return saved


def _restore_env(saved: dict[str, str | None]) -> None:
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError as exc:
        raise SettingsError("the Dask executor needs dask.distributed, which is not installed",
                            field="executor", expected=f"`{_DASK_HINT}`") from exc
    return distributed


@contextmanager
def _open_dask(spec: ExecutorSpec) -> Iterator[ExecutorHandle]:
    distributed = _import_distributed()
    import dask

    cluster = None
    # A task whose worker dies is retried `allowed-failures` times before KilledWorker. The
    # batch loop retries such tasks itself, one at a time, so the scheduler of a LocalCluster
    # (which runs in this process and reads this setting) need not.
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        try:
            if spec.scheduler is None:
                cluster = distributed.LocalCluster(
                    n_workers=spec.n_workers, threads_per_worker=1, processes=True,
                    memory_limit=spec.memory_limit, dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
                client = distributed.Client(cluster, set_as_default=False)
            else:
                client = distributed.Client(spec.scheduler, set_as_default=False,
                                            timeout=f"{spec.connect_timeout_s}s")
        except OSError as exc:
            if cluster is not None:
                cluster.close()
            raise SettingsError(f"cannot reach the Dask scheduler: {exc}", field="scheduler",
                                expected="the address of a running scheduler") from exc
        try:
            n = max(1, len(client.scheduler_info().get("workers", {})))
            executor = client.get_executor(pure=False)
            yield ExecutorHandle(executor, 2 * n, False, spec.describe())
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def check_dask_available() -> None:
    """Raise :class:`SettingsError` naming the extra when dask.distributed is missing."""
    _import_distributed()


def as_spec(
    *, serial: bool = False, jobs: int | None = None, scheduler: str | None = None,
    dask_local: bool = False,
) -> ExecutorSpec:
    """The :class:`ExecutorSpec` for the command-line choices (at most one of them).

    Raises
    ------
    SettingsError
        When more than one executor is asked for.
    """
    chosen = [name for name, on in (("--serial", serial), ("--scheduler", scheduler is not None),
                                      ("--dask-local", dask_local)) if on]
    if len(chosen) > 1:
        raise SettingsError("choose one executor, got " + " and ".join(chosen), field="executor")
    if serial:
        return ExecutorSpec(kind="serial")
    if scheduler is not None or dask_local:
        return ExecutorSpec(kind="dask", jobs=jobs, scheduler=scheduler)
    return ExecutorSpec(kind="process", jobs=jobs)

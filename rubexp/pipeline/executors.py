"""Executors for batches: in-process (serial), a local process pool and Dask, behind one interface.

Every executor is a standard :class:`concurrent.futures.Executor`, so one batch loop serves all
three. :func:`open_executor` opens one from an :class:`ExecutorSpec` and closes it (and any
cluster it started) on exit. Process pools use the ``spawn`` (or ``forkserver``) start method:
h5py and ``fork`` do not mix. Dask is an optional extra, imported only by the Dask factory.

Workers never outlive their batch (:func:`worker_init`): each watches the batch's
process and leaves when it is gone (killed, even with SIGKILL), and a batch that is
interrupted (SIGINT, SIGTERM) stops its workers before it returns; a worker stopped while it
processes a run unwinds it (its staging folder removed) and exits.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Literal

from rubexp._validate import SettingsError, check_number, check_option
from rubexp.pipeline.import_ahead import ASSEMBLY_MODULES
from rubexp.pipeline.workers import STOP_GRACE_S, WorkerStop, _guarded_call, worker_init

__all__ = [
    "ExecutorKind", "ExecutorSpec", "ExecutorHandle", "SerialExecutor", "open_executor",
    "default_jobs", "as_spec", "check_dask_available", "check_scheduler_address",
    "GuardedProcessPool", "WorkerStop", "worker_init", "STOP_GRACE_S", "prestart_pool",
    "REPORT_PRELOAD", "pool_server_age_s", "stop_pool_server",
    "PRELOAD", "BATCH_PRELOAD",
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


_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")
_HOST = re.compile(r"^(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9]([A-Za-z0-9._-]*[A-Za-z0-9])?)$")
_ADDRESS_HINT = "a Dask scheduler address such as tcp://host:8786"


def check_scheduler_address(address: Any) -> str:
    """``address`` when it is a well-formed Dask scheduler address, else a SettingsError.

    Well-formed: ``[scheme://]host:port`` with a scheme Dask knows (``tcp``, ``tls``, ``ws``,
    ``wss``, ``ucx``; ``inproc://name``), a host name or address (IPv6 in brackets) and a
    port 1-65535. Checked before any connection is tried, so that a typo is a usage error at
    once and not a timeout.
    """
    def bad(why: str) -> SettingsError:
        return SettingsError(f"invalid address {address!r}: {why}", field="scheduler",
                             expected=_ADDRESS_HINT)

    if not isinstance(address, str) or not address.strip():
        raise bad("empty")
    scheme, sep, loc = address.strip().rpartition("://")
    if sep and scheme not in _SCHEMES:
        raise bad(f"unknown protocol {scheme!r} (one of {', '.join(_SCHEMES)})")
    if scheme == "inproc":
        if not loc:
            raise bad("no name after inproc://")
        return address
    host, colon, port = loc.rpartition(":")
    if not colon:
        raise bad("no port")
    if not _HOST.match(host):
        raise bad(f"bad host {host!r}")
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise bad(f"bad port {port!r} (1-65535)")
    return address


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
    no_worker_grace_s : float
        How long a Dask scheduler may have no worker at all before the tasks still waiting on
        it fail (a worker that died is restarted by its nanny within seconds; one whose
        restart failed never comes back, and its tasks would wait for ever).
    import_main : bool
        Whether the local pool's workers import the caller's ``__main__`` script, as
        ``multiprocessing`` does (needed only for task functions defined there). False for
        rubexp's own tasks: then a script that calls rubexp without an
        ``if __name__ == "__main__":`` guard is not run again in every worker.
    """

    kind: ExecutorKind = "process"
    jobs: int | None = None
    scheduler: str | None = None
    mp_context: str = "forkserver"
    memory_limit: str = "1GiB"
    connect_timeout_s: float = 10.0
    no_worker_grace_s: float = 60.0
    import_main: bool = True

    def __post_init__(self) -> None:
        check_option(self.kind, _KINDS, "executor", error=SettingsError)
        if self.jobs is not None:
            check_number(self.jobs, "jobs", integer=True, minimum=1, error=SettingsError)
        check_option(self.mp_context, _MP_CONTEXTS, "mp_context", error=SettingsError)
        check_number(self.connect_timeout_s, "connect_timeout_s", positive=True,
                     error=SettingsError)
        check_number(self.no_worker_grace_s, "no_worker_grace_s", positive=True,
                     error=SettingsError)
        if self.scheduler is not None:
            if self.kind != "dask":
                raise SettingsError("a scheduler address needs the Dask executor",
                                    field="scheduler", expected="kind='dask'")
            check_scheduler_address(self.scheduler)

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
    stalled : callable, optional
        Asked while no task finishes: a reason when the executor can run nothing any more
        (a Dask scheduler left without workers), else None.
    """

    executor: Executor
    max_in_flight: int
    breaks_on_crash: bool
    description: str
    stalled: Callable[[], str | None] | None = None


@contextmanager
def _main_not_imported() -> Iterator[None]:
    """While workers start: have them leave the caller's ``__main__`` alone.

    A worker started by ``spawn`` or ``forkserver`` runs the caller's main script again (as
    ``__mp_main__``) unless that module has a ``__spec__``; with the name ``"__main__"`` it
    is skipped (``multiprocessing.spawn``'s rule for ``python -m``). The spec is put back at
    once.
    """
    main = sys.modules.get("__main__")
    if main is None or getattr(main, "__spec__", None) is not None:
        yield
        return
    import importlib.machinery

    main.__spec__ = importlib.machinery.ModuleSpec("__main__", None)
    try:
        yield
    finally:
        main.__spec__ = None


class GuardedProcessPool(ProcessPoolExecutor):
    """A process pool whose workers never outlive the process that made it.

    Workers are set up by :func:`worker_init`; :meth:`terminate` stops them (SIGTERM, then
    SIGKILL after :data:`STOP_GRACE_S`) when the batch is interrupted.
    """

    def __init__(self, max_workers: int, mp_context: Any, *, import_main: bool = True) -> None:
        super().__init__(max_workers=max_workers, mp_context=mp_context,
                         initializer=worker_init, initargs=(os.getpid(),))
        self._import_main = import_main

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        """Submit ``fn(*args, **kwargs)``, run under the worker's stop guard."""
        from rubexp.atomic import interrupts_deferred

        # Workers are started in here (one per submit until the pool is full); a signal is
        # held until a start is done, so that the worker is known and stopped with the rest
        # (a worker started behind an interrupted batch's back found its pool's semaphores
        # gone, and printed a traceback).
        with interrupts_deferred(), (contextlib.nullcontext() if self._import_main
                                     else _main_not_imported()):
            return super().submit(_guarded_call, fn, *args, **kwargs)

    def worker_pids(self) -> tuple[int, ...]:
        """Process ids of the live workers."""
        procs = getattr(self, "_processes", None) or {}
        return tuple(p.pid for p in list(procs.values()) if p.pid is not None and p.is_alive())

    def terminate(self, grace_s: float = STOP_GRACE_S) -> None:
        """Stop every worker now (those on a run unwind it first) and shut the pool down."""
        procs = list((getattr(self, "_processes", None) or {}).values())
        for p in procs:
            with contextlib.suppress(OSError, ValueError, AttributeError):
                p.terminate()
        deadline = time.monotonic() + grace_s
        for p in procs:
            with contextlib.suppress(OSError, ValueError, AssertionError):
                p.join(max(0.0, deadline - time.monotonic()))
        for p in procs:
            with contextlib.suppress(OSError, ValueError, AttributeError, AssertionError):
                if p.is_alive():
                    p.kill()
                    p.join(1.0)
        manager = getattr(self, "_executor_manager_thread", None)
        self.shutdown(wait=False, cancel_futures=True)
        if manager is not None:
            _end_result_wait(manager)
            # let the pool's manager thread close its wake-up pipe now: closed while the
            # interpreter's exit hook wakes it, the pipe's write failed (EBADF, a traceback)
            manager.join(grace_s)


def _end_result_wait(manager: threading.Thread) -> None:
    """End the wait of a stopped pool's manager thread on a result that cannot come whole.

    A worker stopped while it sent a result larger than a pipe's buffer (an idle worker exits
    at once on SIGTERM) leaves part of a message in the result pipe, and the manager thread
    waited for the rest for good (this process holds the pipe's writing end too), and so did
    the interpreter's exit, which joins it (one full-disk run in 49 hung after its error
    line). With the workers gone, closing that end lets the reader meet the end of the file.
    """
    queue = getattr(manager, "result_queue", None)  # (the pool's is gone once it shut down)
    writer = getattr(queue, "_writer", None)
    if writer is not None:
        with contextlib.suppress(OSError):
            writer.close()


#: What the forkserver imports once for every worker: the record processing with the modules
#: its products import when first used (a worker forks with them loaded). Nothing more: the
#: workers wait for all of it (about a second here), and a process's workers use nothing else
#: (pandas and the run-level steps run in the process that assembles the run).
PRELOAD: tuple[str, ...] = ("rubexp.pipeline.process", "rubexp.pipeline.worker_imports")

#: What the forkserver imports besides :data:`PRELOAD` for a batch, whose workers process
#: whole runs: the batch's own modules and what a run's assembly imports.
BATCH_PRELOAD: tuple[str, ...] = ("rubexp.pipeline.batch", *ASSEMBLY_MODULES)


#: What the forkserver imports besides :data:`PRELOAD` when a report is to be drawn.
REPORT_PRELOAD: tuple[str, ...] = ("rubexp.report.worker_imports",)


#: When this process first started (or found) the pool's forkserver (``time.monotonic()``).
_SERVER_SINCE: list[float] = []


def pool_server_age_s() -> float | None:
    """Seconds since this process started the local pool's forkserver (None: not yet).

    A server younger than its preload (about a second here) is still importing: a worker
    asked of it now waits for that."""
    return time.monotonic() - _SERVER_SINCE[0] if _SERVER_SINCE else None


def _server_started() -> None:
    if not _SERVER_SINCE:
        _SERVER_SINCE.append(time.monotonic())


def prestart_pool(extra: Sequence[str] = ()) -> None:
    """Start the local pool's forkserver now (it imports :data:`PRELOAD` and ``extra`` in
    the background), so that a pool opened a little later forks its workers at once. A no-op
    when the server runs already; its workers get one thread per numeric library, as in
    :func:`open_executor`."""
    from multiprocessing import forkserver

    multiprocessing.get_context("forkserver").set_forkserver_preload([*PRELOAD, *extra])
    saved = _one_thread_per_worker()
    _server_started()
    try:
        with _main_not_imported():
            forkserver.ensure_running()
    except OSError:  # no server: the pool starts it itself (and says why it cannot)
        pass
    finally:
        _restore_env(saved)


def stop_pool_server() -> None:
    """Stop the local pool's forkserver and multiprocessing's resource tracker, and wait
    until both have exited: the end of a program, after its pools are shut down (their
    workers joined), so that no process of it outlives it. Left alone, each would exit only
    when it saw this process's end, up to seconds later. A no-op for what is not running; a
    pool opened after it starts them again."""
    import gc
    from multiprocessing import forkserver, resource_tracker, util

    gc.collect()  # the pools' semaphores unregistered (their finalizers) before the tracker
    with contextlib.suppress(Exception):
        # what the interpreter's exit runs first: the finalizers of priority 0 (the
        # semaphores of pool objects an exception's traceback still holds), so that the
        # tracker is not left holding names their finalizers would unlink again later
        util._run_finalizers(0)  # type: ignore[attr-defined]
    server: Any = forkserver._forkserver  # type: ignore[attr-defined]
    pid = getattr(server, "_forkserver_pid", None)
    if isinstance(pid, int):
        with contextlib.suppress(OSError):
            # it holds nothing (its workers are gone): ended at once, not after the seconds
            # its interpreter takes to tear the preloaded stack down
            os.kill(pid, signal.SIGTERM)
    with contextlib.suppress(Exception):  # private but stable since Python 3.8
        server._stop()  # closes its "alive" pipe and waits for it
    with contextlib.suppress(Exception):
        resource_tracker._resource_tracker._stop()  # type: ignore[attr-defined]
    _SERVER_SINCE.clear()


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
            ctx.set_forkserver_preload(list(PRELOAD))
            _server_started()
        saved = _one_thread_per_worker()
        try:
            pool = GuardedProcessPool(max_workers=spec.n_workers, mp_context=ctx,
                                      import_main=spec.import_main)
            try:
                yield ExecutorHandle(pool, 2 * spec.n_workers, True, spec.describe())
            except BaseException:
                # Interrupted: stop the workers (each unwinds the run it is on) and go.
                pool.terminate()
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
    config: dict[str, Any] = {"distributed.scheduler.allowed-failures": 0}
    if spec.scheduler is None:
        # the LocalCluster's workers fork from the local pool's forkserver, which has rubexp,
        # its numeric libraries and distributed imported (with spawn each worker imported
        # them again: 1-2 s of every batch on a LocalCluster)
        prestart_pool(("distributed",))
        config["distributed.worker.multiprocessing-method"] = "forkserver"
        # the workers' statistical profiler samples the task thread every 10 ms (for the
        # dashboard, which a LocalCluster of a batch does not open)
        config["distributed.worker.profile.enabled"] = False
        # a LocalCluster closes a worker's nanny for good when the worker's restart after a
        # crash takes longer than this (15 s by default, exceeded on a loaded machine)
        config["distributed.deploy.lost-worker-timeout"] = "120s"
    with dask.config.set(config):
        try:
            if spec.scheduler is None:
                with _main_not_imported():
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
            yield ExecutorHandle(executor, 2 * n, False, spec.describe(),
                                 _workerless_for(client, spec.no_worker_grace_s))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


def _workerless_for(client: Any, grace_s: float) -> Callable[[], str | None]:
    """A ``stalled`` probe: a reason once the scheduler has had no worker for ``grace_s``."""
    seen = [time.monotonic()]

    def stalled() -> str | None:
        try:
            workers = client.scheduler_info().get("workers", {})
        except Exception as exc:  # noqa: BLE001 - a scheduler that cannot answer is stalled
            return f"the Dask scheduler does not answer ({type(exc).__name__}: {exc})"
        now = time.monotonic()
        if workers:
            seen[0] = now
            return None
        if now - seen[0] < grace_s:
            return None
        return f"the Dask scheduler has had no worker for {grace_s:g} s"

    return stalled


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
    if scheduler is not None and scheduler.strip().startswith("inproc://"):
        # (an in-process scheduler is reachable only from the Python process it runs in: a
        # new command's connection waited 20 s and ended in a bare TimeoutError)
        check_scheduler_address(scheduler)
        raise SettingsError(f"invalid address {scheduler!r}: an inproc:// scheduler lives "
                            "inside one Python process, which a command cannot reach",
                            field="scheduler", expected=_ADDRESS_HINT)
    if scheduler is not None or dask_local:
        return ExecutorSpec(kind="dask", jobs=jobs, scheduler=scheduler)
    return ExecutorSpec(kind="process", jobs=jobs)

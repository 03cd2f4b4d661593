"""Pool workers that never outlive their batch (the pool's initializer and task wrapper).

:func:`worker_init` sets a worker up: SIGINT ignored (the batch decides), SIGTERM unwinds the
task being run (:class:`WorkerStop`) and exits, and a thread watches the batch process so that
a worker leaves when the batch is gone, killed with SIGKILL included. Used by
:class:`~rubexp.pipeline.executors.GuardedProcessPool`.
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

__all__ = ["STOP_GRACE_S", "WorkerStop", "worker_init", "hard_exit_later"]


# --- workers that never outlive their batch -------------------------------------------------
#: Seconds a stopped worker has to unwind the run it is on before it is killed.
STOP_GRACE_S = 3.0
_PR_SET_PDEATHSIG = 1
_state = {"busy": False, "stopping": False}


class WorkerStop(BaseException):
    """Raised in a pool worker by SIGTERM while it processes a run, to unwind it (the run's
    staging folder is removed on the way out); the worker then exits."""


def hard_exit_later(code: int, delay_s: float) -> threading.Timer:
    """End this process with ``code`` in ``delay_s`` seconds, whatever it is doing then
    (a daemon timer: unwinding or flushing that hangs cannot keep the process alive); the
    timer is returned, to be cancelled when the process may live on."""
    t = threading.Timer(delay_s, os._exit, args=(code,))
    t.daemon = True
    t.start()
    return t


def _on_sigterm(signum: int, frame: Any) -> None:
    if _state["stopping"]:
        return
    _state["stopping"] = True
    hard_exit_later(128 + signum, STOP_GRACE_S)  # in case unwinding hangs in C code
    if not _state["busy"]:
        os._exit(128 + signum)
    from rubexp.atomic import defer_interrupt

    if not defer_interrupt(frame, WorkerStop()):  # never inside HDF5's I/O
        raise WorkerStop


def _set_parent_death_signal(sig: int) -> None:
    """Linux: have the kernel send ``sig`` to this process when its parent dies."""
    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(OSError, AttributeError):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0)


def _close_forkserver_alive_fd() -> None:
    # Each forkserver worker holds a copy of the fd whose closing tells the forkserver that
    # its client is gone; so after a SIGKILL of the batch the server (and its workers) lived
    # on. Workers never start processes: drop the copy, and the server goes with the batch.
    from multiprocessing import forkserver

    server: Any = getattr(forkserver, "_forkserver", None)
    fd = getattr(server, "_forkserver_alive_fd", None)
    if isinstance(fd, int):
        with contextlib.suppress(OSError):
            os.close(fd)
        server._forkserver_alive_fd = None


def _batch_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def _watch_batch(pid: int, pidfd: int | None) -> None:
    """Block until the batch process ``pid`` is gone, then stop this worker."""
    if pidfd is not None:
        with contextlib.suppress(OSError, ValueError):
            select.select([pidfd], [], [])  # a pidfd turns readable when its process exits
    while _batch_alive(pid):  # no pidfd (old kernel, not Linux): poll
        time.sleep(0.5)
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(STOP_GRACE_S + 1.0)
    os._exit(128 + signal.SIGKILL)


def _unraisable(args: Any) -> None:
    """``sys.unraisablehook`` of a worker: a :class:`WorkerStop` that cannot propagate ends
    the worker (what it was doing is unwound by the process's end: its outputs are staged);
    anything else is reported as Python would."""
    if isinstance(args.exc_value, WorkerStop):
        os._exit(128 + signal.SIGTERM)
    sys.__unraisablehook__(args)


def worker_init(batch_pid: int) -> None:
    """Set a pool worker up so that it never outlives its batch (the pool's initializer).

    * SIGINT is ignored: a Ctrl-C reaches the whole process group, and the batch decides;
    * SIGTERM unwinds the run being processed (:class:`WorkerStop`), then exits; an idle
      worker exits at once;
    * a thread watches the batch process (a pidfd on Linux, else polling) and sends this
      worker SIGTERM when it is gone, killed with SIGKILL included;
    * the parent's death (the forkserver, or the batch for ``spawn``) sends SIGTERM too
      (``PR_SET_PDEATHSIG`` on Linux), and the forkserver's liveness pipe is closed here so
      that the server itself ends with the batch;
    * a stop that lands where Python cannot raise it (a weakref callback, a ``__del__``:
      "Exception ignored in ...", a traceback on the user's terminal) ends the worker there,
      silently.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _on_sigterm)
    sys.unraisablehook = _unraisable
    _close_forkserver_alive_fd()
    _set_parent_death_signal(signal.SIGTERM)
    pidfd = None
    try:
        pidfd = os.pidfd_open(batch_pid)
    except ProcessLookupError:
        os._exit(128 + signal.SIGTERM)  # the batch is gone already
    except (AttributeError, OSError):
        pidfd = None
    if not _batch_alive(batch_pid):
        os._exit(128 + signal.SIGTERM)
    threading.Thread(target=_watch_batch, args=(batch_pid, pidfd), daemon=True,
                     name="rubexp-batch-watch").start()


def _guarded_call(fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Any:
    """Run one task in a worker; a stop request ends the worker once the task unwound."""
    _state["busy"] = True
    try:
        return fn(*args, **kwargs)
    except WorkerStop:
        os._exit(128 + signal.SIGTERM)
    finally:
        _state["busy"] = False

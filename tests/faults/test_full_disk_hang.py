"""The full-disk hang: a run that printed its ENOSPC line and never ended (one in 49).

Its cause: the results writer's error stops the local pool (``GuardedProcessPool.terminate``)
while a worker sends a result larger than a pipe's buffer (64 KiB: a record's arrays are
more); an idle worker exits at once on SIGTERM, in the middle of the message, and the pool's
manager thread waited for the rest of it for good (this process holds the pipe's writing end
too), so the interpreter's exit, which joins that thread, never returned. Seen in a stack
dump of the hung process: the main thread in ``concurrent.futures.process._python_exit``,
the manager thread in ``Connection.recv``, no worker left.

The first test makes that moment certain (a worker leaves the start of a message in the
result pipe, then the pool is stopped); the second runs the issue's scenario - the smallest run
on two workers, its results on a nearly full 2 MB tmpfs - 50 times, each to its one-line
failure with no pool thread left behind.
"""

from __future__ import annotations

import shutil
import sys
import threading
import time
from pathlib import Path

import pytest
from faults_common import copy_run, leftovers, send_half_a_result, wait_until

from rubexp.pipeline.executors import ExecutorSpec, open_executor
from rubexp.pipeline.process import process_run
from rubexp.vocabulary import OUTPUTS

#: Seconds a stopped pool's threads may take to end (its workers' grace is 3 s).
THREADS_END_S = 10.0


def _pool_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate()
            if type(t).__name__ == "_ExecutorManagerThread" and t.is_alive()]


def _wait_no_pool_threads() -> list[threading.Thread]:
    deadline = time.monotonic() + THREADS_END_S
    while _pool_threads() and time.monotonic() < deadline:
        time.sleep(0.05)
    return _pool_threads()


def _waits_in_recv(thread: threading.Thread) -> bool:
    frame = sys._current_frames().get(thread.ident or -1)
    while frame is not None:
        if frame.f_code.co_name == "_recv":
            return True
        frame = frame.f_back
    return False


def test_a_pool_stopped_while_a_result_is_sent_leaves_no_thread_waiting() -> None:
    """The moment of the hang, made certain: a worker has sent the start of its result
    (:func:`faults_common.send_half_a_result`) when the writer's error stops the pool."""
    assert not _wait_no_pool_threads()
    with pytest.raises(OSError, match="No space"):
        with open_executor(ExecutorSpec(kind="process", jobs=1,
                                        import_main=False)) as handle:
            handle.executor.submit(send_half_a_result)
            assert wait_until(lambda: any(_waits_in_recv(t) for t in _pool_threads()), 60)
            raise OSError(28, "No space left on device")
    assert not _wait_no_pool_threads()  # before: the manager thread waited for good


@pytest.fixture(scope="module")
def smallest_run(tiny_run: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny run's three shortest records (1 s each), no baseline."""
    run = copy_run(tiny_run, tmp_path_factory.mktemp("smallest") / "run")
    recs = sorted((run / "records").glob("*.h5"), key=lambda p: p.stat().st_size)
    for p in recs[3:]:
        p.unlink()
    shutil.rmtree(run / "baseline")
    return run


def test_a_full_disk_ends_in_its_line_every_time(smallest_run: Path,
                                                 small_tmpfs: Path) -> None:
    """The issue's scenario 50 times: 3 records on 2 workers, ``--out`` on a full tmpfs,
    the first record's arrays do not fit (so the pool is stopped with the others in flight)."""
    out = small_tmpfs / "out"
    free = shutil.disk_usage(small_tmpfs).free
    (small_tmpfs / "filler").write_bytes(b"\0" * max(0, free - 24_000))
    outputs = [o for o in OUTPUTS if o != "eccentricity"]
    for i in range(50):
        res = process_run(smallest_run, out_dir=out, jobs=2, only=outputs)
        assert res.status == "failed" and "No space left on device" in res.message, (
            i, res.status, res.message)
        assert not _wait_no_pool_threads(), i
        assert not leftovers(out), i

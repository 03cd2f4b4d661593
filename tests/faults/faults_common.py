"""Helpers of the fault-injection suite: child processes, copies, comparisons, sessions.

Byte-identity: a rerun after any fault must give ``results.csv``, ``results.h5`` and
``run.json`` byte for byte as a clean run does (:data:`IDENTICAL`). ``provenance.json`` is not
compared as bytes: it carries the time it was written (``created_utc``), how many records came
from the cache (``n_cached``) and why the run was processed (``reason``); its ``files`` entry
(the size and hash of the three files) must be the same.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from rubexp.results import RESULT_FILES, check_results

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
# the batch stand-ins (tests/pipeline/test_batch_fakes.py) are imported by name, also by
# pool workers and child processes (which get this folder on PYTHONPATH)
PIPELINE_TESTS = HERE.parent / "pipeline"
IO_TESTS = HERE.parent / "io"  # the fuzz corpus (tests/io/fuzz_corpus.py)
for _folder in (PIPELINE_TESTS, IO_TESTS):
    if str(_folder) not in sys.path:
        sys.path.insert(0, str(_folder))

#: The files a rerun must reproduce byte for byte.
IDENTICAL: tuple[str, ...] = RESULT_FILES


def child_env() -> dict[str, str]:
    """The environment of a child process: this checkout first on the path."""
    path = os.pathsep.join([str(REPO), str(PIPELINE_TESTS), os.environ.get("PYTHONPATH", "")])
    return dict(os.environ, PYTHONPATH=path)


def rubexp_cmd(*args: str) -> list[str]:
    """``rubexp ARGS`` run by this interpreter."""
    return [sys.executable, "-c", "from rubexp.cli import main; main()", *args]


def copy_run(src: Path, dst: Path) -> Path:
    """A private copy of a run directory, without its results."""
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("results", ".results*"))
    return dst


def set_bytes(out: Path) -> dict[str, bytes]:
    """The bytes of the files a rerun must reproduce."""
    return {n: (out / n).read_bytes() for n in IDENTICAL}


def leftovers(*folders: Path) -> list[Path]:
    """Staging and old folders and temporary files in or beside ``folders`` (none when tidy)."""
    found: list[Path] = []
    for f in folders:
        if f.parent.is_dir():
            found += [p for p in f.parent.iterdir() if ".staging-" in p.name or ".old-" in p.name]
        if f.is_dir():
            found += [p for p in f.rglob("*") if p.name.endswith(".tmp")]
    return found


def assert_whole_or_absent(out: Path) -> bool:
    """The results set in ``out`` is either absent (the folder may hold only the per-record
    ``cache/``, written as records are done) or whole; returns whether it is there."""
    if not any((out / n).exists() for n in (*RESULT_FILES, "provenance.json")):
        return False
    assert check_results(out) is None, (out, check_results(out), sorted(os.listdir(out)))
    return True


def session_pids(leader: int) -> list[int]:
    """Live (not zombie) processes of the session ``leader`` started, except itself."""
    out = subprocess.run(["ps", "-eo", "pid=,sid=,stat="], capture_output=True, text=True,
                         check=True).stdout
    pids = []
    for line in out.splitlines():
        pid, sid, stat = line.split()[:3]
        if int(sid) == leader and int(pid) != leader and not stat.startswith("Z"):
            pids.append(int(pid))
    return pids


def wait_until(cond: Callable[[], bool], timeout_s: float, step_s: float = 0.05) -> bool:
    """Poll ``cond`` until it holds or ``timeout_s`` passed; returns its last value."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(step_s)
    return cond()


def kill_session(leader: int) -> None:
    """SIGKILL whatever of the session ``leader`` is left (cleanup after a failed test)."""
    import signal

    for pid in session_pids(leader) + [leader]:
        try:
            os.kill(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


def send_half_a_result(wait_s: float = 60.0) -> None:
    """A pool task that leaves the start of a message (its length, then 1000 of the 1 MiB it
    announces) in its pool's result pipe, as a worker stopped while it sends a large result
    does, then waits to be stopped."""
    import struct

    frame = sys._getframe()
    while frame is not None and "result_queue" not in frame.f_locals:
        frame = frame.f_back
    assert frame is not None, "not in a concurrent.futures worker"
    writer = frame.f_locals["result_queue"]._writer
    os.write(writer.fileno(), struct.pack("!i", 1 << 20) + b"x" * 1000)
    time.sleep(wait_s)

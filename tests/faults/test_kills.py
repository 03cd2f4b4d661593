"""Kills at seeded random points of ``rubexp process`` and ``rubexp batch --jobs 2``.

After any SIGKILL, SIGTERM or SIGINT: results are absent or a whole set (the earlier one or
the new one, never a mix), SIGTERM and SIGINT leave nothing half written and end with 143 /
130 and one line (a batch: its summary of what finished), no worker outlives its batch (all
processes of its session are gone within 10 s; the batch itself returns within 1 s of
SIGTERM, its workers unwinding in the grace of ``STOP_GRACE_S``), and a rerun gives the clean
files byte for byte.

The random points are uniform over the time a clean run of the same command takes here
(measured once), so that they land in start-up, processing and writing alike.

On the code before this suite (commit 1693e69): the forkserver and its workers lived on after
SIGKILL or SIGTERM of a batch (they hold the server's liveness pipe, and nothing watched the
batch), and went on processing queued runs; SIGINT before the first run ended printed "no run
directories" with exit 2.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from faults_common import (
    assert_whole_or_absent,
    child_env,
    copy_run,
    kill_session,
    leftovers,
    rubexp_cmd,
    session_pids,
    set_bytes,
    wait_until,
)

from rubexp.pipeline.process import process_run
from rubexp.results import read_json

SIGNALS = {"SIGKILL": signal.SIGKILL, "SIGTERM": signal.SIGTERM, "SIGINT": signal.SIGINT}
#: 128 + N, as a shell reports a process ended by signal N (the command unwound); -N: ended
#: by the signal itself, which for SIGTERM and SIGINT happens only outside a command's work
#: (the first 60 ms of start-up, or the interpreter's last teardown, when Python has put the
#: default handlers back): the checks on what was written below hold either way.
EXPECTED_RC = {"SIGKILL": {-9}, "SIGTERM": {143, -15}, "SIGINT": {130, -2}}
SEED = 2024


def _start(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(rubexp_cmd(*args), env=child_env(), start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _clean_duration_s(*args: str) -> float:
    t0 = time.monotonic()
    proc = _start(*args)
    out, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, (out, err)
    return time.monotonic() - t0


def _kill_at(proc: subprocess.Popen[str], sig: int, delay_s: float) -> tuple[int, str, str]:
    """Signal ``proc`` after ``delay_s`` (if still running); wait; return rc, out, err."""
    try:
        proc.communicate(timeout=delay_s)
    except subprocess.TimeoutExpired:
        proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            kill_session(proc.pid)
    return proc.returncode, out, err


@pytest.fixture(scope="module")
def process_run_s(tiny_run: Path, tmp_path_factory: pytest.TempPathFactory) -> float:
    run = copy_run(tiny_run, tmp_path_factory.mktemp("timing") / "run")
    return _clean_duration_s("process", str(run), "--no-report", "-q")


@pytest.mark.parametrize("case", range(6))
def test_process_killed_at_a_random_point(case: int, process_run_s: float, other_set: Path,
                                          clean_set: dict[str, bytes], tmp_path: Path) -> None:
    import shutil

    rng = np.random.default_rng([SEED, case])
    name = list(SIGNALS)[case % 3]
    delay = float(rng.uniform(0.15, 1.0)) * process_run_s
    run = tmp_path / "run"
    shutil.copytree(other_set, run)  # an earlier set, made with other settings
    out = run / "results"
    old = set_bytes(out)
    rc, _, err = _kill_at(_start("process", str(run), "--no-report", "-q"), SIGNALS[name],
                          delay)
    what = f"{name} at {delay:.2f} s: rc {rc}: {err[-800:]}"
    assert rc == 0 or rc in EXPECTED_RC[name], what
    assert "Traceback" not in err, what
    if rc > 0:
        assert err.strip().splitlines() == [
            f"interrupted ({name}): what was not finished was discarded, nothing half "
            "written was kept (run the command again to complete it)"], what
    if assert_whole_or_absent(out):  # the earlier set or the new one, never a mix
        settings = (read_json(out / "provenance.json") or {})["settings"]
        assert set_bytes(out) == (old if settings["clearance_tolerance"] == 0.05 else clean_set)
    else:
        assert name == "SIGKILL", what  # only a kill between the two renames of the swap
    if name != "SIGKILL":
        assert not leftovers(out), (what, leftovers(out))
    again = process_run(run)
    assert again.ok, (what, again.message)
    assert set_bytes(out) == clean_set, what
    assert not leftovers(out), what


@pytest.fixture(scope="module")
def campaign(tiny_run: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("campaign")
    for i in range(4):
        copy_run(tiny_run, root / "case1" / f"run_{i}")
    return root


@pytest.fixture(scope="module")
def batch_run_s(campaign: Path, tmp_path_factory: pytest.TempPathFactory) -> float:
    import shutil

    root = tmp_path_factory.mktemp("timing_batch") / "c"
    shutil.copytree(campaign, root)
    return _clean_duration_s("batch", str(root), "--jobs", "2", "-q")


@pytest.mark.parametrize("name", list(SIGNALS))
def test_batch_killed_at_a_random_point(name: str, batch_run_s: float, campaign: Path,
                                        clean_set: dict[str, bytes], tmp_path: Path) -> None:
    import shutil

    from rubexp.pipeline.batch import run_batch
    from rubexp.pipeline.executors import ExecutorSpec

    rng = np.random.default_rng([SEED, list(SIGNALS).index(name), 7])
    delay = float(rng.uniform(0.4, 0.9)) * batch_run_s
    root = tmp_path / "c"
    shutil.copytree(campaign, root)
    proc = _start("batch", str(root), "--jobs", "2")
    try:
        try:
            out, err = proc.communicate(timeout=delay)
            t_exit = 0.0
        except subprocess.TimeoutExpired:
            before = session_pids(proc.pid)
            t_sig = time.monotonic()
            proc.send_signal(SIGNALS[name])
            proc.wait(timeout=30)  # the batch itself (its output pipes may stay open)
            t_exit = time.monotonic() - t_sig
            # no worker outlives its batch: the whole session is gone, promptly
            gone = wait_until(lambda: not session_pids(proc.pid), 10.0)
            assert gone, f"{name}: processes left: {session_pids(proc.pid)} (of {before})"
            out, err = proc.communicate(timeout=10)
    finally:
        kill_session(proc.pid)
    rc = proc.returncode
    what = f"{name} at {delay:.2f} s: rc {rc}: {out[-1500:]} {err[-800:]}"
    assert rc == 0 or rc in EXPECTED_RC[name], what
    assert "Traceback" not in out + err and "no run directories" not in out + err, what
    if name == "SIGTERM" and rc != 0:
        assert t_exit < 1.0 + 3.0, what  # the workers' grace, at most
    if rc in (130, 143):
        summary = [line for line in out.splitlines() if " runs: " in line]
        assert summary and f"INTERRUPTED by {name}" in summary[0], what
    runs = sorted(root.glob("case1/run_*"))
    for r in runs:
        assert_whole_or_absent(r / "results")
        if name != "SIGKILL":
            assert not leftovers(r / "results"), (what, leftovers(r / "results"))
    again = run_batch(root, executor=ExecutorSpec(kind="serial"))
    assert again.exit_code == 0, again.table()
    for r in runs:
        assert set_bytes(r / "results") == clean_set, (what, r)
        assert not leftovers(r / "results")


_CHILD = """
import sys
from test_batch_fakes import fake_process
from rubexp.pipeline.batch import run_batch
from rubexp.pipeline.executors import ExecutorSpec
run_batch(sys.argv[1], process_fn=fake_process,
          settings={"sleep_s": 0.5, "calls_log": sys.argv[2]},
          executor=ExecutorSpec(kind="process", jobs=2))
"""


def test_workers_stop_processing_when_their_batch_is_killed(tmp_path: Path) -> None:
    """SIGKILL of the batch process alone (not its process group): its workers notice and
    exit, and start no run after it (the old code's went on through the queued runs)."""
    from test_batch_fakes import make_campaign

    make_campaign(tmp_path / "c", n_runs=12)
    log = tmp_path / "calls.log"
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(tmp_path / "c"), str(log)],
                            env=child_env(), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        assert wait_until(lambda: log.is_file() and len(log.read_text().split()) >= 2, 60.0)
        workers = session_pids(proc.pid)
        assert len(workers) >= 3, workers  # the forkserver and two workers at least
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        assert wait_until(lambda: not session_pids(proc.pid), 10.0), session_pids(proc.pid)
        started = log.read_text().split()
        time.sleep(1.0)  # a worker left alive would pick up a queued run within 0.5 s
        assert log.read_text().split() == started
        assert len(started) < 12
    finally:
        kill_session(proc.pid)
        if proc.stderr is not None:
            proc.stderr.close()


def test_no_leaked_semaphore_warning_after_a_kill(tiny_run: Path, tmp_path: Path) -> None:
    """SIGKILL of ``rubexp process`` on two workers: its resource tracker releases the pools'
    semaphores without a word (before: "There appear to be 5 leaked semaphore objects" on the
    terminal, after the kill)."""
    run = copy_run(tiny_run, tmp_path / "run")
    proc = _start("process", str(run), "-j", "2", "--no-report", "-q")
    try:
        # the tracker, the forkserver and a worker at least: the pool's semaphores exist
        assert wait_until(lambda: len(session_pids(proc.pid)) >= 3, 60.0)
        time.sleep(0.3)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        assert wait_until(lambda: not session_pids(proc.pid), 15.0), session_pids(proc.pid)
        assert proc.stderr is not None
        err = proc.stderr.read()
    finally:
        kill_session(proc.pid)
    assert "leaked" not in err, err


_LATE_SIGINT = """
import os, signal, sys, time


class Late:
    def __del__(self):  # run as the interpreter clears __main__, after its signal teardown
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.3)


late = Late()
from rubexp.cli import main
sys.argv = ["rubexp", "settings"]
main()
"""


def test_a_signal_in_the_last_teardown_does_not_end_a_finished_command(tmp_path: Path) -> None:
    """A Ctrl-C that lands after the command finished, once Python has put the default
    handlers back (the issue's: SIGINT just after a batch finished, exit -2 with its results
    complete): ignored, the command's own exit code."""
    proc = subprocess.run([sys.executable, "-c", _LATE_SIGINT], env=child_env(),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])
    assert "window_s" in proc.stdout  # the command's output, whole

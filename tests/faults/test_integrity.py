"""Integrity under concurrency: the bytes read are the bytes hashed, one writer per results
folder, and a results object never mixes two sets.

* A record replaced while a run reads it (an atomic rename, as a DAQ rewriting its file
  does) fails that record by name; its entry in ``provenance.json`` names no hash and nothing
  from it is cached, so once the old file is back the rerun is the clean run, byte for byte
  (before: exit 0, the new file's numbers stored under the old file's hash, and the rerun
  "skipped (up to date)").
* Two writers of one results folder: the second waits (saying for whom) or, with
  ``--no-wait``, fails at once naming the holder's pid; a dead holder's lock is taken over.
* A :class:`~rubexp.results.RunResults` refuses arrays of a set that replaced its own.
"""

from __future__ import annotations

import json
import os
import select
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from faults_common import child_env, copy_run, rubexp_cmd, set_bytes

from rubexp.atomic import _host_tag
from rubexp.atomic.lock import FolderLock, lock_path
from rubexp.io.hdf5 import HDF5Backend
from rubexp.pipeline.process import assemble_run, plan_run, process_run
from rubexp.results import ResultsError, read_results

TARGET = 2  # the record replaced: the third of the tiny run (8 Hz, a backward whirl tap)


def _records(run: Path) -> list[Path]:
    return sorted((run / "records").glob("*.h5"))


def _replace(target: Path, other: Path) -> None:
    """Put ``other``'s bytes at ``target`` as a DAQ does: a new file renamed onto it."""
    tmp = target.with_name(".incoming.tmp")
    shutil.copyfile(other, tmp)
    os.replace(tmp, target)


def _check_after(run: Path, res, target: Path, old: bytes,  # noqa: ANN001
                 clean_set: dict[str, bytes]) -> None:
    """What a run whose record was replaced under it must leave, and the rerun."""
    key = f"records/{target.name}"
    mine = [m for s, m in res.failures if s == str(target)]
    assert res.status == "processed" and len(mine) == 1, res.failures
    assert "replaced by another file while this run read it" in mine[0]
    assert target.name not in set(res.table["record"])  # no row from the new bytes
    prov = json.loads((run / "results" / "provenance.json").read_text())
    assert prov["inputs"][key].startswith("changing"), prov["inputs"][key]
    assert not (run / "results" / "cache" / f"records__{target.name}.npz").exists()
    target.write_bytes(old)  # the old file back
    again = process_run(run, jobs=1)
    assert again.status == "processed" and again.ok, (again.status, again.failures)
    assert set_bytes(run / "results") == clean_set


def test_a_record_replaced_while_it_is_read_fails_by_name(
        tiny_run: Path, tmp_path: Path, clean_set: dict[str, bytes],
        monkeypatch: pytest.MonkeyPatch) -> None:
    """In this process (``--jobs 1``): the file is replaced between two channel reads."""
    run = copy_run(tiny_run, tmp_path / "run")
    recs = _records(run)
    target, other = recs[TARGET], recs[TARGET + 1]
    old = target.read_bytes()
    real = HDF5Backend.read_channel
    done: list[bool] = []

    def read_then_replace(self: HDF5Backend, name: str):  # noqa: ANN202
        out = real(self, name)
        if Path(self.path) == target and not done:
            done.append(True)
            _replace(target, other)  # the next channels come from the new file
        return out

    monkeypatch.setattr(HDF5Backend, "read_channel", read_then_replace)
    res = process_run(run, jobs=1)
    monkeypatch.undo()
    assert done
    _check_after(run, res, target, old, clean_set)


def test_a_record_replaced_before_the_workers_read_it_fails_by_name(
        tiny_run: Path, tmp_path: Path, clean_set: dict[str, bytes]) -> None:
    """On a pool (``--jobs 2``): replaced after the run hashed and opened it, before its
    worker read it."""
    run = copy_run(tiny_run, tmp_path / "run")
    recs = _records(run)
    target, other = recs[TARGET], recs[TARGET + 1]
    old = target.read_bytes()
    plan = plan_run(run)
    assert not isinstance(plan, type(None)) and hasattr(plan, "records")
    _replace(target, other)
    res = assemble_run(plan, jobs=2)
    _check_after(run, res, target, old, clean_set)


def test_a_baseline_replaced_while_it_is_read_fails_the_eccentricity(
        tiny_run: Path, tmp_path: Path) -> None:
    run = copy_run(tiny_run, tmp_path / "run")
    base = sorted((run / "baseline").glob("*.h5"))
    plan = plan_run(run)
    _replace(base[0], base[1])
    res = assemble_run(plan, jobs=1)
    ecc = [m for s, m in res.failures if s == str(run / "baseline")]
    assert len(ecc) == 1 and "replaced by another file" in ecc[0], res.failures
    assert process_run(run, jobs=1).status == "processed"  # never "up to date"


def _dead_pid() -> int:
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


def test_a_second_writer_waits_or_refuses_naming_the_first(tiny_run: Path,
                                                           tmp_path: Path) -> None:
    """The first writer is this test, holding the folder's lock; ``rubexp process``
    with ``--no-wait`` fails at once naming this pid, without it waits, saying so, and
    carries on once the lock is given up."""
    run = copy_run(tiny_run, tmp_path / "run")
    out = run / "results"
    with FolderLock(out, what="test writer") as lock:
        assert lock.held and lock_path(out).is_file()
        refused = subprocess.run(rubexp_cmd("process", str(run), "--no-wait", "--no-report",
                                            "-q", "-j", "1"),
                                 env=child_env(), capture_output=True, text=True, timeout=120)
        assert refused.returncode == 1, refused.stderr
        lines = refused.stderr.strip().splitlines()
        assert len(lines) == 1 and f"pid {os.getpid()}" in lines[0], refused.stderr
        assert "test writer" in lines[0] and str(out) in lines[0]
        assert not out.exists()  # nothing written
        waiter = subprocess.Popen(rubexp_cmd("process", str(run), "--no-report", "-q",
                                             "-j", "1"), env=child_env(),
                                  stderr=subprocess.PIPE, text=True)
        assert waiter.stderr is not None
        ready, _, _ = select.select([waiter.stderr], [], [], 60)
        line = waiter.stderr.readline() if ready else ""
        assert line.startswith(f"waiting for {out}") and f"pid {os.getpid()}" in line, line
        time.sleep(0.5)
        assert waiter.poll() is None and not out.exists()  # still waiting
    assert waiter.wait(timeout=120) == 0, waiter.stderr.read()
    assert read_results(run).status == "loaded"
    assert not lock_path(out).exists()  # given up: removed


def test_a_dead_writers_lock_is_taken_over(tiny_run: Path, tmp_path: Path) -> None:
    run = copy_run(tiny_run, tmp_path / "run")
    out = run / "results"
    lock_path(out).write_text(json.dumps({"pid": _dead_pid(), "host": _host_tag(),
                                          "what": "rubexp process"}))
    res = process_run(run, jobs=1, wait=False, only="speed")
    assert res.status == "processed", res.message


def test_results_held_in_python_refuse_a_replaced_set(tiny_run: Path,
                                                      tmp_path: Path) -> None:
    """Before: a RunResults read results.h5 again by path, and after a later run with
    another spectrum window its table said hann while its arrays were the flattop ones."""
    run = copy_run(tiny_run, tmp_path / "run")
    made = process_run(run, jobs=1, only=["whirl", "spectra"])
    back = read_results(run)
    key = next(iter(back.arrays))
    assert set(back.arrays[key]) == set(made.arrays[key])  # readable while it is the set
    later = process_run(run, jobs=1, only=["whirl", "spectra"],
                        settings={"spectrum_window": "flattop"})
    assert later.settings["spectrum_window"] == "flattop"
    for held in (made, back):
        assert held.settings["spectrum_window"] == "hann"
        with pytest.raises(ResultsError, match="replaced by a later run"):
            held.arrays[key]
    fresh = read_results(run)
    assert fresh.settings["spectrum_window"] == "flattop" and len(fresh.arrays[key])


def test_a_batch_locks_each_run_it_writes(tiny_run: Path, tmp_path: Path) -> None:
    """A run of a batch whose results folder another process holds fails at once with
    ``wait=False`` (the others are processed); waiting, the batch says for whom."""
    from rubexp.pipeline.batch import run_batch
    from rubexp.pipeline.executors import ExecutorSpec

    root = tmp_path / "campaign"
    for name in ("a", "b"):
        copy_run(tiny_run, root / name)
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from rubexp.atomic.lock import FolderLock; "
         "FolderLock(sys.argv[1], what='test writer').acquire(); print('held', flush=True); "
         "time.sleep(120)", str(root / "a" / "results")],
        env=child_env(), stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        res = run_batch(root, only=["speed"], executor=ExecutorSpec(kind="serial"),
                        wait=False, campaign=False)
    finally:
        holder.kill()
        holder.wait()
    by_run = {o.run: o for o in res.outcomes}
    assert by_run["b"].status == "processed", by_run["b"]
    assert by_run["a"].status == "failed" and f"pid {holder.pid}" in by_run["a"].reason
    assert not (root / "a" / "results").exists()

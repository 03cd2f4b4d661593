"""Batches whose unit of work is a record: each record one task, a run assembled once its
records are back, a record that kills its worker failing alone in its run.

On the code before (whole runs as tasks, ``process_one`` calling ``process_run``) a run was
one task: a 74-record run and an 8-record run could not share two workers, and a record that
crashed its worker lost its whole run.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

import rubexp.pipeline.batch_records as batch_records
from rubexp.io import read_run
from rubexp.pipeline.batch import run_batch
from rubexp.pipeline.executors import ExecutorSpec
from rubexp.pipeline.process import process_run
from rubexp.pipeline.task_pool import Task, TaskQueue
from rubexp.results import RESULT_FILES

SERIAL = ExecutorSpec(kind="serial")


@pytest.fixture(scope="module")
def unequal(case1_run_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two runs of the small case-1 sweep: all six records, and the first two of them."""
    root = tmp_path_factory.mktemp("unequal")
    shutil.copytree(case1_run_dir, root / "long", ignore=shutil.ignore_patterns("results"))
    shutil.copytree(case1_run_dir, root / "short", ignore=shutil.ignore_patterns("results"))
    for p in sorted((root / "short" / "records").iterdir())[2:]:
        p.unlink()
    return root


def _set(out: Path) -> dict[str, bytes]:
    return {n: (out / n).read_bytes() for n in RESULT_FILES}


def test_each_record_is_a_task_and_the_runs_are_those_of_process_run(
        unequal: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[str] = []
    real = batch_records.compute_record

    def counted(task: Any) -> Any:
        calls.append(f"{Path(task.record.source).parents[1].name}/{task.name}")
        return real(task)

    monkeypatch.setattr(batch_records, "compute_record", counted)
    res = run_batch(unequal, out_dir=tmp_path / "batch", executor=SERIAL)
    assert res.exit_code == 0, res.table()
    # one task per record, the long run's first (runs are taken in order)
    assert [c.split("/")[0] for c in calls] == ["long"] * 6 + ["short"] * 2
    for run in ("long", "short"):
        assert process_run(unequal / run, out_dir=tmp_path / f"alone_{run}", jobs=1).ok
        assert _set(tmp_path / "batch" / run) == _set(tmp_path / f"alone_{run}")


def test_a_pool_batch_gives_the_serial_bytes(unequal: Path, tmp_path: Path) -> None:
    serial = run_batch(unequal, out_dir=tmp_path / "serial", executor=SERIAL)
    pool = run_batch(unequal, out_dir=tmp_path / "pool", executor=ExecutorSpec(jobs=2))
    assert [o.comparable() for o in pool.outcomes] == [o.comparable() for o in serial.outcomes]
    for run in ("long", "short"):
        assert _set(tmp_path / "pool" / run) == _set(tmp_path / "serial" / run)
    pd.testing.assert_frame_equal(pd.read_csv(pool.campaign_csv),
                                  pd.read_csv(serial.campaign_csv))


def test_a_record_whose_worker_died_fails_alone_and_its_run_is_assembled(
        unequal: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The driver reports the long run's third record as a worker that died even alone; the
    run is assembled without it, the other run is untouched."""
    def driver(queue: TaskQueue, spec: ExecutorSpec, done: Any, crashed: Any, error: Any
               ) -> str:
        while len(queue):
            task: Task = queue.pop()
            if task.tag[0] == "record" and task.tag[1:] == (0, 2):
                crashed(task)
            else:
                done(task, task.fn(*task.args))
        return "inline"

    monkeypatch.setattr(batch_records, "run_tasks", driver)
    res = run_batch(unequal, out_dir=tmp_path / "out", executor=SERIAL)
    long, short = res.outcomes
    assert long.status == "processed" and long.n_records == 6 and long.n_failed == 1
    assert long.failures[0][1] == ("the worker process died while processing this record "
                                   "(crash, os._exit or kill)")
    assert long.failures[0][0] == read_run(unequal / "long").records[2].source  # its third
    table = pd.read_csv(tmp_path / "out" / "long" / "results.csv")
    assert len(table) == 5
    assert short.status == "processed" and short.n_failed == 0
    assert res.exit_code == 1


def test_records_go_to_dask_in_chunks_of_consecutive_records() -> None:
    chunks = batch_records.record_chunks
    todo = list(range(40))
    got = chunks([2.0] * 40, todo, chunked=True)
    assert [i for c in got for i in c] == todo  # every record once, in order
    assert max(map(len, got)) == batch_records.CHUNK_RECORDS
    assert chunks([2.0] * 40, todo, chunked=False) == [(i,) for i in todo]
    assert chunks([2.0] * 8, list(range(8)), chunked=True) == [(i,) for i in range(8)]
    long = chunks([6.0] * 40, todo, chunked=True)  # no more than CHUNK_SECONDS of signal
    assert all(6.0 * len(c) <= batch_records.CHUNK_SECONDS for c in long)
    assert chunks([600.0] * 40, todo, chunked=True) == [(i,) for i in todo]


def test_a_chunk_that_kills_its_worker_is_tried_record_by_record(
        unequal: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """On Dask records go in chunks; the driver reports every task holding the long run's
    third record as a worker that died even alone: its chunk is split, the record fails
    alone, its chunk-mates are processed."""
    seen: list[Any] = []

    def driver(queue: TaskQueue, spec: ExecutorSpec, done: Any, crashed: Any, error: Any
               ) -> str:
        while len(queue):
            task: Task = queue.pop()
            seen.append(task.tag)
            kind, run, *rest = task.tag
            if run == 0 and ((kind == "record" and rest[0] == 2)
                             or (kind == "records" and 2 in rest[0])):
                crashed(task)
            else:
                done(task, task.fn(*task.args))
        return "inline"

    monkeypatch.setattr(batch_records, "run_tasks", driver)
    monkeypatch.setattr(batch_records, "MIN_CHUNKS", 2)
    run_batch(unequal, out_dir=tmp_path / "serial", executor=SERIAL)
    res = run_batch(unequal, out_dir=tmp_path / "out", executor=ExecutorSpec(kind="dask"))
    assert ("records", 0, (0, 1, 2)) in seen and ("record", 0, 2) in seen
    long, short = res.outcomes
    assert long.n_records == 6 and long.n_failed == 1
    assert long.failures[0] == (read_run(unequal / "long").records[2].source,
                                "the worker process died while processing this record "
                                "(crash, os._exit or kill)")
    table = pd.read_csv(tmp_path / "out" / "long" / "results.csv")
    full = pd.read_csv(tmp_path / "serial" / "long" / "results.csv")
    third = Path(long.failures[0][0]).name
    assert len(table) == 5 and third not in set(table["record"])
    pd.testing.assert_frame_equal(  # the chunk-mates: the rows of the serial batch
        table.drop(columns=["confidence"]).reset_index(drop=True),
        full[full["record"] != third].drop(columns=["confidence"]).reset_index(drop=True),
        check_exact=False, rtol=1e-9)
    assert short.n_failed == 0 and _set(tmp_path / "out" / "short") == _set(
        tmp_path / "serial" / "short")

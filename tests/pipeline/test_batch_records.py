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

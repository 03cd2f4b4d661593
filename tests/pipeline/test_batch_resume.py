"""A batch killed half-way (SIGKILL of its whole process group) resumes without redoing runs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
from test_batch_fakes import fake_process, make_campaign

from rubexp.pipeline.batch import run_batch
from rubexp.pipeline.executors import ExecutorSpec

HERE = Path(__file__).resolve().parent

_CHILD = """
import sys
from test_batch_fakes import fake_process
from rubexp.pipeline.batch import run_batch
from rubexp.pipeline.executors import ExecutorSpec
run_batch(sys.argv[1], process_fn=fake_process, settings={"sleep_s": 0.4},
          executor=ExecutorSpec(kind="process", jobs=2))
"""


def _finished(root: Path) -> set[str]:
    return {p.parent.parent.name for p in root.glob("*/*/results/provenance.json")}


def test_killed_batch_resumes_without_redoing_finished_runs(tmp_path: Path) -> None:
    runs = make_campaign(tmp_path, n_runs=8)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH",
                                                                                    "")]))
    child = subprocess.Popen([sys.executable, "-c", _CHILD, str(tmp_path)], env=env,
                             start_new_session=True, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE)
    try:
        # Wait (bounded) for the first finished run, then kill the batch and its workers.
        deadline = time.monotonic() + 60.0
        while not _finished(tmp_path) and child.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert child.poll() is None, child.stderr.read().decode()
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
        child.wait(timeout=30)
        if child.stderr is not None:
            child.stderr.close()
    done_before = _finished(tmp_path)
    assert 1 <= len(done_before) < len(runs)  # killed half-way: some done, some not
    # Whatever was written is whole: each finished run's results parse, its provenance too.
    for r in runs:
        if r.name in done_before:
            json.loads((r / "results" / "provenance.json").read_text())
            assert len(pd.read_csv(r / "results" / "results.csv")) == 3

    log = tmp_path / "calls.log"
    res = run_batch(tmp_path, process_fn=fake_process, settings={"calls_log": str(log)},
                    executor=ExecutorSpec(kind="serial"))
    skipped = {o.run.split("/")[-1] for o in res.skipped}
    processed = {o.run.split("/")[-1] for o in res.processed}
    assert skipped == done_before
    assert processed == {r.name for r in runs} - done_before
    assert set(log.read_text().split()) == processed  # finished runs were not redone
    assert res.exit_code == 0
    assert len(pd.read_csv(res.campaign_csv)) == 3 * len(runs)

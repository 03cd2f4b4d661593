"""Modules imported ahead on a thread, and the pool's preload: each list names modules that
exist (the thread swallows import errors, so a stale name would silently do nothing), and
the processing workers' preload stays free of what they never use (pandas, matplotlib)."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from rubexp.pipeline.executors import BATCH_PRELOAD, PRELOAD, REPORT_PRELOAD, default_jobs
from rubexp.pipeline.import_ahead import ASSEMBLY_MODULES, REPORT_MODULES

REPO = Path(__file__).resolve().parents[2]


def _fresh_python(code: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=120, check=False)


def test_every_listed_module_exists() -> None:
    for name in (*ASSEMBLY_MODULES, *REPORT_MODULES, *PRELOAD, *BATCH_PRELOAD,
                 *REPORT_PRELOAD):
        assert importlib.util.find_spec(name) is not None, name


def test_a_batch_preloads_what_a_run_assembly_imports() -> None:
    assert set(ASSEMBLY_MODULES) <= set(BATCH_PRELOAD)
    assert "rubexp.pipeline.batch" in BATCH_PRELOAD


def test_the_thread_imports_the_modules_and_skips_a_bad_name() -> None:
    proc = _fresh_python("""
import json, sys
from rubexp.pipeline.import_ahead import import_ahead
t = import_ahead(["no_such_module_xyz", "rubexp.analysis.transitions"])
t.join(60)
print(json.dumps([t.is_alive(), "rubexp.analysis.transitions" in sys.modules,
                  "pandas" in sys.modules]))
""")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == [False, True, True]


def test_the_processing_workers_preload_imports_no_pandas_or_matplotlib() -> None:
    proc = _fresh_python(f"""
import json, sys
for name in {list(PRELOAD)!r}:
    __import__(name)
print(json.dumps([m for m in ("pandas", "matplotlib") if m in sys.modules]))
""")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == []


@pytest.mark.skipif(default_jobs() < 2, reason="a pool needs two CPUs (one job: no pool)")
def test_the_parent_of_a_pool_run_needs_no_scipy_stats(case1_run_dir: Path,
                                                         tmp_path: Path) -> None:
    # the eccentricity's fit, scipy.stats's one user, runs on a worker whenever there is a
    # pool: the thread does not import it (it took the workers' CPU), and nothing after the
    # records asks for it
    proc = _fresh_python(f"""
import json, sys
from rubexp.pipeline.process import process_run
res = process_run({str(case1_run_dir)!r}, out_dir={str(tmp_path / "out")!r}, force=True,
                  jobs=2)
print(json.dumps([res.status, res.n_failed, "scipy.stats" in sys.modules,
                  "pandas" in sys.modules]))
""")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.splitlines()[-1]) == ["processed", 0, False, True]


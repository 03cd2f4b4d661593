"""Finding that a run is up to date: no scipy, matplotlib or pandas imported, and the same
answer and summary as the full check.

Each import check runs in a fresh interpreter (``python -c``): this test process has those
modules loaded already. On the code before, the check went through
``rubexp.pipeline.process`` and ``rubexp.io`` and imported all three (and the command
started the pool's server, which imports the whole stack, before finding nothing to do).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rubexp.pipeline.freshness import summarize, up_to_date
from rubexp.pipeline.process import process_run
from rubexp.results import read_results

REPO = Path(__file__).resolve().parents[2]
HEAVY = ("scipy", "matplotlib", "pandas")


@pytest.fixture(scope="module")
def done(case1_run_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the small case-1 run, processed with its (PNG) report."""
    dst = tmp_path_factory.mktemp("fresh") / "run"
    shutil.copytree(case1_run_dir, dst, ignore=shutil.ignore_patterns("results"))
    res = process_run(dst, report=True, jobs=1)
    assert res.status == "processed" and res.ok
    return dst


def _fresh_python(code: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=120, check=False)


def test_the_up_to_date_check_imports_no_scipy_matplotlib_or_pandas(done: Path) -> None:
    proc = _fresh_python(f"""
import json, sys
from rubexp.pipeline.freshness import is_up_to_date, up_to_date
fresh = is_up_to_date({str(done)!r})
summary = up_to_date({str(done)!r}, report_formats=("png",))
print(json.dumps([fresh, summary is not None and summary.status,
                  [m for m in {HEAVY!r} if m in sys.modules]]))
""")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == [True, "skipped", []]


def test_the_command_finds_nothing_to_do_without_them(done: Path) -> None:
    proc = _fresh_python(f"""
import atexit, sys
atexit.register(lambda: print("heavy:", [m for m in {HEAVY!r} if m in sys.modules]))
sys.argv = ["rubexp", "process", {str(done)!r}]
from rubexp.cli import main
main()
""")
    assert proc.returncode == 0, proc.stderr
    assert "skipped (up to date)" in proc.stdout
    assert "heavy: []" in proc.stdout


def test_the_summary_read_from_the_files_is_the_results_one(done: Path) -> None:
    light = up_to_date(done, report_formats=("png",))
    assert light is not None
    full = summarize(read_results(done))
    # everything but what says how it was got (status, message, time)
    for name in ("run_dir", "out_dir", "n_records", "n_windows", "regimes",
                 "n_low_confidence", "eccentricity", "warnings", "failures"):
        assert getattr(light, name) == getattr(full, name), name
    assert light.n_windows > 0 and sum(light.regimes.values()) == light.n_windows


def test_anything_to_do_is_left_to_the_full_check(done: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    shutil.copytree(done, run)
    assert up_to_date(run, report_formats=("png",)) is not None
    assert up_to_date(run, report_formats=("png", "pdf")) is None  # no PDFs yet
    assert up_to_date(run, settings=None, only=("whirl",)) is not None
    from rubexp.pipeline.settings import ProcessSettings

    assert up_to_date(run, settings=ProcessSettings(window_s=1.0)) is None
    (run / "results" / "report" / "whirl.png").write_bytes(b"not the figure")
    assert up_to_date(run, report_formats=("png",)) is None
    assert up_to_date(run) is not None  # without the report: the results are fresh
    rec = sorted((run / "records").iterdir())[0]
    rec.write_bytes(rec.read_bytes() + b"\0")
    assert up_to_date(run) is None

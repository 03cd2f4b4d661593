"""``rubexp process`` returns only after every process it started has exited.

The command runs in a session of its own; once it has returned, no process of that session
may be left (its pool's workers, the pool's forkserver, multiprocessing's resource tracker).
On the code before, the forkserver and the resource tracker were still there when the
command returned, and left up to two seconds later (a benchmark's harness saw them).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").is_file(),
                                reason="reads the process table from /proc (Linux)")


def _session(sid: int) -> list[str]:
    """``pid state command`` of each process of session ``sid`` (zombies included)."""
    left = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            stat = Path(f"/proc/{d}/stat").read_text()
            cmd = Path(f"/proc/{d}/cmdline").read_bytes().replace(b"\0", b" ")[:100]
        except OSError:  # gone meanwhile
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if int(fields[3]) == sid:
            left.append(f"{d} {fields[0]} {cmd.decode(errors='replace')}")
    return left


@pytest.mark.parametrize("args", [["--no-report"], ["--pdf"]], ids=["no-report", "report-pdf"])
def test_no_process_of_the_command_outlives_it(case1_run_dir: Path, tmp_path: Path,
                                               args: list[str]) -> None:
    run = tmp_path / "run"
    shutil.copytree(case1_run_dir, run, ignore=shutil.ignore_patterns("results"))
    proc = subprocess.Popen(
        [sys.executable, "-c", "from rubexp.cli import main; main()", "process", str(run),
         "--force", "--jobs", "2", "-q", *args],
        env={**os.environ, "PYTHONPATH": str(REPO)}, start_new_session=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = proc.communicate(timeout=300)
    left = _session(proc.pid)
    assert proc.returncode == 0, err
    assert left == [], left
    assert (run / "results" / "results.csv").is_file()
    report = run / "results" / "report"
    if "--pdf" in args:  # the report with each figure as PDF too
        assert (report / "whirl.png").is_file()
        assert (report / "whirl.pdf").read_bytes()[:5] == b"%PDF-"
    else:
        assert not report.exists()
    assert "leaked" not in err  # the resource tracker stopped with nothing registered

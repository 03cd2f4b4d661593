"""What interrupted writers leave is cleaned by the next run; what is not rubexp's is never
touched; the environment failures of issue 13 are one line each.

Each test failed on the code before this suite (commit 1693e69) unless its docstring says
otherwise: temporary files in ``report/`` stayed forever (the cleaning ran only when results
were rewritten), a live writer's staging folder was deleted by a second one, a swap cut by a
kill lost the new set, and ``--out`` naming a folder with other files deleted them.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import uuid
from pathlib import Path

import pytest
from click.testing import CliRunner
from faults_common import child_env, copy_run, leftovers, rubexp_cmd, set_bytes

import rubexp.atomic as atomic
from rubexp.cli import main
from rubexp.pipeline.process import process_run


def _dead_pid() -> int:
    """The pid of a process that has exited (reuse within the test is negligible)."""
    p = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                       capture_output=True, text=True, check=True)
    return int(p.stdout)


def _dead_tag() -> str:
    live = atomic.writer_tag()
    host = live.split("-")[0]
    return f"{host}-{_dead_pid()}-{uuid.uuid4().hex[:8]}"


@pytest.fixture
def run(tiny_run: Path, tmp_path: Path) -> Path:
    return copy_run(tiny_run, tmp_path / "run")


def test_temporary_files_of_dead_writers_are_removed_by_the_next_run(
        run: Path, clean_set: dict[str, bytes]) -> None:
    first = process_run(run)
    assert first.status == "processed"
    report = run / "results" / "report"
    report.mkdir()
    dead = report / f".whirl.png.{_dead_tag()}.tmp"  # a report cut by SIGTERM/SIGKILL
    legacy = report / ".summary.html.0123456789ab.tmp"  # written by an older rubexp
    live = report / f".orbits.png.{atomic.writer_tag()}.tmp"  # a writer still at work
    for p in (dead, legacy, live):
        p.write_bytes(b"half a figure")
    again = process_run(run)  # fresh: nothing is rewritten, the leftovers go all the same
    assert again.status == "skipped"
    assert not dead.exists() and not legacy.exists()
    assert live.exists()
    assert set_bytes(run / "results") == clean_set


def test_a_live_writers_staging_folder_is_left_alone(run: Path) -> None:
    live = run / f".results.staging-{atomic.writer_tag()}"
    live.mkdir()
    (live / "results.h5").write_bytes(b"being written")
    dead = run / f".results.staging-{_dead_tag()}"
    dead.mkdir()
    (dead / "results.h5").write_bytes(b"killed")
    assert process_run(run).status == "processed"
    assert live.is_dir() and (live / "results.h5").read_bytes() == b"being written"
    assert not dead.exists()


def test_a_swap_cut_by_a_kill_is_completed(run: Path, clean_set: dict[str, bytes]) -> None:
    """Killed between the two renames: no results/, the whole new set in staging."""
    process_run(run)
    os.replace(run / "results", run / f".results.staging-{_dead_tag()}")
    res = process_run(run)
    assert res.status == "skipped", res.message  # moved in, whole and fresh: not redone
    assert set_bytes(run / "results") == clean_set
    assert not leftovers(run / "results")


def test_an_output_folder_with_other_files_is_refused_and_kept(run: Path, tmp_path: Path
                                                              ) -> None:
    """``--out`` naming a folder of the user's: refused, never replaced (the old code moved
    it aside and deleted it)."""
    mine = tmp_path / "my_documents"
    mine.mkdir()
    (mine / "notes.txt").write_text("precious\n")
    res = process_run(run, out_dir=mine)
    assert res.status == "failed"
    assert str(mine) in res.message and "notes.txt" in res.message
    assert (mine / "notes.txt").read_text() == "precious\n"
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]
    cli = CliRunner().invoke(main, ["process", str(run), "--out", str(mine), "--no-report"])
    assert cli.exit_code == 1 and "Traceback" not in cli.output
    assert len(cli.output.strip().splitlines()) == 1 and "notes.txt" in cli.output
    assert (mine / "notes.txt").read_text() == "precious\n"
    # an empty folder, or a results folder, is fine
    empty = tmp_path / "empty"
    empty.mkdir()
    assert process_run(run, out_dir=empty).status == "processed"
    assert process_run(run, out_dir=empty, force=True).status == "processed"


def test_permission_denied_is_one_line_naming_the_folder(
        run: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A results folder that cannot be written (as root, os.access is what tells: patched
    here; a real chmod below where this does not run as root). On the old code this was
    only found when renaming, after all the work (and a batch reported an internal error)."""
    assert process_run(run).status == "processed"
    before = set_bytes(run / "results")
    out = run / "results"
    real = os.access

    def no_write_in_results(path: object, mode: int, *a: object, **k: object) -> bool:
        if Path(str(path)) == out and mode & os.W_OK:
            return False
        return real(path, mode, *a, **k)  # type: ignore[arg-type]

    monkeypatch.setattr(os, "access", no_write_in_results)
    cli = CliRunner().invoke(main, ["process", str(run), "--force", "--no-report", "-q"])
    assert cli.exit_code == 1, cli.output
    assert cli.output.strip() == (f"error: {out}: Permission denied: results not written "
                                  "(the earlier results are untouched)")
    from rubexp.pipeline.batch import run_batch
    from rubexp.pipeline.executors import ExecutorSpec

    batch = run_batch(run, force=True, executor=ExecutorSpec(kind="serial"))
    assert batch.failed and "Permission denied" in batch.failed[0].reason
    assert "internal error" not in batch.failed[0].reason
    monkeypatch.undo()
    assert set_bytes(out) == before


@pytest.mark.skipif(sys.platform == "win32" or os.geteuid() == 0,
                    reason="file permissions do not bind root")
def test_a_read_only_results_folder_is_one_line(run: Path) -> None:
    assert process_run(run).status == "processed"
    out = run / "results"
    before = set_bytes(out)
    out.chmod(0o555)
    try:
        proc = subprocess.run(rubexp_cmd("process", str(run), "--force", "--no-report", "-q"),
                              env=child_env(), capture_output=True, text=True, timeout=120)
    finally:
        out.chmod(0o755)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "Permission denied" in proc.stderr and str(out) in proc.stderr
    assert set_bytes(out) == before


def test_a_read_only_disk_reads_but_never_writes(small_tmpfs: Path, tiny_run: Path) -> None:
    """Results on a read-only file system: read as they are, a rewrite is one line (this
    one passed on the old code for ``process``; the batch named it an internal error)."""
    run = copy_run(tiny_run, small_tmpfs / "run")
    assert process_run(run).status == "processed"
    before = set_bytes(run / "results")
    r = subprocess.run(["mount", "-o", "remount,ro", str(small_tmpfs)], capture_output=True)
    if r.returncode != 0:
        pytest.skip("cannot remount read-only here")
    runner = CliRunner()
    ok = runner.invoke(main, ["process", str(run), "--no-report", "-q"])
    assert ok.exit_code == 0, ok.output  # up to date: nothing to write
    forced = runner.invoke(main, ["batch", str(run), "--serial", "--force"])
    assert forced.exit_code == 1 and "Traceback" not in forced.output
    assert "Read-only file system" in forced.output and "internal error" not in forced.output
    rows = runner.invoke(main, ["process", str(run), "--force", "--no-report", "-q"])
    assert rows.exit_code == 1
    assert rows.output.strip() == (f"error: {run}: Read-only file system: results not "
                                   "written (the earlier results are untouched)")
    assert set_bytes(run / "results") == before


def test_a_mixed_set_is_never_up_to_date(run: Path, other_set: Path,
                                         clean_set: dict[str, bytes]) -> None:
    """What the old writer left after a crash on a full disk: a new results.csv beside the
    old results.h5 and provenance.json. Once space is back, the rerun redoes the set."""
    shutil.copytree(other_set / "results", run / "results")
    (run / "results" / "results.csv").write_bytes(clean_set["results.csv"])
    res = process_run(run, settings={"clearance_tolerance": 0.05})  # the old set's own settings
    assert res.status == "processed", res.message
    assert "damaged or incomplete" in str(res.provenance["reason"])
    assert process_run(run).status == "processed"
    assert set_bytes(run / "results") == clean_set

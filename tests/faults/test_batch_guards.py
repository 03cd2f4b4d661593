"""``rubexp batch`` writes only where it may, refuses a malformed scheduler at once, and says
what finished when it is interrupted or cannot write its campaign table.

Each test failed on the code before this suite (commit 1693e69): ``--out`` / a pipeline's
``out`` naming a folder with other files got results written beside them, a malformed
``--scheduler`` was tried (a traceback or a 20 s wait, exit 1), an interrupt before the first
run ended said "no run directories" (exit 2), and a campaign table that could not be written
was a bare error without the table of runs.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest
from click.testing import CliRunner
from test_batch_fakes import make_campaign

import rubexp.pipeline.batch as batch
import rubexp.pipeline.batch_records as batch_records
from rubexp.cli import main
from rubexp.pipeline.batch import OUT_MARKER, run_batch
from rubexp.pipeline.executors import ExecutorSpec


def _invoke(*args: str):
    return CliRunner().invoke(main, ["batch", *args])


def _tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_an_out_folder_with_other_content_is_refused(tmp_path: Path) -> None:
    make_campaign(tmp_path / "c", n_runs=2, n_records=1)
    theirs = tmp_path / "theirs"
    (theirs / "sub").mkdir(parents=True)
    (theirs / "thesis.tex").write_text("years of work\n")
    (theirs / "sub" / "data.bin").write_bytes(b"\x00\x01")
    before = _tree(theirs)
    res = _invoke(str(tmp_path / "c"), "--serial", "--out", str(theirs))
    assert res.exit_code == 2, res.output  # a bad command-line value
    assert "--out" in res.output and str(theirs) in res.output and "thesis.tex" in res.output
    assert "Traceback" not in res.output
    assert _tree(theirs) == before


def test_a_pipeline_out_that_reaches_an_existing_folder_is_refused(tmp_path: Path) -> None:
    make_campaign(tmp_path / "proj" / "c", n_runs=1, n_records=1)
    (tmp_path / "proj" / "notes.txt").write_text("mine\n")
    pipes = tmp_path / "proj" / "pipes" / "deep"
    pipes.mkdir(parents=True)
    for out in ("../..", str(tmp_path / "proj")):  # relative and absolute
        pipe = pipes / "p.toml"
        pipe.write_text(f'name = "p"\nruns = ["../../c"]\nout = "{out}"\n')
        before = _tree(tmp_path / "proj")
        res = _invoke(str(pipe), "--serial")
        assert res.exit_code == 1, res.output  # a bad input file
        assert str(pipe) in res.output and "out:" in res.output, res.output
        assert "notes.txt" in res.output or "c" in res.output
        assert _tree(tmp_path / "proj") == before


def test_a_new_or_empty_out_folder_is_taken_and_marked(tmp_path: Path) -> None:
    make_campaign(tmp_path / "c", n_runs=2, n_records=1)
    new = tmp_path / "new"
    res = _invoke(str(tmp_path / "c"), "--serial", "--out", str(new), "-q")
    assert res.exit_code == 1  # opaque records fail: but the folder was taken
    assert (new / OUT_MARKER).is_file() and (new / "choi1994-case1").is_dir()
    again = _invoke(str(tmp_path / "c"), "--serial", "--out", str(new))
    assert "2 runs: 0 processed, 2 skipped" in again.output  # its own folder: written into
    empty = tmp_path / "empty"
    empty.mkdir()
    res = _invoke(str(tmp_path / "c"), "--serial", "--out", str(empty), "-q")
    assert (empty / OUT_MARKER).is_file()


@pytest.mark.parametrize("address", [
    "tcp://host:notaport", "localhost", "tcp://:8786", "http://host:8786",
    "tcp://host:99999", "tcp://ho st:8786", "tcp://host:", "inproc://",
    "inproc://x",  # well formed, but only the process it runs in reaches it (before: 20 s,
                   # then a bare TimeoutError)
])
def test_a_malformed_scheduler_is_a_usage_error_at_once(
        address: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    distributed = pytest.importorskip("distributed")

    def no_connection(*_a: object, **_k: object) -> None:
        raise AssertionError("a malformed address must not be tried")

    monkeypatch.setattr(distributed, "Client", no_connection)
    make_campaign(tmp_path, n_runs=1, n_records=1)
    res = _invoke(str(tmp_path), "--scheduler", address)
    assert res.exit_code == 2, res.output
    assert "--scheduler" in res.output and "invalid address" in res.output
    assert "Traceback" not in res.output


def test_an_interrupt_before_the_first_run_ended_says_so(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    make_campaign(tmp_path, n_runs=2, n_records=1)

    def interrupted(*_a: object, **_k: object) -> None:
        raise KeyboardInterrupt  # Ctrl-C while the first run is processed

    monkeypatch.setattr(batch_records, "plan_task", interrupted)  # the first task of a run
    res = _invoke(str(tmp_path), "--serial")
    assert res.exit_code == 130, res.output
    assert "no run directories" not in res.output
    assert "INTERRUPTED by SIGINT after 0 of 2 runs" in res.output
    assert not (tmp_path / "campaign.csv").exists()


def test_a_campaign_table_that_cannot_be_written_is_one_line(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from test_batch_fakes import fake_process

    make_campaign(tmp_path, n_runs=2, n_records=2)

    def no_space(*_a: object, **_k: object) -> Path:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp_path / "campaign.csv"))

    monkeypatch.setattr(batch, "write_campaign", no_space)
    res = run_batch(tmp_path, process_fn=fake_process, executor=ExecutorSpec(kind="serial"))
    assert res.exit_code == 1 and res.campaign_csv is None
    assert len(res.processed) == 2  # the runs themselves went through
    table = res.table()
    assert (f"campaign table not written: {tmp_path / 'campaign.csv'}: No space left on device"
            in table.splitlines())


def test_a_campaign_table_cut_by_a_kill_is_cleaned(tmp_path: Path) -> None:
    from test_batch_fakes import fake_process

    make_campaign(tmp_path, n_runs=1, n_records=1)
    stale = tmp_path / ".campaign.csv.0123456789ab.tmp"  # a kill during the rename
    stale.write_text("run,rig\n")
    res = run_batch(tmp_path, process_fn=fake_process, executor=ExecutorSpec(kind="serial"))
    assert res.exit_code == 0 and not stale.exists()


def test_jobs_beyond_the_cpus_are_capped_with_a_warning(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``--jobs 64`` on 2 cores started 64 workers without a word."""
    import rubexp.pipeline.executors as executors
    from rubexp.pipeline.process import resolve_jobs

    monkeypatch.setattr(executors, "default_jobs", lambda: 2)
    assert resolve_jobs(64) == 2 and resolve_jobs(1) == 1
    make_campaign(tmp_path, n_runs=1, n_records=1)
    seen: list[int] = []
    real = executors.ExecutorSpec.__post_init__

    def spy(self: ExecutorSpec) -> None:
        seen.append(self.n_workers)
        real(self)

    monkeypatch.setattr(executors.ExecutorSpec, "__post_init__", spy)
    res = _invoke(str(tmp_path), "--jobs", "64", "-q")
    lines = [ln for ln in res.output.splitlines() if ln.startswith("warning: --jobs")]
    assert lines == ["warning: --jobs 64: only 2 CPU(s) available to this process; "
                     "using 2 worker(s)"], res.output
    assert seen and max(seen) == 2, seen

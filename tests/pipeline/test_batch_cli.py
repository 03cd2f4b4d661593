"""``rubexp batch``: exit codes 0 / 1 / 2, closing table, quiet in pipes, pipeline files."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from test_batch_fakes import make_campaign

from rubexp.cli import main


def _invoke(*args: str):
    return CliRunner().invoke(main, ["batch", *args], catch_exceptions=False)


@pytest.mark.parametrize("args", [
    ["--serial", "--dask-local"],
    ["--serial", "--scheduler", "tcp://h:1"],
    ["--only", "sped"],
    ["--jobs", "0"],
    ["--serial", "--pdf", "--no-report"],
])
def test_usage_errors_exit_2(tmp_path: Path, args: list[str]) -> None:
    make_campaign(tmp_path, n_runs=1)
    res = _invoke(str(tmp_path), *args)
    assert res.exit_code == 2
    assert "Traceback" not in res.output


def test_no_runs_is_a_usage_error(tmp_path: Path) -> None:
    res = _invoke(str(tmp_path), "--serial")
    assert res.exit_code == 2 and "no run directories" in res.output


def test_bad_settings_file_names_file_and_key(tmp_path: Path) -> None:
    make_campaign(tmp_path / "c", n_runs=1)
    bad = tmp_path / "s.toml"
    bad.write_text("settle_z = 1.0\n")
    res = _invoke(str(tmp_path / "c"), "--serial", "--settings", str(bad))
    assert res.exit_code == 1  # a bad input file (not a bad command-line value)
    assert "settle_z" in res.output and "unknown key" in res.output


def test_bad_pipeline_file_names_file_and_key(tmp_path: Path) -> None:
    make_campaign(tmp_path / "c", n_runs=1)
    pipe = tmp_path / "p.toml"
    pipe.write_text('name = "p"\nruns = ["c"]\nreprot = true\n')
    res = _invoke(str(pipe), "--serial")
    assert res.exit_code == 1  # a bad input file
    assert str(pipe) in res.output and "reprot: unknown key" in res.output


def test_missing_dask_is_an_environment_failure(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    make_campaign(tmp_path, n_runs=1)
    monkeypatch.setitem(sys.modules, "distributed", None)
    res = _invoke(str(tmp_path), "--dask-local")
    assert res.exit_code == 1 and "pip install rubexp[dask]" in res.output


def test_failed_records_exit_1_with_table_and_no_progress_in_a_pipe(tmp_path: Path) -> None:
    # Opaque bytes are not HDF5: the real process_run reports every record as failed.
    make_campaign(tmp_path, n_runs=2, n_records=2)
    res = _invoke(str(tmp_path), "--serial")
    assert res.exit_code == 1
    lines = res.output.splitlines()
    assert lines[0].split() == ["run", "status", "records", "failed", "time_s", "reason"]
    assert "records/rec_000.h5:" in res.output and "HDF5" in res.output
    assert "2 runs: 2 processed, 0 skipped, 0 failed (4 records failed)" in res.output
    # the table is what a script reads: stdout holds it alone, from its first line (progress
    # goes to stderr, as plain lines in a pipe, never a carriage-return bar)
    assert res.stdout.splitlines()[0].split() == lines[0].split()
    assert "batch [" not in res.stdout and "\r" not in res.output
    again = _invoke(str(tmp_path), "--serial")
    assert "2 runs: 0 processed, 2 skipped" in again.output
    quiet = _invoke(str(tmp_path), "--serial", "--quiet", "--force")
    assert quiet.exit_code == 1 and quiet.output == ""

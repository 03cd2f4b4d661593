"""Bring your own data (issue 27), at the command line: every mistake at once, repeated
messages collapsed, init, show, settings files."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

import rubexp
from rubexp import io
from rubexp.cli import main


def _invoke(*args: str):
    return CliRunner().invoke(main, list(args))


@pytest.fixture
def run_dir(case1_run_dir: Path, tmp_path: Path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(case1_run_dir, out, ignore=shutil.ignore_patterns("results"))
    return out


def test_broken_rig_toml_lists_every_error_and_reads_no_record(run_dir: Path) -> None:
    rig = run_dir / "rig.toml"
    rig.write_text(rig.read_text().replace("natural_frequency_hz = 11.7",
                                           "natual_frequency_hz = 11.7")
                   .replace("teeth", "teeth_count").replace('"x_to_y"', '"clockwise"'))
    res = _invoke("process", str(run_dir))
    assert res.exit_code == 1, res.output
    errors = [ln for ln in res.output.splitlines() if ln.startswith("error: ")]
    assert len(errors) == 3, res.output
    assert all(str(rig) in ln for ln in errors)
    assert "did you mean 'natural_frequency_hz'?" in res.output
    assert "did you mean 'teeth'?" in res.output and "acquisition.spin" in res.output
    assert "Traceback" not in res.output and not (run_dir / "results").exists()


def test_the_same_failure_of_many_files_is_one_line(run_dir: Path) -> None:
    recs = sorted((run_dir / "records").glob("*.h5"))[:5]
    for p in recs:  # renamed columns in five CSV copies: the same mistake five times
        rec = io.read(p)
        csv = io.write(rec, p.with_name("bad_" + p.stem + ".csv"))
        csv.write_text(csv.read_text().replace("prox_x", "DX1", 1))
    res = _invoke("process", str(run_dir), "--only", "speed", "-j", "1")
    assert res.exit_code == 1
    failed = [ln for ln in res.output.splitlines() if ln.startswith("failed: ")]
    assert len(failed) == 1, res.output
    assert failed[0].startswith("failed: 5 files: channels/prox_x: missing column(s) prox_x")
    assert "and 2 more" in failed[0] and "DX1" in failed[0]


def test_init_then_process_lists_what_is_missing(tmp_path: Path) -> None:
    run = tmp_path / "new"
    res = _invoke("init", str(run))
    assert res.exit_code == 0, res.output
    assert (run / "rig.toml").is_file() and (run / "records" / "sidecar.toml").is_file()
    assert (run / "baseline").is_dir()
    res = _invoke("process", str(run))
    assert res.exit_code == 1
    assert sum(ln.startswith("error: ") for ln in res.output.splitlines()) == 12
    again = _invoke("init", str(run))
    assert again.exit_code == 1 and "--force" in again.output
    filled = _invoke("init", str(run), "--rig", "choi1994-case1", "--force")
    assert filled.exit_code == 0
    assert rubexp.load_rig(run) == rubexp.load_rig("choi1994-case1")


def test_show_prints_levels_and_draws(run_dir: Path, tmp_path: Path) -> None:
    rec = sorted((run_dir / "records").glob("*.h5"))[0]
    out = tmp_path / "look.png"
    res = _invoke("show", str(rec), "--channels", "prox_x,prox_y", "--out", str(out))
    assert res.exit_code == 0, res.output
    assert "prox_x" in res.output and "acc_x" not in res.output
    assert out.is_file() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = _invoke("show", str(rec), "--channels", "prox_z", "--no-figure")
    assert bad.exit_code == 2 and "prox_z" in bad.output


def test_process_settings_file_and_batch_set(run_dir: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("window_sz = 3\n")
    res = _invoke("process", str(run_dir), "--settings", str(bad))
    assert res.exit_code == 1 and "did you mean 'window_s'?" in res.output
    good = tmp_path / "good.toml"
    good.write_text("window_s = 0.5\n")
    res = _invoke("process", str(run_dir), "--settings", str(good), "--only", "speed",
                  "-j", "1", "-q")
    assert res.exit_code == 0, res.output
    assert rubexp.read_results(run_dir).provenance["settings"]["window_s"] == 0.5
    res = _invoke("batch", str(run_dir.parent), "--set", "window_sz=3", "--serial")
    assert res.exit_code == 2 and "window_sz" in res.output


def test_readme_names_resolve() -> None:
    assert "speed_hz" in rubexp.RESULT_COLUMNS
    assert "generalize" in _invoke("bench", "--help").output
    assert all(f in _invoke("report", "--help").output
               for f in ("forces", "bode", "polar", "--force"))


def test_batch_table_keeps_whole_warnings_and_names_no_dot() -> None:
    from rubexp.pipeline.batch_result import BatchResult, RunOutcome

    long = "a warning " * 30  # 300 characters, cut at 160 before
    run = "/c/day1"
    out = RunOutcome("day1", run, run + "/results", "processed", n_records=4,
                     warnings=((run, long.strip()),
                               *((f"{run}/records/r{i}.csv", f"{run}/records/r{i}.csv: "
                                  "speed from the orbit") for i in range(4))))
    text = BatchResult("/c", (out,), None, "serial", 1.0).table()
    assert long.strip() in text and "..." not in text
    assert "warning: .:" not in text and "warning: a warning" in text
    assert "warning: 4 files: speed from the orbit (r0.csv, r1.csv, r2.csv and 1 more in " \
           "records)" in text

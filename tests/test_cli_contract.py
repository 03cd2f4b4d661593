"""The command line's contract: exit codes, one-line messages naming what is wrong, progress,
the closing summary and the settings list (issue 9, "exit codes and messages the same on every
command" and "what the user sees")."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from rubexp.cli import main
from rubexp.pipeline.settings import ProcessSettings


@pytest.fixture
def run_dir(case1_run_dir: Path, tmp_path: Path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(case1_run_dir, out, ignore=shutil.ignore_patterns("results"))
    return out


def _invoke(*args: str):
    return CliRunner().invoke(main, list(args))


def test_settings_lists_every_setting_with_default_and_unit() -> None:
    res = _invoke("settings")
    assert res.exit_code == 0
    for f in dataclasses.fields(ProcessSettings):
        line = next(ln for ln in res.output.splitlines() if ln.startswith(f.name + " "))
        assert repr(f.default) in line
    assert "window_s" in res.output and " s " in res.output  # a unit column
    listed = _invoke("process", "anything", "--list-settings")
    assert listed.exit_code == 0 and listed.output == res.output
    assert "rubexp settings" in _invoke("process", "--help").output


@pytest.mark.parametrize(("args", "named"), [
    (["--set", "bogus=1"], "bogus"),
    (["--set", "window_s=-1"], "window_s"),
    (["--set", "nonsense"], "KEY=VALUE"),
    (["--only", "whril"], "--only"),
    (["--only", ""], "--only"),
])
def test_bad_process_options_are_usage_errors_naming_the_option(run_dir: Path, args: list[str],
                                                                named: str) -> None:
    res = _invoke("process", str(run_dir), *args)
    assert res.exit_code == 2, res.output
    assert named in res.output and "Traceback" not in res.output
    assert not (run_dir / "results").exists()


@pytest.mark.parametrize(("args", "named"), [
    (["--duration", "0"], "--duration"),
    (["--sample-rate", "-5"], "--sample-rate"),
    (["--settle", "-1"], "--settle"),
    (["--noise", "-1"], "--noise"),
])
def test_bad_simulate_values_name_the_option_as_typed(tmp_path: Path, args: list[str],
                                                     named: str) -> None:
    res = _invoke("simulate", "choi1994-case1", str(tmp_path / "x"), "--speeds", "5:5:1",
                  "--no-baseline", *args)
    assert res.exit_code == 2, res.output
    assert named in res.output
    assert "_s:" not in res.output and "_hz:" not in res.output  # no internal names
    assert not (tmp_path / "x").exists()


def test_a_bad_input_is_exit_1_with_one_line(run_dir: Path) -> None:
    (run_dir / "rig.toml").write_text("name = 'x'\n[rotor]\nmass_kg = -1\n")
    res = _invoke("process", str(run_dir))
    assert res.exit_code == 1
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    # one line per problem of the file (issue 27: every mistake at once), each naming it
    assert len(lines) > 1 and all(ln.startswith("error: ") and "rig.toml" in ln
                                  for ln in lines) and "Traceback" not in res.output
    assert "rotor.mass_kg: must be >= 0.0001" in lines[0] and "[stator]: missing" in res.output
    res = _invoke("simulate", str(run_dir / "rig.toml"), str(run_dir.parent / "sim"))
    assert res.exit_code == 1 and "rig.toml" in res.output


def test_no_traceback_ever(run_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import rubexp.pipeline.process as process

    def broken(*_a: object, **_k: object) -> None:
        raise TypeError("an unexpected bug")

    monkeypatch.setattr(process, "process_run", broken)
    res = _invoke("process", str(run_dir))
    assert res.exit_code == 1
    assert "internal error TypeError: an unexpected bug" in res.output
    assert "Traceback" not in res.output and len(res.output.strip().splitlines()) == 1

    def no_space(*_a: object, **_k: object) -> None:
        raise OSError(28, "No space left on device", str(run_dir / "results"))

    monkeypatch.setattr(process, "process_run", no_space)
    res = _invoke("process", str(run_dir))
    assert res.exit_code == 1
    assert res.output.strip() == f"error: {run_dir / 'results'}: No space left on device"


def test_summary_progress_and_verbose_table(run_dir: Path) -> None:
    from rubexp.pipeline.process import process_run

    seen: list[tuple[int, int, str]] = []
    res = process_run(run_dir, only="whirl", progress=lambda d, t, n: seen.append((d, t, n)))
    assert [d for d, _, _ in seen] == list(range(1, len(res.table) + 1))
    assert all(t == len(res.table) for _, t, _ in seen)
    out = _invoke("process", str(run_dir), "--force", "--no-report")
    assert out.exit_code == 0, out.output
    assert "regimes:" in out.output and "6 record(s)" in out.output
    assert "speed_hz" not in out.output  # the table only with -v
    verbose = _invoke("process", str(run_dir), "-v", "--no-report")
    assert verbose.exit_code == 0 and "speed_hz" in verbose.output
    assert len([ln for ln in verbose.output.splitlines() if ".h5" in ln]) == 6


def test_progress_bar_only_when_asked(capsys: pytest.CaptureFixture[str]) -> None:
    from rubexp.cli._common import Progress

    with Progress("records", enabled=True) as bar:
        for k in range(1, 4):
            bar(k, 3, f"r{k}.h5")
    err = capsys.readouterr().err
    assert "records" in err and "3/3" in err
    with Progress("records", enabled=False) as bar:
        bar(1, 3, "r1.h5")
    assert capsys.readouterr().err == ""


def test_progress_in_a_pipe_is_plain_throttled_lines_on_stderr(
        capsys: pytest.CaptureFixture[str]) -> None:
    """Not a terminal (pytest's capture): a plain line at most every interval_s seconds and
    none before the first has passed, on stderr only; stdout stays what a script reads."""
    from rubexp.cli._common import Progress

    now = [0.0]
    with Progress("records", clock=lambda: now[0]) as bar:
        assert bar.mode == "lines"
        for k, t in enumerate([1.0, 4.9, 5.0, 6.0, 9.9, 10.1, 30.0], start=1):
            now[0] = t
            bar(k, 7, f"r{k}.h5")
    out = capsys.readouterr()
    assert out.out == "" and "\r" not in out.err
    assert out.err.splitlines() == ["records [3/7] r3.h5 (5 s)", "records [6/7] r6.h5 (10 s)",
                                    "records [7/7] r7.h5 (30 s)"]

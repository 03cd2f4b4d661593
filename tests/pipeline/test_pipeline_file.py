"""Pipeline files: validated like rig.toml, paths relative to the file, run as a batch."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest
from test_batch_fakes import fake_process, make_campaign

from rubexp._validate import SettingsError
from rubexp.pipeline.executors import ExecutorSpec
from rubexp.pipeline.pipeline_file import load_pipeline, run_pipeline
from rubexp.pipeline.settings import ProcessSettings

REPO = Path(__file__).resolve().parents[2]


def _write(tmp_path: Path, body: str) -> Path:
    make_campaign(tmp_path / "camp", n_runs=3)
    path = tmp_path / "pipes" / "p.toml"
    path.parent.mkdir()
    path.write_text(body, encoding="utf-8")
    return path


GOOD = """
name = "t"
description = "a test"
runs = ["../camp/choi1994-case1", "../camp/choi1994-case2/run_001"]
only = ["speed", "whirl"]
report = false
[settings]
settle_s = 0.25
"""


def test_load_resolves_paths_and_validates_settings(tmp_path: Path) -> None:
    p = load_pipeline(_write(tmp_path, GOOD))
    assert p.name == "t" and p.description == "a test"
    assert p.runs == ((tmp_path / "camp/choi1994-case1").resolve(),
                      (tmp_path / "camp/choi1994-case2/run_001").resolve())
    assert p.only == ("speed", "whirl") and p.report is False and p.out_dir is None
    # settings are the full validated ProcessSettings, the given key changed
    assert p.settings == ProcessSettings(settle_s=0.25).to_dict()


@pytest.mark.parametrize(("edit", "field", "problem"), [
    (('name = "t"', 'name = "t"\nnmae = "typo"'), "nmae", "unknown key"),
    (("settle_s = 0.25", "settle = 0.25"), "settings.settle", "unknown key"),
    (("settle_s = 0.25", "settle_s = -1.0"), "settings.settle_s", "must be >= 0"),
    (("settle_s = 0.25", 'settle_s = "x"'), "settings.settle_s", "got str"),
    (('name = "t"\n', ""), "name", "missing key"),
    (('"../camp/choi1994-case1"', '"../camp/nope"'), "runs[0]", "no such folder"),
    (('only = ["speed", "whirl"]', 'only = ["sped"]'), "only", "invalid value"),
    (("report = false", 'report = "yes"'), "report", "got str"),
    (("report = false", '[report]\nformats = ["svg"]'), "report.formats", "invalid value"),
    (("report = false", '[report]\nfromats = ["pdf"]'), "report.fromats", "unknown key"),
    (('runs = ["../camp/choi1994-case1", "../camp/choi1994-case2/run_001"]', 'runs = []'),
     "runs", "empty list"),
])
def test_bad_files_name_file_and_key(tmp_path: Path, edit: tuple[str, str], field: str,
                                     problem: str) -> None:
    assert edit[0] in GOOD
    path = _write(tmp_path, GOOD.replace(edit[0], edit[1], 1))
    with pytest.raises(SettingsError) as info:
        load_pipeline(path)
    assert info.value.field == field and info.value.source == str(path)
    assert problem in str(info.value)


def test_not_toml_and_missing_file(tmp_path: Path) -> None:
    path = _write(tmp_path, "name = \n")
    with pytest.raises(SettingsError, match="not valid TOML"):
        load_pipeline(path)
    with pytest.raises(SettingsError, match="no such pipeline file"):
        load_pipeline(tmp_path / "missing.toml")


def test_run_pipeline_processes_its_runs_only(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD)
    res = run_pipeline(path, executor=ExecutorSpec(kind="serial"), process_fn=fake_process)
    # the case1 root holds run_000 and run_002; case2 contributes only run_001
    assert [o.run for o in res.outcomes] == ["choi1994-case1/run_000",
                                             "choi1994-case1/run_002",
                                             "choi1994-case2/run_001"]
    assert Path(res.campaign_csv) == (tmp_path / "camp" / "campaign.csv").resolve()
    again = run_pipeline(path, executor=ExecutorSpec(kind="serial"), process_fn=fake_process)
    assert len(again.skipped) == 3
    out = run_pipeline(path, executor=ExecutorSpec(kind="serial"), process_fn=fake_process,
                       out_dir=tmp_path / "elsewhere")
    assert len(out.processed) == 3
    assert len(pd.read_csv(tmp_path / "elsewhere" / "campaign.csv")) == 9


def test_report_table_asks_for_the_pdfs(tmp_path: Path) -> None:
    from rubexp.pipeline import pipeline_file

    plain = load_pipeline(_write(tmp_path, GOOD.replace("report = false", "report = true")))
    assert plain.report is True and plain.report_formats == ("png",)
    path = tmp_path / "pipes" / "p.toml"
    path.write_text(GOOD.replace("report = false", '[report]\nformats = ["pdf"]'),
                    encoding="utf-8")
    p = load_pipeline(path)
    assert p.report is True and p.report_formats == ("png", "pdf")
    assert p.settings == ProcessSettings(settle_s=0.25).to_dict()  # [settings] still read
    # what the batch is handed: the file's formats, True on the command line keeps them
    assert pipeline_file._report_arg(p, None) == ("png", "pdf")
    assert pipeline_file._report_arg(p, True) == ("png", "pdf")
    assert pipeline_file._report_arg(p, False) is False
    assert pipeline_file._report_arg(plain, None) == ("png",)


def test_cli_settings_override_is_validated(tmp_path: Path) -> None:
    path = _write(tmp_path, GOOD)
    with pytest.raises(SettingsError, match="settings.bogus"):
        run_pipeline(path, executor=ExecutorSpec(kind="serial"), settings={"bogus": 1})


@pytest.mark.parametrize("name", sorted(p.name for p in (REPO / "pipelines").glob("*.toml")))
def test_shipped_pipelines_are_valid(tmp_path: Path, name: str) -> None:
    # Lay the shipped file out against empty stand-ins for the folders it names, so that its
    # keys and settings are checked whether or not the sample data have been generated.
    import tomllib

    src = REPO / "pipelines" / name
    dst = tmp_path / "pipelines" / name
    dst.parent.mkdir()
    shutil.copy(src, dst)
    for r in tomllib.loads(src.read_text())["runs"]:
        (dst.parent / r).mkdir(parents=True, exist_ok=True)
    p = load_pipeline(dst)
    assert p.name == src.stem and len(p.runs) >= 1
    ProcessSettings.from_dict(p.settings)

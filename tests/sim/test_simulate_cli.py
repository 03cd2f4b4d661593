"""``rubexp simulate`` through click's CliRunner: small, fast runs and every refusal."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from rubexp.cli import main

io = pytest.importorskip("rubexp.io")
pytest.importorskip("rubexp.sim.dynamics")

FAST = ["--duration", "0.3", "--min-revs", "0", "--settle", "0.2", "--sample-rate", "4000",
        "-q"]


def run(*args: str) -> object:
    return CliRunner().invoke(main, ["simulate", *args], catch_exceptions=False)


def test_stepped_sweep_both_ways(tmp_path: Path) -> None:
    out = tmp_path / "run"
    res = run("choi1994-case1", str(out), "--speeds", "4:8:4", "--no-baseline",
              "--seed", "3", *FAST)
    assert res.exit_code == 0, res.output
    assert res.output.strip() == str(out)
    r = io.read_run(out)
    assert r.failures == () and len(r.baseline) == 0
    assert [(x.extra["sweep_direction"], x.nominal_speed_hz) for x in
            sorted(r.records, key=lambda x: x.source)] == [
        ("up", 4.0), ("up", 8.0), ("down", 8.0), ("down", 4.0)]
    assert all(x.n_samples == 1200 for x in r.records)  # 0.3 s at 4 kHz


def test_baseline_and_paper_triggers(tmp_path: Path) -> None:
    out = tmp_path / "run"
    res = run("choi1994-case2", str(out), "--speeds", "6:8:2", "--sweep", "up",
              "--paper-triggers", *FAST)
    assert res.exit_code == 0, res.output
    r = io.read_run(out)
    # case 2 is tapped at the first step >= 7 Hz, i.e. at 8 Hz
    taps = {x.nominal_speed_hz: x.truth().attrs["tapped"] for x in r.records}
    assert taps == {6.0: False, 8.0: True}
    # default baselines: 0.3-1.6 f_n of case 2 (16.6 Hz) up to 4 samples per gear tooth,
    # 4000 / (4 x 60) = 16.7 Hz at 4 kHz: all below f_n then
    speeds = [x.nominal_speed_hz for x in r.baseline]
    assert len(speeds) == 6 and max(speeds) < 16.6
    assert all(not x.stator_present for x in r.baseline)


def test_ramp_noise_zero(tmp_path: Path) -> None:
    out = tmp_path / "ramp"
    res = run("choi1994-case1", str(out), "--speeds", "3:6:1", "--ramp", "--sweep", "up",
              "--noise", "0", "--no-baseline", *FAST)
    assert res.exit_code == 0, res.output
    (rec,) = io.read_run(out).records
    assert rec.extra["sweep_direction"] == "ramp" and rec.nominal_speed_hz is None
    speed = rec.truth().arrays["speed_hz"]
    assert speed[0] == pytest.approx(3.0, abs=1e-3) and speed[-1] == pytest.approx(6.0, abs=0.02)
    settings = rec.truth().attrs["sensor_settings_json"]
    assert '"noise": 0.0' in settings


def test_mat_format(tmp_path: Path) -> None:
    out = tmp_path / "mat"
    res = run("choi1994-case1", str(out), "--speeds", "5:5:1", "--sweep", "up",
              "--format", "mat", "--no-baseline", *FAST)
    assert res.exit_code == 0, res.output
    (rec,) = io.read_run(out).records
    assert Path(rec.source).suffix == ".mat"
    assert np.isfinite(rec.si("prox_x")).all()


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [(["--speeds", "5:9"], 2, "START:STOP:STEP"),
     (["--speeds", "a:b:c"], 2, "must be numbers"),
     (["--speeds", "9:5:1"], 2, "below start"),
     (["--sweep", "sideways"], 2, "sideways"),
     (["--seed", "-1"], 2, "--seed"),
     (["--speeds", "18:20:1", "--sample-rate", "3000"], 2,
      "--sample-rate: 3000.0 Hz gives 2.50 samples per gear tooth")],
)
def test_bad_options(tmp_path: Path, args: list[str], code: int, message: str) -> None:
    res = CliRunner().invoke(main, ["simulate", "choi1994-case1", str(tmp_path / "x"),
                                    "--no-baseline", *args])
    assert res.exit_code == code, res.output
    assert message in res.output
    assert not (tmp_path / "x").exists()


def test_bad_rig_names_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "rig.toml"
    bad.write_text('name = "x"\n[rotor]\nmass_kg = -1\n')
    res = CliRunner().invoke(main, ["simulate", str(bad), str(tmp_path / "out")])
    assert res.exit_code == 1
    assert str(bad) in res.output and "rotor" in res.output
    assert "Traceback" not in res.output


def test_non_empty_out_dir_needs_overwrite(tmp_path: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    args = ["choi1994-case1", str(out), "--speeds", "5:5:1", "--sweep", "up",
            "--no-baseline", *FAST]
    res = CliRunner().invoke(main, ["simulate", *args])
    assert res.exit_code == 1 and "not empty" in res.output and "--overwrite" in res.output
    assert (out / "keep.txt").exists()
    res = run(*args, "--overwrite")
    assert res.exit_code == 0, res.output
    assert not (out / "keep.txt").exists()

"""Bring your own data (issue 27), processing: degrade instead of refusing, say when the
speed falls back, never replace outputs without a word."""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

import rubexp
from rubexp.pipeline.caps import FLAG_CAPS, mark_quality
from rubexp.pipeline.products.record import NO_GEAR
from rubexp.pipeline.products.stator import ONE_AXIS_FLOOR, one_axis_stator

ONLY = ["speed", "whirl", "runout", "regime"]


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("results"))
    return dst


def _drop(run: Path, channel: str, n: int | None = None) -> list[str]:
    names = []
    for p in sorted((run / "records").glob("*.h5"))[:n]:
        with h5py.File(p, "r+") as f:
            del f[f"channels/{channel}"]
        names.append(p.name)
    return names


def test_no_gear_channel_speed_from_the_orbit_with_a_warning(case1_run_dir: Path,
                                                             tmp_path: Path) -> None:
    run = _copy(case1_run_dir, tmp_path / "run")
    dropped = _drop(run, "gear", 2)
    res = rubexp.process_run(run, only=ONLY, jobs=1, report=False)
    assert res.ok, res.failures
    rows = res.table[res.table["record"].isin(dropped)]
    assert len(rows) and rows["gear_reason"].str.startswith(NO_GEAR).all()
    assert set(rows["speed_source"]) <= {"orbit_1x", "nominal"}
    # the orbit's 1X line, found where the estimator looks for it: within its tolerance of
    # the nominal set speed
    tol = rubexp.ProcessSettings().speed_nominal_tolerance
    assert np.allclose(rows["speed_hz"], rows["nominal_speed_hz"], rtol=tol)
    warn = [m for _, m in res.warnings if "not the gear" in m]
    assert len(warn) == 1 and "2 record(s)" in warn[0] and f"({NO_GEAR})" in warn[0]


def test_one_accelerometer_flagged_and_capped(case1_run_dir: Path, tmp_path: Path) -> None:
    run = _copy(case1_run_dir, tmp_path / "run")
    dropped = _drop(run, "acc_y")
    res = rubexp.process_run(run, only=ONLY, jobs=1, report=False)
    assert res.ok and res.n_failed == 0, res.failures
    t = res.table
    assert t["flag_one_accelerometer"].all() and not t["flag_dead_channel"].any()
    assert (t["confidence"] <= FLAG_CAPS["flag_one_accelerometer"][0]).all()
    assert len(dropped) == t["record"].nunique()
    assert any("one accelerometer" in m for _, m in res.warnings)
    from rubexp.report.summary import make_report

    page = Path(make_report(res, ["whirl"]).summary_html or "").read_text(encoding="utf-8")
    assert page.count('<tr class="low"') == len(t)  # every capped window marked


@pytest.mark.parametrize("missing", ["acc_x", "acc_y"])
def test_one_axis_stator_exact_for_circular_whirls(missing: str) -> None:
    """Each line whirling one way (here a forward 1X and a backward whirl, the stator at its
    own gain and phase on each): the rebuilt axis is the true one, but for the Tikhonov floor,
    which shrinks a line of the probe at ``r`` times the strongest by ``(ONE_AXIS_FLOOR /
    r)^2`` relative: 4e-6 for the weaker line here (r = 0.5), so 5e-6 of the largest value."""
    fs, n = 1000.0, 4000
    t = np.arange(n) / fs
    z_r = 1e-3 * np.exp(2j * np.pi * 10 * t) + 5e-4 * np.exp(-2j * np.pi * 23 * t)
    z_s = (0.4 * np.exp(0.7j) * 1e-3 * np.exp(2j * np.pi * 10 * t)
           + 1.3 * np.exp(-2.1j) * 5e-4 * np.exp(-2j * np.pi * 23 * t))
    a = -(2 * np.pi) ** 2 * z_s  # any linear filter common to both axes carries over
    ax, ay = one_axis_stator(None if missing == "acc_x" else a.real,
                             None if missing == "acc_y" else a.imag, z_r.real, z_r.imag)
    got = ax if missing == "acc_x" else ay
    want = a.real if missing == "acc_x" else a.imag
    bound = (ONE_AXIS_FLOOR / 0.5) ** 2
    assert bound < 5e-6
    np.testing.assert_allclose(got, want - want.mean(), rtol=0, atol=5e-6 * np.abs(want).max())


def test_only_over_a_fuller_set_says_what_it_replaced(case1_run_dir: Path,
                                                      tmp_path: Path) -> None:
    run = _copy(case1_run_dir, tmp_path / "run")
    full = rubexp.process_run(run, only=ONLY, jobs=1, report=False)
    assert not any("replaces results" in m for _, m in full.warnings)
    narrow = rubexp.process_run(run, only=["whirl"], force=True, jobs=1, report=False)
    said = [m for _, m in narrow.warnings if "replaces results" in m]
    assert len(said) == 1 and "regime" in said[0] and "runout" in said[0]
    assert said[0] in [m for _, m in rubexp.read_results(run).warnings]  # on disk too


def test_clipped_implausible_runout_names_the_clipping() -> None:
    from rubexp.io.quality import QualityFlag

    why = "relative runout 3.3 mm = 3.95 C, beyond the 3 C any rub allows: units or calibration"
    rows = [{"record": "r.h5", "window": 0, "implausible_runout": why,
             "flag_implausible_runout": True, "confidence": 0.9}]
    flag = QualityFlag("r.h5", "channels/prox_x", "clipped", "warning", "at full scale")
    mark_quality(rows, [flag], {})
    assert rows[0]["implausible_runout"].endswith("prox_x clipped (the motion exceeds the "
                                                  "sensors' range), not rub")
    assert "calibration" not in rows[0]["implausible_runout"]
    unclipped = [{"record": "r.h5", "window": 0, "implausible_runout": why, "confidence": 0.9}]
    mark_quality(unclipped, [], {})
    assert unclipped[0]["implausible_runout"] == why


def test_report_removes_the_figures_it_no_longer_lists(case1_run_dir: Path,
                                                       tmp_path: Path) -> None:
    from rubexp.report.summary import make_report

    run = _copy(case1_run_dir, tmp_path / "run")
    res = rubexp.process_run(run, only=ONLY, jobs=1, report=False)
    report = Path(res.out_dir) / "report"
    report.mkdir(parents=True, exist_ok=True)
    for ext in ("png", "pdf"):  # a cascade drawn from results since replaced
        (report / f"cascade.{ext}").write_bytes(b"stale")
    rep = make_report(res, ["whirl"])
    assert not (report / "cascade.png").exists() and not (report / "cascade.pdf").exists()
    assert (report / "whirl.png").is_file()
    assert any("cascade" in n and "removed" in n for n in rep.notes)

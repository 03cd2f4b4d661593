"""Runs too large for the machine are refused up front, naming the argument (issue 9).

The two commands of the issue: ``--speeds 3:3:1 --duration 1e6`` tried to allocate 74.5 GiB;
``--speeds 2:200000:0.001`` built a 3.4 GB list of speeds, silent for a minute. Both must now be
refused before anything is simulated or allocated: the tests forbid any integration and bound
the memory the refusal may take (tracemalloc, 20 MB: the old code took gigabytes), rather than
timing it (speed belongs in benchmarks; measured: 3 ms and 1 ms in process, 0.4 s for the
whole command with Python's start-up).
"""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import pytest
from click.testing import CliRunner

from rubexp._validate import SettingsError
from rubexp.rig import load_rig
from rubexp.sim import budget, sweeps
from rubexp.sim.budget import RunSize, check_run_budget, estimate_run
from rubexp.sim.plan import SpeedGrid, speed_range

CASE1 = load_rig("choi1994-case1")
#: what a refusal may allocate: a few records' plans and messages, nothing per sample
REFUSAL_MEMORY_BYTES = 20e6


@pytest.fixture
def no_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    """Any integration fails the test: a refusal comes before the first record."""
    import rubexp.sim.dynamics as dynamics

    def forbidden(*args: object, **kw: object) -> None:
        raise AssertionError("simulated before refusing")

    monkeypatch.setattr(dynamics, "simulate_motion", forbidden)


def _refusal(**kw: object) -> tuple[SettingsError, float]:
    tracemalloc.start()
    try:
        with pytest.raises(SettingsError) as info:
            sweeps.simulate_run("choi1994-case2", kw.pop("out"), **kw)  # type: ignore[arg-type]
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return info.value, peak


@pytest.mark.parametrize(("speeds", "extra", "field"), [
    ("3:3:1", ["--duration", "1e6"], "duration"),
    ("2:200000:0.001", [], "speeds")])
def test_issue_commands_refused_up_front(tmp_path: Path, no_simulation: None, speeds: str,
                                         extra: list[str], field: str) -> None:
    from rubexp.cli import main

    out = tmp_path / "x"
    res = CliRunner().invoke(main, ["simulate", "choi1994-case2", str(out), "--speeds", speeds,
                                    *extra], catch_exceptions=False)
    assert res.exit_code != 0
    assert field in res.output and "Traceback" not in res.output
    assert len(res.output) < 1000  # one message, nothing big printed before it
    assert not out.exists()


def test_long_records_refused_on_memory(tmp_path: Path, no_simulation: None) -> None:
    err, peak = _refusal(out=tmp_path / "x", speeds_hz=speed_range(3.0, 3.0, 1.0),
                         duration_s=1e6)
    assert err.field == "duration_s"
    assert "memory" in str(err) and "available" in str(err)
    assert peak < REFUSAL_MEMORY_BYTES
    assert not (tmp_path / "x").exists()


def test_huge_speed_grid_refused_without_building_it(tmp_path: Path,
                                                     no_simulation: None) -> None:
    err, peak = _refusal(out=tmp_path / "x", speeds_hz=speed_range(2.0, 200000.0, 0.001))
    assert err.field == "speeds_hz"
    assert "399996010 records" in str(err)  # 2 x 199998001 steps + 8 baselines
    assert peak < REFUSAL_MEMORY_BYTES


def test_speed_grid_is_lazy_and_a_sequence() -> None:
    tracemalloc.start()
    g = speed_range(2.0, 200000.0, 0.001)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 10_000
    assert isinstance(g, SpeedGrid) and len(g) == 199998001
    assert g[0] == 2.0 and g[-1] == 200000.0 and g[1] == 2.001
    assert g[1:4] == (2.001, 2.002, 2.003)
    assert speed_range(2.0, 3.0, 0.5) == (2.0, 2.5, 3.0) == speed_range(2.0, 3.0, 0.5)
    assert list(speed_range(2.0, 3.0, 0.5)) == [2.0, 2.5, 3.0]
    assert speed_range(2.0, 3.0, 0.5) != (2.0, 2.5)
    with pytest.raises(IndexError):
        speed_range(2.0, 3.0, 0.5)[3]


def _size(**kw: object) -> RunSize:
    base: dict[str, object] = dict(speeds_hz=(4.0, 8.0, 12.0), n_directions=2, ramp=False,
                                   baseline_speeds_hz=(6.0, 16.0), duration_s=2.0,
                                   min_revolutions=0.0, sample_rate_hz=5000.0,
                                   output_rate_hz=10000.0, format="h5",
                                   truth_detail="compact")
    base.update(kw)
    return RunSize(**base)  # type: ignore[arg-type]


DISK = (Path("/nowhere"), 1e15, None)


@pytest.mark.parametrize(("change", "field"), [
    (dict(duration_s=100.0), "duration_s"),             # 100 s records: 400 MB each
    (dict(speeds_hz=(0.05,), min_revolutions=9.0), "min_revolutions"),  # a 180 s record
    (dict(output_rate_hz=2e6), "output_rate_hz"),        # 2 MHz integrator output
])
def test_memory_refusal_names_the_argument(change: dict, field: str) -> None:
    # 100 MB available: the default-sized records (2 s at 10 kHz: 8 MB) fit
    check_run_budget(_size(), Path("."), memory_bytes=100e6, disk=DISK)
    with pytest.raises(SettingsError, match="of memory") as info:
        check_run_budget(_size(**change), Path("."), memory_bytes=100e6, disk=DISK)
    assert info.value.field == field


@pytest.mark.parametrize(("change", "field"), [
    (dict(duration_s=200.0), "duration_s"),
    (dict(sample_rate_hz=50000.0, output_rate_hz=50000.0), "sample_rate_hz"),
    (dict(speeds_hz=tuple(2.0 + 0.01 * k for k in range(2000))), "speeds_hz"),
])
def test_disk_refusal_names_the_argument(change: dict, field: str) -> None:
    # 10 MB free: the small run (8 records of 2 s at 5 kHz, 2.7 MB uncompressed) fits
    disk = (Path("/some/where"), 10e6, None)
    check_run_budget(_size(), Path("."), memory_bytes=1e12, disk=disk)
    with pytest.raises(SettingsError, match="free at /some/where") as info:
        check_run_budget(_size(**change), Path("."), memory_bytes=1e12, disk=disk)
    assert info.value.field == field


def test_too_many_files_for_the_free_inodes() -> None:
    with pytest.raises(SettingsError, match="free inodes") as info:
        check_run_budget(_size(), Path("."), memory_bytes=1e12,
                         disk=(Path("/x"), 1e15, 5.0))
    assert info.value.field == "speeds_hz"


def test_simulate_run_uses_the_machine_limits(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                              no_simulation: None) -> None:
    monkeypatch.setattr(budget, "available_memory_bytes", lambda: 1e6)
    with pytest.raises(SettingsError, match="1 MB available"):
        sweeps.simulate_run(CASE1, tmp_path / "a", speeds_hz=(5.0,), baseline=False)
    monkeypatch.setattr(budget, "available_memory_bytes", lambda: 1e12)
    monkeypatch.setattr(budget, "free_disk", lambda p: (tmp_path, 1e5, None))
    with pytest.raises(SettingsError, match="100 kB free"):
        sweeps.simulate_run(CASE1, tmp_path / "b", speeds_hz=(5.0,), baseline=False)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("fmt", "detail"), [("h5", "compact"), ("csv", "full"),
                                             ("mat", "compact")])
def test_output_estimate_bounds_what_is_written(tmp_path: Path, fmt: str, detail: str) -> None:
    # uncompressed samples plus 64 kB per file: above what is written, within 10x of it
    speeds, bl = (4.0, 8.0), (5.0,)
    out = sweeps.simulate_run(CASE1, tmp_path / "r", speeds_hz=speeds, duration_s=0.5,
                              min_revolutions=3.0, settle_s=0.2, baseline_speeds_hz=bl,
                              baseline_settle_s=0.2, format=fmt, truth_detail=detail,
                              sample_rate_hz=4000.0)
    written = sum(p.stat().st_size for p in out.rglob("*")
                  if p.is_file() and p.parent.name in ("records", "baseline"))
    est = estimate_run(_size(speeds_hz=speeds, baseline_speeds_hz=bl, duration_s=0.5,
                             min_revolutions=3.0, sample_rate_hz=4000.0, format=fmt,
                             truth_detail=detail))
    assert est.n_records == 5
    assert written <= est.output_bytes <= 10 * written


def test_record_rate_above_the_default_integrator_rate(tmp_path: Path) -> None:
    # 20 kHz records: the integrator's output follows (it refused after the first record's
    # integration before: "above the motion's 10000 Hz")
    out = sweeps.simulate_run(CASE1, tmp_path / "r", speeds_hz=(5.0,), sweep="up",
                              duration_s=0.3, min_revolutions=0, settle_s=0.2, baseline=False,
                              sample_rate_hz=20000.0)
    from rubexp.io import read_run

    (rec,) = read_run(out).records
    assert rec.sample_rate_hz == 20000.0 and rec.n_samples == 6000
    with pytest.raises(SettingsError, match="output_rate_hz"):
        sweeps.simulate_run(CASE1, tmp_path / "s", speeds_hz=(5.0,), sample_rate_hz=20000.0,
                            output_rate_hz=10000.0)

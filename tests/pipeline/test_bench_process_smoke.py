"""Smoke test of ``rubexp bench process``'s table builders on two records (no timings asserted)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from rubexp._validate import SettingsError
from rubexp.bench import process as bench

_SAMPLE = Path(__file__).resolve().parents[2] / "data_samples" / "choi1994-case1"


@pytest.fixture(scope="module")
def two_record_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The first two records of the case-1 sample (hard links) with its rig.toml."""
    if not (_SAMPLE / "records").is_dir():
        pytest.skip("data_samples/choi1994-case1 is missing")
    return bench.make_sweep_run(_SAMPLE, tmp_path_factory.mktemp("bench") / "run", 2)


def test_make_sweep_run_takes_the_first_records(two_record_run: Path) -> None:
    names = sorted(p.name for p in (two_record_run / "records").iterdir())
    want = sorted(p.name for p in (_SAMPLE / "records").iterdir())[:2]
    assert names == want
    assert (two_record_run / "rig.toml").read_bytes() == (_SAMPLE / "rig.toml").read_bytes()
    assert not (two_record_run / "baseline").exists()


def test_make_sweep_run_refuses_more_records_than_there_are(tmp_path: Path,
                                                            two_record_run: Path) -> None:
    with pytest.raises(SettingsError, match="only 2 records"):
        bench.make_sweep_run(two_record_run, tmp_path / "x", 3)


def test_throughput_rows_have_the_jobs_and_columns(tmp_path: Path, two_record_run: Path
                                                   ) -> None:
    rows = bench.throughput_rows(two_record_run, tmp_path, repeats=1, jobs=2, report=False)
    assert [r.job for r in rows] == [bench.BASELINE_JOB, bench.SERIAL_JOB, bench.FULL_JOB,
                                     bench.WHIRL_JOB, bench.AGAIN_JOB]
    assert [f.name for f in dataclasses.fields(bench.ThroughputRow)] == [
        "job", "wall_s", "ratio", "records_per_s", "note"]
    by = {r.job: r for r in rows}
    # ratios are relative to the floor row, records/s is the record count over wall time:
    # identities up to float rounding (1e-12 relative)
    assert by[bench.BASELINE_JOB].ratio == 1.0
    for r in rows:
        assert r.wall_s > 0
        assert r.ratio == pytest.approx(r.wall_s / by[bench.BASELINE_JOB].wall_s, rel=1e-12)
        assert r.records_per_s == pytest.approx(2 / r.wall_s, rel=1e-12)
    assert by[bench.FULL_JOB].note == "processed"
    assert by[bench.AGAIN_JOB].note == "skipped"  # the second run reuses the first
    text = bench.format_throughput(rows, 2, "two records", repeats=1, jobs=2)
    assert "Target (c) <= 5x the floor" in text and "Speed-up (b) / (c) with 2 jobs" in text
    assert all(r.job in text for r in rows)
    assert "Machine ceiling" not in text
    speedup = by[bench.SERIAL_JOB].wall_s / by[bench.FULL_JOB].wall_s
    with_ceiling = bench.format_throughput(rows, 2, "two records", repeats=1, jobs=2,
                                           ceiling=1.6)
    assert (f"1.60x on 2 workers; (b) / (c) is {100 * speedup / 1.6:.0f} % of it"
            in with_ceiling)


def test_the_machine_ceiling_is_a_ratio_of_the_same_work() -> None:
    from rubexp.bench._ceiling import parallel_ceiling, reference_task
    from rubexp.bench.batch import format_unequal

    assert reference_task(3) == reference_task(3)  # a fixed amount of the same work
    assert parallel_ceiling(1) == 1.0  # one worker: nothing to compare
    # two workers: a ratio of two wall times of the same tasks, finite and positive (its
    # size depends on the machine's load and is what the benchmark reports, not tested)
    c = parallel_ceiling(2, tasks_per_worker=1, repeats=1)
    assert 0 < c < float("inf")
    text = format_unequal([("local pool", 3.8, 2.0)], "74 + 8 records", ceiling=1.75)
    assert "1.90x  (target 1.7x: MET)" in text
    assert "machine ceiling (reference task)" in text and "1.75x" in text


def test_the_profile_adds_up_to_the_wall_time(tmp_path: Path, two_record_run: Path) -> None:
    from rubexp.bench._profile import format_profile, profile_run
    from rubexp.pipeline import graph

    before = dict(graph.PRODUCTS)
    wall, rows = profile_run(two_record_run, tmp_path / "out")
    assert graph.PRODUCTS == before  # the timers are gone again
    # self times partition the wall time: they add up to it (to rounding) and none is < 0
    assert sum(r.self_s for r in rows) == pytest.approx(wall, rel=1e-9)
    assert all(r.self_s >= 0 for r in rows[:-1])
    names = {r.what for r in rows}
    assert {"product gear", "product stator_parts", "read channels from HDF5",
            "results.h5 (windows)"} <= names
    assert next(r for r in rows if r.what == "product gear").calls == 2  # once per record
    assert "where the time goes" in format_profile(wall, rows, "t")


def test_tail_run_keeps_the_last_samples_and_truth(tmp_path: Path, two_record_run: Path
                                                   ) -> None:
    from rubexp.io import read_run

    src = {Path(r.source).name: r for r in read_run(two_record_run).records}
    out = bench.tail_run(two_record_run, tmp_path / "tail", 0.5)
    cut = read_run(out).records
    assert len(cut) == len(src)
    for rec in cut:
        orig = src[Path(rec.source).name]
        n = int(round(0.5 * orig.sample_rate_hz))
        assert rec.n_samples == n
        for name in orig.channels:
            np.testing.assert_array_equal(rec.si(name), orig.si(name)[-n:])
        np.testing.assert_array_equal(rec.truth().arrays["whirl_hz"],
                                      orig.truth().arrays["whirl_hz"][-n:])
        assert rec.nominal_speed_hz == orig.nominal_speed_hz


def test_tail_run_refuses_a_length_beyond_the_record(tmp_path: Path, two_record_run: Path
                                                     ) -> None:
    with pytest.raises(SettingsError, match="cannot keep"):
        bench.tail_run(two_record_run, tmp_path / "tail", 100.0)


def test_the_bytecode_share_tells_compiled_modules_from_stale_ones(tmp_path: Path) -> None:
    # Table 1b says whether rubexp ran from compiled bytecode (an installed package) or
    # compiled every module in every process (a source tree without .pyc files)
    import py_compile

    from rubexp.bench import _commands

    pkg = tmp_path / "fake_pkg"
    pkg.mkdir()
    for name in ("__init__", "a", "b", "c", "d"):
        (pkg / f"{name}.py").write_text(f"X = {name!r}\n")
    assert _commands.bytecode_share(pkg) == 0.0  # nothing compiled
    for name in ("__init__", "a", "b", "c"):
        py_compile.compile(str(pkg / f"{name}.py"), doraise=True)
    assert _commands.bytecode_share(pkg) == pytest.approx(4 / 5)
    (pkg / "a.py").write_text("X = 'changed, longer'\n")  # its .pyc no longer current
    assert _commands.bytecode_share(pkg) == pytest.approx(3 / 5)
    py_compile.compile(str(pkg / "d.py"), doraise=True,
                       invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
    assert _commands.bytecode_share(pkg) == pytest.approx(4 / 5)  # a hash-based .pyc counts
    assert "bytecode: " in _commands.machine_line((0.0, 0.0, 0.0))

"""read_run: lazy, sorted by nominal speed, bad files collected in failures, others ignored."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest
from io_samples import OPEN_FAILURES, counts_record, float_record, nan_burst_h5

from rubexp import io
from rubexp._validate import RecordError, RigError


def test_run_sorted_lazy_and_failures_collected(run_dir: Path) -> None:
    rec_dir, base_dir = run_dir / "records", run_dir / "baseline"
    io.write(counts_record(nominal_speed_hz=14.0), rec_dir / "c.h5")
    io.write(float_record(nominal_speed_hz=6.0), rec_dir / "b.csv")  # + b.toml, not a record
    io.write(float_record(nominal_speed_hz=None), rec_dir / "a.mat")  # no speed: last
    io.write(counts_record(nominal_speed_hz=9.0), rec_dir / "d.mat", format="mat73")
    nan_path, _ = nan_burst_h5(rec_dir)  # opens: its samples are the pipeline's problem
    expected_failures = {}
    for build in OPEN_FAILURES.values():
        path, field = build(rec_dir)
        expected_failures[path] = field
    (rec_dir / "README.md").write_text("notes\n")  # unknown files are ignored
    (rec_dir / "plot.png").write_bytes(b"\x89PNG\r\n\x1a\n....")
    (rec_dir / ".hidden.h5").write_bytes(b"")
    (rec_dir / "sub").mkdir()
    (rec_dir / "lonely.toml").write_text("sample_rate_hz = 1.0\n")  # a sidecar without data
    expected_failures[rec_dir / "lonely.toml"] = "file"
    io.write(counts_record(stator_present=False, nominal_speed_hz=16.0, truth=False),
             base_dir / "b16.h5")
    io.write(counts_record(stator_present=False, nominal_speed_hz=6.0, truth=False),
             base_dir / "b06.csv")
    (base_dir / "broken.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + b"\x00" * 100)
    expected_failures[base_dir / "broken.h5"] = "file"

    run = io.read_run(run_dir)
    assert run.rig.name == "choi1994-case1"
    names = [Path(r.source).name for r in run.records]
    assert names == ["b.csv", "d.mat", "nan_burst.h5", "c.h5", "a.mat"]  # 6, 9, 11, 14, None
    assert [Path(r.source).name for r in run.baseline] == ["b06.csv", "b16.h5"]
    assert all(not r.stator_present for r in run.baseline)
    got = {p: e for p, e in run.failures}
    assert set(got) == set(expected_failures)
    for path, exc in got.items():
        assert isinstance(exc, RecordError)
        assert exc.source == str(path)
        assert exc.field == expected_failures[path] or (
            exc.field or "").startswith("channels/"), (path, exc)
    # the good records still process: every sample reads, except the NaN burst's acc_x
    for rec in run.records:
        flags = io.validate(rec)
        if rec.source == str(nan_path):
            assert [f.field for f in flags] == ["channels/acc_x"]
        else:
            assert all(f.severity != "error" for f in flags)
    # a run travels to worker processes
    again = pickle.loads(pickle.dumps(run))
    np.testing.assert_array_equal(again.records[0].raw("gear"), run.records[0].raw("gear"))


def test_run_directory_errors(tmp_path: Path, run_dir: Path) -> None:
    with pytest.raises(RecordError, match="no such run directory") as info:
        io.read_run(tmp_path / "nope")
    assert info.value.source == str(tmp_path / "nope")
    (run_dir / "records").rmdir()
    with pytest.raises(RecordError, match="records/") as info:
        io.read_run(run_dir)
    assert info.value.source == str(run_dir)
    (run_dir / "records").mkdir()
    (run_dir / "rig.toml").unlink()
    with pytest.raises(RigError) as rinfo:
        io.read_run(run_dir)
    assert str(run_dir / "rig.toml") in str(rinfo.value)


def test_empty_run_without_baseline(run_dir: Path) -> None:
    (run_dir / "baseline").rmdir()
    run = io.read_run(run_dir)
    assert run.records == () and run.baseline == () and run.failures == ()


# --- symbolic links --------------------------------------------------------------------------
def test_symlinked_records_inside_and_outside_the_run(tmp_path: Path, run_dir: Path) -> None:
    """A link to an existing record (here outside the run) reads normally, by its own name."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    target = io.write(counts_record(nominal_speed_hz=7.0), elsewhere / "far.h5")
    io.write(float_record(nominal_speed_hz=8.0), elsewhere / "far.csv")
    (run_dir / "records" / "linked.h5").symlink_to(target)
    (run_dir / "records" / "linked.csv").symlink_to(elsewhere / "far.csv")
    (run_dir / "records" / "linked.toml").symlink_to(elsewhere / "far.toml")
    run = io.read_run(run_dir)
    assert run.failures == ()
    assert [Path(r.source).name for r in run.records] == ["linked.h5", "linked.csv"]
    np.testing.assert_array_equal(run.records[0].raw("gear"), io.read(target).raw("gear"))


def test_broken_symlink_is_a_named_failure(tmp_path: Path, run_dir: Path) -> None:
    rec_dir = run_dir / "records"
    io.write(counts_record(nominal_speed_hz=7.0), rec_dir / "good.h5")
    (rec_dir / "gone.h5").symlink_to(tmp_path / "deleted.h5")
    (rec_dir / "gone.csv").symlink_to(tmp_path / "deleted.csv")
    (rec_dir / "loop.mat").symlink_to(rec_dir / "loop.mat")
    (rec_dir / "notes.txt").symlink_to(tmp_path / "deleted.txt")  # not a record: ignored
    run = io.read_run(run_dir)
    assert [Path(r.source).name for r in run.records] == ["good.h5"]
    got = {p.name: e for p, e in run.failures}
    assert set(got) == {"gone.h5", "gone.csv", "loop.mat"}
    for name, exc in got.items():
        assert exc.source == str(rec_dir / name) and exc.field == "file"
        assert "broken symbolic link" in str(exc)
    assert "deleted.h5" in str(got["gone.h5"])


# --- the module lives in rubexp.io (no io <-> run import loop) -------------------------------
def test_run_names_resolve_to_one_module() -> None:
    import rubexp
    import rubexp.io.run as run_mod

    assert rubexp.Run is io.Run is run_mod.Run
    assert rubexp.read_run is io.read_run is run_mod.read_run
    assert io.record_files is run_mod.record_files
    # names load on first use (so that the preflight imports no signal stack), each from the
    # one module that defines it
    for name in io.__all__:
        assert getattr(io, name).__module__.startswith("rubexp.io."), name
    assert not (Path(rubexp.__file__).parent / "run.py").exists()


def test_io_run_imports_alone() -> None:
    """A fresh interpreter imports rubexp.io.run first without a cycle."""
    import subprocess
    import sys

    code = "import rubexp.io.run as m, rubexp.io as io; assert m.Run is io.Run; print('ok')"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "ok"

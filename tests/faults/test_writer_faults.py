"""Writer faults (no space, read-only, permission) at seeded random points of a results write.

Each fault is injected into a run whose folder holds an earlier set (made with other
settings), while processing with the default settings writes a new one. Whatever the point,
the run fails with one line naming the file and the cause, the earlier set is left byte for
byte, nothing half written is left behind, and once the fault is gone a rerun gives the
clean run's files byte for byte (see ``conftest.IDENTICAL``).

Two tests reproduce the crash of the issue in a child process: a write limit
(``RLIMIT_FSIZE``, any user) and, where this runs as root, a real 2 MB tmpfs. On the code
before this suite both ended in a segmentation fault (HDF5 saw the failed write: h5py dropped
the error in a dataset's ``__dealloc__`` and ``File.close()`` then crashed).
"""

from __future__ import annotations

import contextlib
import errno
import os
import resource
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import h5py
import numpy as np
import pytest
from faults_common import (
    child_env,
    copy_run,
    leftovers,
    rubexp_cmd,
    set_bytes,
)

import rubexp.atomic as atomic
import rubexp.atomic.guarded as guarded
from rubexp.pipeline.process import process_run
from rubexp.results import check_results, read_json

SEED = 13


def _old_set(other_set: Path, dst: Path) -> tuple[Path, dict[str, bytes]]:
    """A copy of the run with its earlier set; returns the run and that set's bytes."""
    shutil.copytree(other_set, dst)
    out = dst / "results"
    files = ("results.csv", "results.h5", "run.json", "provenance.json")
    return dst, {n: (out / n).read_bytes() for n in files}


@contextlib.contextmanager
def _fault(monkeypatch: pytest.MonkeyPatch, kind: str, at: int | None, code: int,
           counted: list[str]) -> Iterator[None]:
    """Fail the ``at``-th call (1-based; None: count only) of one kind of I/O with ``code``.

    ``write``: every low-level write of the results writer (results.h5 through its guard,
    the text files); ``replace``: every rename of the results set (the cache's own renames
    are left alone: a cache that cannot be written is only a warning); ``mkdir``: the
    staging folder.
    """
    real_write, real_replace, real_mkdir = guarded._write_all, os.replace, os.mkdir

    def hit(what: str) -> bool:
        counted.append(what)
        return at is not None and len(counted) == at

    def write_all(fd: int, data: memoryview, offset: int) -> None:
        if hit("write"):
            raise OSError(code, os.strerror(code))
        real_write(fd, data, offset)

    def replace(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        if "cache" not in Path(dst).parts and hit("replace"):
            raise OSError(code, os.strerror(code), str(src), None, str(dst))
        real_replace(src, dst)

    def mkdir(path: str | os.PathLike[str], mode: int = 0o777, *a: object, **k: object
              ) -> None:
        if ".staging-" in Path(path).name and hit("mkdir"):
            raise OSError(code, os.strerror(code), str(path))
        real_mkdir(path, mode, *a, **k)  # type: ignore[arg-type]

    with monkeypatch.context() as m:
        if kind == "write":
            m.setattr(guarded, "_write_all", write_all)
        elif kind == "replace":
            m.setattr(os, "replace", replace)
        else:
            m.setattr(os, "mkdir", mkdir)
        yield


def _count(monkeypatch: pytest.MonkeyPatch, run: Path, kind: str) -> int:
    counted: list[str] = []
    with _fault(monkeypatch, kind, None, errno.ENOSPC, counted):
        res = process_run(run, force=True)
    assert res.status == "processed", res.message
    return len(counted)


def _cases(monkeypatch: pytest.MonkeyPatch, tiny_run: Path, tmp_path: Path
           ) -> list[tuple[str, int, int]]:
    """(kind, call number, errno): seeded random points, and the first and last of each."""
    probe = copy_run(tiny_run, tmp_path / "probe")
    rng = np.random.default_rng(SEED)
    cases: list[tuple[str, int, int]] = []
    for kind, codes, n_random in (("write", (errno.ENOSPC, errno.EROFS), 4),
                                  ("replace", (errno.EROFS, errno.EACCES), 1),
                                  ("mkdir", (errno.EACCES,), 0)):
        n = _count(monkeypatch, probe, kind)
        assert n >= 1, kind
        points = sorted({1, n, *(int(k) for k in rng.integers(1, n + 1, n_random))})
        cases += [(kind, k, codes[i % len(codes)]) for i, k in enumerate(points)]
    return cases


def test_writer_faults_at_random_points_leave_the_earlier_set(
        tiny_run: Path, other_set: Path, clean_set: dict[str, bytes], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    cases = _cases(monkeypatch, tiny_run, tmp_path)
    assert len(cases) >= 8, cases
    for i, (kind, at, code) in enumerate(cases):
        run, before = _old_set(other_set, tmp_path / f"case{i}")
        out = run / "results"
        with _fault(monkeypatch, kind, at, code, []):
            res = process_run(run)
        what = f"{kind} #{at} {errno.errorcode[code]}"
        assert res.status == "failed", (what, res.message)
        # one line: the results folder or a file in it (not the staging folder), the cause
        assert "\n" not in res.message and str(out) in res.message, (what, res.message)
        assert ".staging-" not in res.message, (what, res.message)
        assert os.strerror(code) in res.message, (what, res.message)
        assert "earlier results are untouched" in res.message
        # the earlier set, byte for byte, whole; nothing half written left
        assert {n: (out / n).read_bytes() for n in before} == before, what
        assert check_results(out) is None, what
        assert (read_json(out / "provenance.json") or {})["settings"]["clearance_tolerance"] == 0.05
        assert not leftovers(out), (what, leftovers(out))
        # the fault gone: the rerun is the clean run
        again = process_run(run)
        assert again.status == "processed" and again.ok, (what, again.message)
        assert set_bytes(out) == clean_set, what
        assert not leftovers(out), what


def test_guarded_file_keeps_write_errors_from_hdf5(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """HDF5 never sees a failed write: the file can be closed, the error comes from check()."""
    real = guarded._write_all
    calls = {"n": 0}

    def fails_after_10(fd: int, data: memoryview, offset: int) -> None:
        calls["n"] += 1
        if calls["n"] > 10:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd, data, offset)

    monkeypatch.setattr(guarded, "_write_all", fails_after_10)
    guard = atomic.GuardedFile(tmp_path / "x.h5")
    rng = np.random.default_rng(0)
    with h5py.File(guard, "w") as f:  # would print ignored errors, then crash on close
        for i in range(40):
            f.create_dataset(f"d{i}", data=rng.standard_normal(5000).astype(np.float32),
                             compression="gzip", shuffle=True)
        # HDF5 reads back what it wrote, also what could not reach the disk
        np.testing.assert_array_equal(f["d39"][:5].shape, (5,))
    assert calls["n"] > 10
    with pytest.raises(OSError) as info:
        guard.check()
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(tmp_path / "x.h5")
    guard.close()


def test_a_signal_inside_hdf5_io_is_raised_after_it(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """A Ctrl-C landing in a callback HDF5 is waiting for is kept and raised by check(); on
    the old code it was a failed write for HDF5 (an 'internal error' or a crash)."""
    real = guarded._write_all
    seen: dict[str, object] = {}

    def interrupted_once(fd: int, data: memoryview, offset: int) -> None:
        if "exc" not in seen:
            # what a signal handler does when it lands here (the CLI's and the workers')
            seen["deferred"] = atomic.defer_interrupt(sys._getframe(),
                                                             KeyboardInterrupt())
            seen["exc"] = KeyboardInterrupt()
            raise seen["exc"]  # as Python's default handler would
        real(fd, data, offset)

    monkeypatch.setattr(guarded, "_write_all", interrupted_once)
    guard = atomic.GuardedFile(tmp_path / "x.h5")
    f = h5py.File(guard, "w")
    f.create_dataset("d", data=np.arange(10000.0))
    f.close()  # no error reached HDF5
    assert seen["deferred"] is True
    with pytest.raises(KeyboardInterrupt):
        guard.check()
    with pytest.raises(KeyboardInterrupt):  # the deferred one
        guard.check()
    guard.close()
    assert atomic.defer_interrupt(sys._getframe(), KeyboardInterrupt()) is False


def _limited(limit_bytes: int) -> None:
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))


def test_a_file_size_limit_is_one_line_not_a_crash(other_set: Path,
                                                   clean_set: dict[str, bytes],
                                                   tmp_path: Path) -> None:
    """A write that fails in results.h5 (here: over the process's file size limit, EFBIG;
    results.h5 of this run is about 300 kB, its cache entries and text files under 110 kB):
    the old code crashed (SIGSEGV) and left a staging folder."""
    run, before = _old_set(other_set, tmp_path / "run")
    out = run / "results"
    assert len(clean_set["results.h5"]) > 200_000  # the limit below bites there
    proc = subprocess.run(rubexp_cmd("process", str(run), "--no-report", "-q"),
                          env=child_env(), capture_output=True, text=True, timeout=120,
                          preexec_fn=lambda: _limited(150_000))
    assert proc.returncode == 1, (proc.returncode, proc.stderr[-2000:])
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert lines[0] == (f"error: {out / 'results.h5'}: File too large: results not written "
                        "(the earlier results are untouched)")
    assert {n: (out / n).read_bytes() for n in before} == before
    assert not leftovers(out)
    assert process_run(run).status == "processed"
    assert set_bytes(out) == clean_set


def test_a_full_disk_is_one_line_not_a_crash(small_tmpfs: Path, other_set: Path,
                                             clean_set: dict[str, bytes]) -> None:
    """A real ENOSPC on a nearly full file system: exit 1, one line, the earlier set kept;
    once space is freed the rerun is the clean run (never "up to date" on a mixed set)."""
    run, before = _old_set(other_set, small_tmpfs / "run")
    out = run / "results"
    shutil.rmtree(out / "cache")  # room for the records and the earlier set only
    free = shutil.disk_usage(small_tmpfs).free
    filler = small_tmpfs / "filler"
    filler.write_bytes(b"\0" * max(0, free - 120_000))  # ~120 kB left: results.h5 needs 300
    proc = subprocess.run(rubexp_cmd("process", str(run), "--no-report", "-q"),
                          env=child_env(), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, (proc.returncode, proc.stderr[-2000:])
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0], proc.stderr[-2000:]
    assert str(out) in lines[0] and "earlier results are untouched" in lines[0]
    assert {n: (out / n).read_bytes() for n in before} == before
    assert not leftovers(out)
    filler.unlink()
    again = process_run(run)
    assert again.status == "processed" and again.ok, again.message
    assert set_bytes(out) == clean_set


def test_the_cache_yields_the_space_the_results_need(tiny_run: Path, tmp_path: Path,
                                                     clean_set: dict[str, bytes],
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """With little space left (told by free_bytes, patched: 1 MB), the per-record cache is
    not written (it only saves time) so that the results set fits; the run says so. With the
    issue's 8-10 MB free, the cache of the bundled sample (8.4 MB) used to take the space the
    results needed."""
    import rubexp.pipeline.assemble as assemble

    run = copy_run(tiny_run, tmp_path / "run")
    monkeypatch.setattr(assemble, "free_bytes", lambda _p: 1_000_000)
    res = process_run(run)
    assert res.status == "processed" and not res.failures
    warned = [m for s, m in res.warnings if s == str(run / "results" / "cache")]
    assert len(warned) == 1 and "kept for the results set" in warned[0], res.warnings
    assert not list((run / "results" / "cache").glob("*.npz"))
    assert set_bytes(run / "results") == clean_set
    monkeypatch.undo()  # space again: the cache is written
    again = process_run(run, force=True)
    assert not [m for s, m in again.warnings if s == str(run / "results" / "cache")]
    assert len(list((run / "results" / "cache").glob("*.npz"))) == 6


def test_a_record_written_on_a_full_disk_is_an_error_and_no_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, clean_record) -> None:  # noqa: ANN001
    """The HDF5 record writer (simulate, convert) goes through the same guard: no space is an
    OSError naming the temporary file, and neither the record nor a temporary is left."""
    from rubexp.io import hdf5

    real = guarded._write_all
    calls = {"n": 0}

    def fails_after_3(fd: int, data: memoryview, offset: int) -> None:
        calls["n"] += 1
        if calls["n"] > 3:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd, data, offset)

    monkeypatch.setattr(guarded, "_write_all", fails_after_3)
    target = tmp_path / "rec.h5"
    with pytest.raises(OSError) as info:
        hdf5.write(clean_record, target)
    assert info.value.errno == errno.ENOSPC
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setattr(guarded, "_write_all", real)
    hdf5.write(clean_record, target)  # with space again: written, and reads back
    from rubexp.io import read

    assert read(target).n_samples == clean_record.n_samples

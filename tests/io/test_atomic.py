"""rubexp.atomic: one public atomic-write helper, synced to disk before the rename."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from io_samples import counts_record

import rubexp.atomic as atomic
from rubexp import io


def _spy(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, str]]:
    calls: list[tuple[str, str]] = []
    real_fsync, real_replace = atomic._fsync_file, os.replace

    def fsync(path: Path) -> None:
        calls.append(("fsync", Path(path).name))
        real_fsync(path)

    def replace(src: str | Path, dst: str | Path) -> None:
        calls.append(("replace", Path(dst).name))
        real_replace(src, dst)

    monkeypatch.setattr(atomic, "_fsync_file", fsync)
    monkeypatch.setattr(atomic.os, "replace", replace)
    return calls


def test_write_text_and_bytes_sync_before_rename(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    calls = _spy(monkeypatch)
    p = atomic.atomic_write_text(tmp_path / "sub" / "a.txt", "héllo\n")
    assert p.read_text(encoding="utf-8") == "héllo\n"
    assert atomic.atomic_write_bytes(tmp_path / "b.bin", b"\x00\x01") == tmp_path / "b.bin"
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"
    # the temporary file is synced, then renamed onto the target
    assert [c[0] for c in calls] == ["fsync", "replace", "fsync", "replace"]
    assert calls[0][1].startswith(".a.txt.") and calls[0][1].endswith(atomic.TMP_SUFFIX)
    assert calls[1] == ("replace", "a.txt")
    assert sorted(q.name for q in tmp_path.rglob("*")) == ["a.txt", "b.bin", "sub"]


def test_failed_write_keeps_old_content_and_no_tmp(tmp_path: Path) -> None:
    p = atomic.atomic_write_text(tmp_path / "a.txt", "old")
    with pytest.raises(RuntimeError), atomic.atomic_path(p) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed")
    assert p.read_text() == "old"
    assert [q.name for q in tmp_path.iterdir()] == ["a.txt"]


def test_io_writers_use_the_public_helper(tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """Every layout's writer goes through rubexp.atomic (synced), the one public helper."""
    import rubexp.io._common as common

    assert not hasattr(common, "atomic_path")
    calls = _spy(monkeypatch)
    rec = counts_record(n=300)
    for name, fmt in (("r.h5", None), ("r.csv", None), ("r.mat", None), ("s.mat", "mat73"),
                      ("r.tdms", None)):
        io.write(rec, tmp_path / name, format=fmt)
    replaced = [c[1] for c in calls if c[0] == "replace"]
    synced = [c for c in calls if c[0] == "fsync"]
    assert set(replaced) >= {"r.h5", "r.csv", "r.toml", "r.truth.csv", "r.mat", "s.mat",
                             "r.tdms"}
    assert len(synced) == len(replaced)

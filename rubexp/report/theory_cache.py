"""Figures that depend on the rig alone, drawn once per rig and reused by every report.

The theory page depends only on the rig the theory is evaluated for (its parameters and the
eccentricity used), the resolution and the rubexp version: its figure key
(:func:`rubexp.report.summary.figure_key`). Drawn once, its PNG (and its PDF, when the report
asked for one) is kept under that key in a cache folder shared by every run and every batch
on the machine, and copied into a report instead of being drawn again. An entry is used only
when each file asked for still has the size and hash recorded beside it, so a damaged entry
is drawn again, never trusted.

The folder is ``$RUBEXP_CACHE_DIR`` (``off`` turns the cache off), else
``$XDG_CACHE_HOME/rubexp``, else ``~/.cache/rubexp``; a folder that cannot be written is no
error (the figure is then drawn each time).
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Sequence
from pathlib import Path

from rubexp.atomic import atomic_path, file_digest, read_json, write_json

__all__ = ["cache_dir", "fetch", "store"]

_FORMATS = ("png", "pdf")


def cache_dir() -> Path | None:
    """The shared figure cache folder (None when turned off)."""
    env = os.environ.get("RUBEXP_CACHE_DIR")
    if env is not None:
        return None if env.strip().lower() in ("", "off", "0", "none") else Path(env) / "figures"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "rubexp" / "figures"


def _entry(key: str) -> tuple[Path, dict[str, Path]] | None:
    root = cache_dir()
    if root is None:
        return None
    return root / f"{key}.json", {ext: root / f"{key}.{ext}" for ext in _FORMATS}


def fetch(key: str, out_dir: Path, name: str, formats: Sequence[str] = _FORMATS
          ) -> tuple[str, ...] | None:
    """Copy the cached figure ``key`` to ``out_dir/name.<ext>`` for each of ``formats``
    (atomically) and return the notes its drawing gave; None when there is no sound entry
    in each of them."""
    entry = _entry(key)
    if entry is None:
        return None
    meta_path, files = entry
    meta = read_json(meta_path)
    if not isinstance(meta, dict):
        return None
    for ext in formats:
        p = files[ext]
        if meta.get(ext) is None or not p.is_file() or file_digest(p) != meta.get(ext):
            return None
    for ext in formats:
        with atomic_path(out_dir / f"{name}.{ext}") as tmp:
            shutil.copyfile(files[ext], tmp)
    return tuple(str(n) for n in meta.get("notes", ()))


def store(key: str, out_dir: Path, name: str, notes: tuple[str, ...] = (),
          formats: Sequence[str] = _FORMATS) -> None:
    """Keep ``out_dir/name.<ext>`` in the cache under ``key`` for each of ``formats``,
    beside the formats it holds already (best effort: a cache that cannot be written is left
    as it is)."""
    entry = _entry(key)
    if entry is None:
        return
    meta_path, files = entry
    with contextlib.suppress(OSError):
        meta_path.parent.mkdir(parents=True, exist_ok=True)
        old = read_json(meta_path)
        meta: dict[str, object] = {"notes": list(notes)}
        if isinstance(old, dict) and old.get("notes") == list(notes):
            meta.update({ext: old[ext] for ext in _FORMATS if ext in old})
        for ext in formats:
            with atomic_path(files[ext]) as tmp:
                shutil.copyfile(out_dir / f"{name}.{ext}", tmp)
            meta[ext] = file_digest(files[ext])
        write_json(meta_path, meta)

"""Atomic file replacement: a file is either its old content or its complete new content.

Every writer of rubexp (records, results, reports) goes through :func:`atomic_path`: the new
content is written to a temporary file in the target's folder, flushed to the disk
(``fsync``), and only then renamed onto the target (``os.replace``, atomic on one file
system), after which the folder entry itself is synced. A writer that fails or is killed
leaves the old file untouched; its temporary file (``.<name>.<random>.tmp``) is removed when
the failure is an exception, and is recognisable by its name when the process was killed.

::

    from rubexp.atomic import atomic_path, atomic_write_text
    atomic_write_text("out/summary.json", text)
    with atomic_path("out/results.h5") as tmp:    # any library that writes to a path
        h5py.File(tmp, "w").close()
"""

from __future__ import annotations

import contextlib
import os
import uuid
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_text", "atomic_write_bytes", "TMP_SUFFIX"]

#: Suffix of the temporary files (``.<name>.<12 hex>.tmp``) that :func:`atomic_path` writes.
TMP_SUFFIX = ".tmp"


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(folder: Path) -> None:
    # the rename is durable once the folder's entry is on disk; not every platform lets a
    # folder be opened (Windows), and there the rename is already durable
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path in ``path``'s folder; on success sync it and move it onto ``path``.

    Parameters
    ----------
    path : str or Path
        The final file. Its folder is created when missing.

    Yields
    ------
    Path
        Where the caller writes the complete new content (by any means, e.g. a library
        that takes a path). When the block raises, the temporary file is removed and
        ``path`` keeps its old content.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp_path = path.with_name(f".{path.name}.{uuid.uuid4().hex[:12]}{TMP_SUFFIX}")
    try:
        yield tmp_path
        _fsync_file(tmp_path)
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        raise
    _fsync_dir(path.parent)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Replace ``path`` with ``data`` atomically (see :func:`atomic_path`); returns ``path``."""
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
    return path


def atomic_write_text(path: str | Path, text: str, *, encoding: str = "utf-8") -> Path:
    """Replace ``path`` with ``text`` atomically (see :func:`atomic_path`); returns ``path``."""
    return atomic_write_bytes(path, text.encode(encoding))

"""Atomic file replacement: a file is either its old content or its complete new content.

Every writer of rubexp (records, results, reports) goes through :func:`atomic_path`: the new
content is written to a temporary file in the target's folder, flushed to the disk
(``fsync``), and only then renamed onto the target (``os.replace``, atomic on one file
system), after which the folder entry itself is synced. A writer that fails or is killed
leaves the old file untouched; its temporary file (``.<name>.<writer tag>.tmp``) is removed
when the failure is an exception, and is recognisable by its name when the process was
killed: the writer tag names the host and process that wrote it, so that
:func:`is_leftover` tells the temporary file of a dead writer (to be removed) from that of
one still at work.

HDF5 and a full disk do not mix: HDF5 writes chunks and metadata lazily, h5py closes
datasets in ``__dealloc__`` where an error can only be printed, and a dataset whose close
failed leaves the library in a state in which the next ``File.close()`` dereferences freed
memory (a segmentation fault, seen with ``ENOSPC``). :class:`GuardedFile` is the file h5py
writes through instead: it never hands an I/O error to HDF5 (a failed write is kept in
memory and the error is raised by :meth:`GuardedFile.check`, from Python, where the caller
can give up cleanly).

::

    from rubexp.atomic import atomic_path, atomic_write_text
    atomic_write_text("out/summary.json", text)
    with atomic_path("out/results.h5") as tmp:    # any library that writes to a path
        h5py.File(tmp, "w").close()
"""

from __future__ import annotations

import contextlib
import errno
import glob
import hashlib
import json
import os
import re
import shutil
import socket
import uuid
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from rubexp.atomic import guarded as _guarded
from rubexp.atomic.guarded import (
    GuardedFile,
    defer_interrupt,
    interrupts_deferred,
)

__all__ = ["atomic_path", "atomic_write_text", "atomic_write_bytes", "write_file", "TMP_SUFFIX",
           "writer_tag", "is_leftover", "remove_leftovers", "remove_tmp_files", "swap_folder",
           "check_writable", "GuardedFile", "free_bytes", "os_error_message", "file_digest",
           "json_bytes", "write_json", "read_json", "fsync_files", "defer_interrupt",
           "interrupts_deferred"]

#: Suffix of the temporary files (``.<name>.<tag>.tmp``) that :func:`atomic_path` writes.
TMP_SUFFIX = ".tmp"
_TAG = re.compile(r"(?P<host>[0-9a-f]{8})-(?P<pid>\d+)-(?P<rand>[0-9a-f]{8})(\.tmp)?$")


def _host_tag() -> str:
    return hashlib.sha256(socket.gethostname().encode("utf-8", "replace")).hexdigest()[:8]


def writer_tag() -> str:
    """``<host>-<pid>-<random>``: names the temporary files and folders of this writer."""
    return f"{_host_tag()}-{os.getpid()}-{uuid.uuid4().hex[:8]}"


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # someone else's process, alive
    try:  # a zombie (killed, not yet reaped) writes nothing more
        stat = Path(f"/proc/{pid}/stat").read_text()
        return stat.rsplit(")", 1)[-1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def is_leftover(name: str) -> bool:
    """Whether the temporary file or folder ``name`` was left by a writer that is gone.

    True for names whose writer tag (:func:`writer_tag`) names this host and a process that
    no longer runs, and for names without a tag (written by an older rubexp); False while
    the writer is alive, and for writers on other hosts (their processes cannot be seen
    from here).
    """
    m = _TAG.search(name)
    if m is None:
        return True
    if m["host"] != _host_tag():
        return False
    return not _pid_alive(int(m["pid"]))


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
    tmp_path = path.with_name(f".{path.name}.{writer_tag()}{TMP_SUFFIX}")
    try:
        yield tmp_path
        _fsync_file(tmp_path)
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp_path.unlink()
        raise
    _fsync_dir(path.parent)


def write_file(path: str | Path, data: bytes) -> Path:
    """Write a new file in one go (no rename: for a folder that is swapped in as a whole).

    A partly written file is removed when the write fails; returns ``path``.
    """
    path = Path(path)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_CLOEXEC", 0),
                 0o666)
    try:
        _guarded._write_all(fd, memoryview(data).cast("B"), 0)
    except BaseException as exc:
        os.close(fd)
        with contextlib.suppress(OSError):
            path.unlink()
        if isinstance(exc, OSError) and exc.filename is None:
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
        raise
    os.close(fd)
    return path


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Replace ``path`` with ``data`` atomically (see :func:`atomic_path`); returns ``path``."""
    path = Path(path)
    with atomic_path(path) as tmp:
        write_file(tmp, data)
    return path


def atomic_write_text(path: str | Path, text: str, *, encoding: str = "utf-8") -> Path:
    """Replace ``path`` with ``text`` atomically (see :func:`atomic_path`); returns ``path``."""
    return atomic_write_bytes(path, text.encode(encoding))


def file_digest(path: str | Path) -> dict[str, Any]:
    """``{"size": bytes, "sha256": hex}`` of a file."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
            size += len(chunk)
    return {"size": size, "sha256": h.hexdigest()}


def _jsonable(v: Any) -> Any:
    if hasattr(v, "tolist"):  # numpy scalars and arrays
        return v.tolist()
    if isinstance(v, complex):
        return [v.real, v.imag]
    return str(v)


def json_bytes(data: Mapping[str, Any]) -> bytes:
    """``data`` as JSON text (sorted keys, indented, NaN as ``NaN``; numpy values plain)."""
    return (json.dumps(data, indent=2, sort_keys=True, default=_jsonable) + "\n").encode()


def write_json(path: str | Path, data: Mapping[str, Any]) -> None:
    """Write JSON atomically (see :func:`json_bytes`)."""
    atomic_write_bytes(path, json_bytes(data))


def read_json(path: str | Path) -> dict[str, Any] | None:
    """Read a JSON object, or None when missing, unreadable or not an object."""
    try:
        out = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return out if isinstance(out, dict) else None


def fsync_files(folder: str | Path) -> None:
    """Sync every file directly in ``folder`` to the disk."""
    for p in Path(folder).iterdir():
        if p.is_file():
            _fsync_file(p)


def check_writable(folder: str | Path) -> None:
    """Raise an ``OSError`` naming ``folder`` when nothing can be written in it (a read-only
    file system, or no write permission), before any work is spent on writing."""
    folder = Path(folder)
    try:
        read_only = bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
    except (OSError, AttributeError):  # no statvfs (Windows): os.access tells
        read_only = False
    if read_only:
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(folder))
    if not os.access(folder, os.W_OK | os.X_OK):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(folder))


def remove_leftovers(target: str | Path) -> list[Path]:
    """Remove what writers that are gone (:func:`is_leftover`) left for ``target``: its
    staging and old folders beside it, and temporary files inside it (at any depth).

    Never raises (on a read-only disk nothing is removed); returns what was removed.
    """
    target = Path(target)
    removed: list[Path] = []
    with contextlib.suppress(OSError):
        stem = glob.escape(target.name)
        for pattern in (f".{stem}.staging-*", f".{stem}.old-*"):
            for p in target.parent.glob(pattern):
                if is_leftover(p.name):
                    shutil.rmtree(p, ignore_errors=True)
                    if not p.exists():
                        removed.append(p)
    removed.extend(remove_tmp_files(target, recursive=True))
    return removed


def remove_tmp_files(folder: str | Path, *, recursive: bool = False,
                     name: str | None = None) -> list[Path]:
    """Remove the temporary files (``.<name>.<tag>.tmp``) of dead writers in ``folder``
    (only those of the file ``name`` when given: in a folder that is not rubexp's)."""
    folder = Path(folder)
    removed: list[Path] = []
    if not folder.is_dir():
        return removed
    pattern = f".{glob.escape(name)}.*{TMP_SUFFIX}" if name else f".*{TMP_SUFFIX}"
    with contextlib.suppress(OSError):
        found = folder.rglob(pattern) if recursive else folder.glob(pattern)
        for p in list(found):
            if p.is_file() and is_leftover(p.name):
                with contextlib.suppress(OSError):
                    p.unlink()
                    removed.append(p)
    return removed


def swap_folder(stage: str | Path, target: str | Path, *, carry: Sequence[str] = ()) -> None:
    """Put folder ``stage`` in the place of folder ``target``, as one step for a reader.

    The subfolders ``carry`` of the old ``target`` are moved into ``stage`` first; then the
    old ``target`` is renamed aside, ``stage`` renamed onto ``target`` and the old one
    removed. When a step fails, what was done is undone (the old folder is put back with
    its subfolders) and the error is raised. A signal during the step is raised after it
    (:func:`interrupts_deferred`), so that no half-swapped state or old folder is left.
    """
    with interrupts_deferred():
        _swap_folder(Path(stage), Path(target), carry)


def _swap_folder(stage: Path, target: Path, carry: Sequence[str]) -> None:
    moved: list[str] = []
    old: Path | None = None
    try:
        if target.is_dir():
            for name in carry:
                if (target / name).is_dir():
                    os.replace(target / name, stage / name)
                    moved.append(name)
            old = target.parent / f".{target.name}.old-{writer_tag()}"
            os.replace(target, old)
        os.replace(stage, target)
    except BaseException:
        if old is not None and not target.exists():
            with contextlib.suppress(OSError):
                os.replace(old, target)
        for name in moved:
            with contextlib.suppress(OSError):
                os.replace(stage / name, target / name)
        raise
    _fsync_dir(target.parent)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)



def free_bytes(path: str | Path) -> int | None:
    """Bytes free for this user on the file system of ``path`` (or its nearest existing
    folder); None when it cannot be told."""
    p = Path(path)
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        st = os.statvfs(p)
    except (OSError, AttributeError):
        return None
    return int(st.f_bavail * st.f_frsize)


def _mb(n: int) -> str:
    return f"{n / 1e6:.1f} MB"


def os_error_message(exc: OSError, *, path: str | Path | None = None,
                     free: bool = False) -> str:
    """One line for an environment failure: ``<path>: <what the system said>``.

    ``path`` names the file when the error does not (or names a temporary one); with
    ``free``, a failure for lack of space says how much is still free there.
    """
    where = path if path is not None else (exc.filename or "")
    what = (exc.strerror or str(exc) or type(exc).__name__).rstrip(".")
    if free and exc.errno in (errno.ENOSPC, getattr(errno, "EDQUOT", -1)) and where:
        n = free_bytes(where)
        if n is not None:
            what += f" ({_mb(n)} free there now)"
    return f"{where}: {what}" if where else what

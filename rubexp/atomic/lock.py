"""One writer per results folder: an advisory lock beside the folder, naming its holder.

A results folder is replaced as a whole (:func:`~rubexp.atomic.swap_folder`), so its lock
cannot live inside it: :class:`FolderLock` locks ``.<folder>.lock`` beside it (``flock``,
released by the kernel when its holder ends, however it ends) and writes its holder into it
(process id, host, what it is doing, since when), so that a second writer can say who it is
waiting for. A lock file whose holder is gone (a killed process, or a file system without
``flock``, where the file alone tells) is taken over.

Readers never lock: a results set is swapped in whole, and a reader tells a replaced set by
its files (:class:`~rubexp.results.WindowStore`).

::

    with FolderLock("run/results", wait=True, on_wait=print, what="rubexp process"):
        ...  # the only writer of run/results
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import socket
import sys
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

__all__ = ["FolderLock", "LockedError", "lock_path", "holder_of"]

#: Seconds between two attempts while waiting for a lock.
POLL_S = 0.2
#: Lock files this process holds, with how many :class:`FolderLock` hold each (a lock taken
#: again inside the same process, by a caller of a caller, is the same lock).
_HELD: dict[str, int] = {}


class LockedError(OSError):
    """The folder is locked by another writer (and the caller chose not to wait)."""


def lock_path(folder: str | Path) -> Path:
    """The lock file of ``folder``: ``.<name>.lock`` beside it."""
    folder = Path(folder)
    return folder.parent / f".{folder.name}.lock"


def _read_holder(fd: int) -> dict[str, Any]:
    try:
        raw = os.pread(fd, 4096, 0)
        data = json.loads(raw.decode("utf-8", "replace")) if raw.strip() else {}
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def holder_of(folder: str | Path) -> dict[str, Any]:
    """What the lock file of ``folder`` says of its holder (empty when none or unreadable)."""
    try:
        fd = os.open(lock_path(folder), os.O_RDONLY)
    except OSError:
        return {}
    try:
        return _read_holder(fd)
    finally:
        os.close(fd)


def _holder_alive(holder: dict[str, Any]) -> bool:
    """Whether the process the lock file names runs (a holder on another host: assumed)."""
    from rubexp.atomic import _host_tag, _pid_alive

    pid = holder.get("pid")
    if not isinstance(pid, int):
        return False
    if holder.get("host") != _host_tag():
        return True
    return pid != os.getpid() and _pid_alive(pid)


def describe_holder(holder: dict[str, Any]) -> str:
    """``pid 123 (rubexp process, since 08:01:02 UTC)``, from what the lock file says."""
    pid = holder.get("pid", "?")
    parts = [str(holder["what"])] if holder.get("what") else []
    if holder.get("since"):
        parts.append(f"since {holder['since']}")
    if holder.get("hostname") and holder.get("hostname") != socket.gethostname():
        parts.append(f"on {holder['hostname']}")
    return f"pid {pid}" + (f" ({', '.join(parts)})" if parts else "")


class FolderLock:
    """The advisory lock of one results folder (see the module).

    Parameters
    ----------
    folder : str or Path
        The folder written under the lock (its parent must exist).
    wait : bool
        Wait while another process holds it (calling ``on_wait`` once, with a line naming
        the holder); else raise :class:`LockedError` at once.
    on_wait : callable, optional
        ``on_wait(line)``: told that this process waits, and for whom.
    what : str
        What the holder does, for the line another writer shows (``"rubexp process"``).
    """

    def __init__(self, folder: str | Path, *, wait: bool = True,
                 on_wait: Callable[[str], None] | None = None, what: str = "") -> None:
        self.folder = Path(folder)
        self.path = lock_path(self.folder)
        self.wait = wait
        self.on_wait = on_wait
        self.what = what or " ".join(Path(a).name for a in sys.argv[:2]) or "python"
        self._fd: int | None = None
        self._nested = False
        self.waited_s = 0.0

    def __enter__(self) -> FolderLock:
        self.acquire()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.release()

    @property
    def held(self) -> bool:
        """Whether this object holds the lock."""
        return self._fd is not None or self._nested

    def _message(self, holder: dict[str, Any]) -> str:
        return (f"{self.folder}: in use by another rubexp writing its results "
                f"({describe_holder(holder)})")

    def acquire(self) -> None:
        """Take the lock (waiting, or :class:`LockedError`, while another process holds it)."""
        if self.held:
            return
        key = os.path.abspath(self.path)
        if _HELD.get(key):
            _HELD[key] += 1
            self._nested = True
            return
        t0 = time.monotonic()
        told = False
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666)
            try:
                got = self._try(fd)
            except BaseException:
                os.close(fd)
                raise
            if got:
                self._fd = fd
                _HELD[key] = 1
                self._write_holder(fd)
                self.waited_s = time.monotonic() - t0
                return
            holder = _read_holder(fd)
            os.close(fd)
            if not self.wait:
                raise LockedError(errno.EAGAIN, self._message(holder) + "; not waiting "
                                  "(--no-wait)", str(self.folder))
            if not told and self.on_wait is not None:
                self.on_wait(f"waiting for {self._message(holder)} to finish")
                told = True
            time.sleep(POLL_S)

    def _try(self, fd: int) -> bool:
        """One attempt on the open lock file ``fd``: True when this process holds it now."""
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows: the file's holder alone tells
            return not _holder_alive(_read_holder(fd))
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        except OSError as exc:  # a file system without flock: the file's holder tells
            if exc.errno not in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL):
                raise
            return not _holder_alive(_read_holder(fd))
        # the lock is on the file this fd opened: still the one at the path? (a holder
        # that released removed it, and a third process may have made a new one)
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(self.path))
        except FileNotFoundError:
            same = False
        if not same:
            fcntl.flock(fd, fcntl.LOCK_UN)
        return same

    def _write_holder(self, fd: int) -> None:
        from rubexp.atomic import _host_tag

        info = {"pid": os.getpid(), "host": _host_tag(), "hostname": socket.gethostname(),
                "what": self.what,
                "since": datetime.now(UTC).strftime("%Y-%m-%d %H:%M:%S UTC")}
        data = (json.dumps(info) + "\n").encode()
        with contextlib.suppress(OSError):  # the lock holds without its note
            os.ftruncate(fd, 0)
            os.pwrite(fd, data, 0)

    def release(self) -> None:
        """Give the lock up (and remove its file). Never raises."""
        key = os.path.abspath(self.path)
        if self._nested:
            self._nested = False
            _HELD[key] -= 1
            return
        fd, self._fd = self._fd, None
        if fd is None:
            return
        _HELD.pop(key, None)
        with contextlib.suppress(OSError):
            # removed while held: a process waiting on this file sees it gone and opens anew
            if os.path.samestat(os.fstat(fd), os.stat(self.path)):
                os.unlink(self.path)
        with contextlib.suppress(OSError):
            os.close(fd)

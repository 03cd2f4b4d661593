"""Writes that never hand HDF5 an I/O error, and signals deferred out of critical steps.

:class:`GuardedFile` is the file h5py writes through (see :mod:`rubexp.atomic`): a failed
write is kept and raised from Python by :meth:`GuardedFile.check`. :func:`defer_interrupt`
and :func:`interrupts_deferred` keep a signal's exception out of a GuardedFile method and out
of a step that must not be cut in the middle (a swap of folders).
"""

from __future__ import annotations

import contextlib
import errno
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["GuardedFile", "defer_interrupt", "interrupts_deferred"]


def _write_all(fd: int, data: memoryview, offset: int) -> None:
    """Write all of ``data`` at ``offset`` of ``fd`` (the one low-level write of rubexp's
    writers; an ``OSError`` here is a failed write)."""
    os.lseek(fd, offset, os.SEEK_SET)
    while len(data):
        n = os.write(fd, data)
        data = data[n:]


class GuardedFile:
    """A file for ``h5py.File(GuardedFile(path), "w")`` that never hands HDF5 an error.

    HDF5 calls these methods from C; an exception raised in one is a failed I/O operation
    for HDF5, which may then crash on a later close. So nothing raises here:

    * a failed write (no space, read-only, quota, I/O error) is kept as :attr:`error`; that
      write and every later one are held in memory instead (so HDF5 reads back what it wrote
      and stays consistent: it can still be closed);
    * a signal's exception raised inside a method (Ctrl-C's ``KeyboardInterrupt``, a
      termination request) is kept as :attr:`interrupt`, the operation is completed, and
      the file goes on in memory as after an error.

    :meth:`check` raises what was kept; the caller checks after each batch of writes and
    after closing the HDF5 file. Writes go straight to the file, nothing is buffered: the
    memory held is what HDF5 writes between a failure and that check.

    Parameters
    ----------
    path : str or Path
        The file, created (or truncated).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._fd: int | None = os.open(
            self.path, os.O_RDWR | os.O_CREAT | os.O_TRUNC | getattr(os, "O_CLOEXEC", 0),
            0o666)
        self._pos = 0
        self._size = 0
        self.error: OSError | None = None
        self.interrupt: BaseException | None = None
        self._held: list[tuple[int, bytes]] = []

    @property
    def size(self) -> int:
        """Bytes HDF5 has written so far (its end of file)."""
        return self._size

    def _guarded(self, default: int, op: Any, *args: Any) -> int:
        """``op(*args)``, keeping (not raising) any exception; after three tries, ``default``."""
        for _ in range(3):
            try:
                return int(op(*args))
            except Exception as exc:  # noqa: BLE001 - a bug here must not reach HDF5 either
                if self.error is None:
                    self.error = OSError(errno.EIO, f"{type(exc).__name__}: {exc}",
                                         str(self.path))
            except BaseException as exc:  # a signal's exception: keep it, finish the call
                if self.interrupt is None:
                    self.interrupt = exc
        return default

    @property
    def _on_disk(self) -> bool:
        return self.error is None and self.interrupt is None and self._fd is not None

    # --- the file protocol h5py's "fileobj" driver uses -------------------------------------
    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        return self._guarded(self._pos, self._seek, offset, whence)

    def _seek(self, offset: int, whence: int) -> int:
        base = {os.SEEK_SET: 0, os.SEEK_CUR: self._pos, os.SEEK_END: self._size}[whence]
        self._pos = base + offset
        return self._pos

    def tell(self) -> int:
        return self._pos

    def seekable(self) -> bool:
        return True

    def readable(self) -> bool:
        return True

    def writable(self) -> bool:
        return True

    def write(self, data: bytes | bytearray | memoryview) -> int:
        return self._guarded(memoryview(data).nbytes, self._write, data)

    def _write(self, data: bytes | bytearray | memoryview) -> int:
        m = memoryview(data).cast("B")
        pos = self._pos
        if self._on_disk:
            try:
                _write_all(self._fd, m, pos)  # type: ignore[arg-type]
            except OSError as exc:
                self.error = OSError(exc.errno, exc.strerror or str(exc), str(self.path))
        if not self._on_disk:
            self._held.append((pos, bytes(m)))
        self._pos = pos + len(m)
        self._size = max(self._size, self._pos)
        return len(m)

    def readinto(self, buf: bytearray | memoryview) -> int:
        return self._guarded(0, self._readinto, buf)

    def _readinto(self, buf: bytearray | memoryview) -> int:
        m = memoryview(buf).cast("B")
        pos = self._pos
        n = max(0, min(len(m), self._size - pos))
        got = 0
        if n and self._fd is not None:
            with contextlib.suppress(OSError):
                data = os.pread(self._fd, n, pos)
                m[: len(data)] = data
                got = len(data)
        if got < n:
            m[got:n] = bytes(n - got)
        for off, held in self._held:  # what could not be written, in write order
            lo, hi = max(off, pos), min(off + len(held), pos + n)
            if lo < hi:
                m[lo - pos: hi - pos] = held[lo - off: hi - off]
        self._pos = pos + n
        return n

    def read(self, size: int = -1) -> bytes:
        n = self._size - self._pos if size is None or size < 0 else size
        buf = bytearray(max(0, n))
        got = self.readinto(buf)
        return bytes(buf[:got])

    def truncate(self, size: int | None = None) -> int:
        size = self._pos if size is None else size
        return self._guarded(size, self._truncate, size)

    def _truncate(self, size: int) -> int:
        if self._on_disk:
            try:
                os.ftruncate(self._fd, size)  # type: ignore[arg-type]
            except OSError as exc:
                self.error = OSError(exc.errno, exc.strerror or str(exc), str(self.path))
        self._size = size
        return size

    def flush(self) -> None:
        """Nothing to flush: every write went to the file (the caller syncs it)."""

    def close(self) -> None:
        """Close the file (the data held after a failure is dropped)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        self._held.clear()

    @property
    def closed(self) -> bool:
        return self._fd is None

    def check(self) -> None:
        """Raise what was kept: a signal's exception first (also one a signal handler
        deferred, :func:`defer_interrupt`), else the first write error (an
        ``OSError`` naming the file)."""
        if self.interrupt is None and _deferred:
            self.interrupt = _deferred.pop(0)
        if self.interrupt is not None:
            exc, self.interrupt = self.interrupt, None
            self.error = self.error or OSError(errno.EINTR, "interrupted", str(self.path))
            raise exc
        if self.error is not None:
            raise self.error


#: The code of GuardedFile's methods: a signal that lands in one of them is deferred.
_GUARDED_CODE = frozenset(f.__code__ for f in vars(GuardedFile).values()
                          if hasattr(f, "__code__"))
_deferred: list[BaseException] = []
_critical = [0]


def defer_interrupt(frame: Any, exc: BaseException) -> bool:
    """For signal handlers: keep ``exc`` for later and return True (the handler then returns
    instead of raising) when the interrupted ``frame`` is inside a :class:`GuardedFile`
    method (HDF5 is waiting for it: an exception there is a failed I/O for HDF5; raised by
    the next :meth:`GuardedFile.check`) or inside :func:`interrupts_deferred` (raised at
    its end); else return False."""
    f = frame
    inside = _critical[0] > 0
    while f is not None and not inside:
        inside = f.f_code in _GUARDED_CODE
        f = f.f_back
    if inside:
        _deferred.append(exc)
    return inside


@contextlib.contextmanager
def interrupts_deferred() -> Iterator[None]:
    """A step that must not be cut in the middle by a signal (a swap of folders and the
    removal of the old one): a signal's exception (:func:`defer_interrupt`) is raised when
    the step is done."""
    _critical[0] += 1
    try:
        yield
    finally:
        _critical[0] -= 1
    if not _critical[0] and _deferred:
        raise _deferred.pop(0)

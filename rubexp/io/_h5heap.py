"""A structural check of an HDF5 file's global heaps, run before HDF5 reads the file.

HDF5 keeps variable-length strings (h5py's default for string attributes such as ``units``)
in *global heap collections*. A damaged collection can send the HDF5 library into an endless
loop while it reads such a string (one flipped bit in an object's size field did, with HDF5
2.0), which would hang a whole run on one bad record. :func:`check_global_heaps` walks every
collection of the file itself, with loops that always end, and refuses one whose objects do
not tile it exactly (HDF5 file format specification, section III.E "Global Heap").

Collections are found by their signature ``GCOL`` followed by version 1 and three zero bytes;
sample data matching those 8 bytes by chance (about one in 2**56 positions) would at worst be
checked as a collection and refused.
"""

from __future__ import annotations

import mmap
import os
from pathlib import Path

from rubexp._validate import RecordError

__all__ = ["check_global_heaps"]

_SUPERBLOCK = b"\x89HDF\r\n\x1a\n"
_GCOL = b"GCOL\x01\x00\x00\x00"
#: The spec's smallest collection (4 KiB).
_MIN_COLLECTION = 4096


def _size_of_lengths(mm: mmap.mmap) -> int:
    """Bytes of a length field, from the superblock (at 0, 512, 1024, 2048, ...)."""
    base = 0
    while base + 16 <= len(mm):
        if mm[base:base + 8] == _SUPERBLOCK:
            version = mm[base + 8]
            return mm[base + 14] if version in (0, 1) else mm[base + 10]
        base = 512 if base == 0 else base * 2
    return 8


def _problem(mm: mmap.mmap, pos: int, n_len: int) -> str | None:
    """Why the collection at ``pos`` is damaged, or None."""
    size = int.from_bytes(mm[pos + 8:pos + 8 + n_len], "little")
    end = pos + size
    if size < _MIN_COLLECTION:
        return f"its size {size} is below the format's {_MIN_COLLECTION} bytes"
    if end > len(mm):
        return f"it ends at byte {end}, beyond the file's {len(mm)} bytes"
    head = 8 + n_len  # signature, version, reserved, collection size
    obj_head = 8 + n_len  # index, reference count, reserved, object size
    off = pos + head
    seen: set[int] = set()
    while off + obj_head <= end:
        index = int.from_bytes(mm[off:off + 2], "little")
        obj_size = int.from_bytes(mm[off + 8:off + 8 + n_len], "little")
        if index == 0:  # the free space: exactly the rest of the collection
            if obj_size != end - off:
                return (f"its free space at byte {off} is {obj_size} bytes but "
                        f"{end - off} remain")
            return None
        if index in seen:
            return f"object {index} appears twice"
        seen.add(index)
        off += obj_head + (obj_size + 7) // 8 * 8
        if off > end:
            return f"object {index} (size {obj_size}) overruns the collection"
    return None


def check_global_heaps(path: Path) -> None:
    """Refuse an HDF5 file (or MAT v7.3) with a damaged global heap collection.

    Raises
    ------
    RecordError
        Naming the file and the collection's byte offset.
    """
    with open(path, "rb") as fh:
        if os.fstat(fh.fileno()).st_size == 0:
            return
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            n_len = _size_of_lengths(mm)
            if n_len not in (2, 4, 8):
                return  # not a superblock HDF5 reads either: h5py gives the error
            pos = mm.find(_GCOL)
            while pos >= 0:
                problem = _problem(mm, pos, n_len)
                if problem is not None:
                    raise RecordError(f"damaged global heap (variable-length strings) at "
                                      f"byte {pos}: {problem}", source=path, field="file",
                                      expected="a complete, undamaged HDF5 file")
                pos = mm.find(_GCOL, pos + 1)

"""Window arrays as ``results.h5`` stores them, compressed where they are produced.

A results set keeps each window's plotted arrays (orbits, spectra) in single precision
(7 digits are plenty for figures), large ones through HDF5's shuffle and deflate (level 1)
filters. The writer is one process; the records are computed by many. So a worker packs its
record's arrays itself (:func:`pack_arrays`: single precision, byte shuffle, zlib at the
filters' level) and the writer stores the packed bytes as the dataset's one chunk
(``write_direct_chunk``): the file holds the same bytes as if HDF5 had compressed them, and
the writer does no compression (it was most of its time, and the writer's time is serial).
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["PackedArray", "PACK_MIN_BYTES", "DEFLATE_LEVEL", "pack_array", "pack_arrays",
           "unpack", "stored_dtype"]

#: Arrays smaller than this (in single precision) are stored as they are: deflate's header
#: and the chunk index make small datasets larger, not smaller.
PACK_MIN_BYTES = 4096
#: zlib level of the stored chunks (HDF5's deflate filter, ``compression_opts``).
DEFLATE_LEVEL = 1


@dataclass(frozen=True)
class PackedArray:
    """An array in single precision, byte-shuffled and deflated: one HDF5 chunk.

    Attributes
    ----------
    dtype : str
        The stored dtype (``"<f4"`` or ``"<c8"``).
    shape : tuple of int
    data : bytes
        The chunk: the elements' bytes shuffled (every element's first byte, then every
        second byte, ...) and compressed by zlib at :data:`DEFLATE_LEVEL`.
    """

    dtype: str
    shape: tuple[int, ...]
    data: bytes

    @property
    def nbytes(self) -> int:
        """Bytes the array takes unpacked."""
        return int(np.prod(self.shape, dtype=np.int64)) * np.dtype(self.dtype).itemsize

    def unpack(self) -> np.ndarray:
        """The array (single precision)."""
        dt = np.dtype(self.dtype)
        raw = np.frombuffer(zlib.decompress(self.data), dtype=np.uint8)
        return raw.reshape(dt.itemsize, -1).T.copy().view(dt).reshape(self.shape)


def stored_dtype(a: np.ndarray) -> np.dtype[Any]:
    """Single precision of ``a``'s kind (complex64 or float32, little-endian)."""
    return np.dtype("<c8" if np.iscomplexobj(a) else "<f4")


def pack_array(arr: Any) -> PackedArray | np.ndarray:
    """``arr`` packed when it is an array of at least :data:`PACK_MIN_BYTES` in single
    precision; else ``arr`` unchanged (scalars and small arrays, full precision)."""
    if isinstance(arr, PackedArray):
        return arr
    a = np.asarray(arr)
    if a.ndim == 0 or a.size == 0 or a.dtype.kind not in "fciub":
        return a
    dt = stored_dtype(a)
    if a.size * dt.itemsize < PACK_MIN_BYTES:
        return a
    s = np.ascontiguousarray(a, dtype=dt)
    shuffled = s.reshape(-1).view(np.uint8).reshape(-1, dt.itemsize).T.tobytes()
    return PackedArray(dt.str, tuple(int(n) for n in s.shape),
                       zlib.compress(shuffled, DEFLATE_LEVEL))


def pack_arrays(arrays: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """:func:`pack_array` of every array of a record's ``{group: {name: array}}``."""
    return {g: {k: pack_array(v) for k, v in named.items()} for g, named in arrays.items()}


def unpack(arr: Any) -> np.ndarray:
    """The array of ``arr`` (a :class:`PackedArray` unpacked, anything else as an array)."""
    return arr.unpack() if isinstance(arr, PackedArray) else np.asarray(arr)

"""The HDF5 record layout (``.h5``): root attributes, ``/channels/<name>``, optional ``/truth``.

Opening reads the attributes and dataset headers and closes the file again; the backend keeps
only the path (h5py objects do not pickle) and re-opens the file for each channel it reads
(or each slice of one: a long record is read segment by segment, chunk by chunk), unless the
file is held open meanwhile (:meth:`HDF5Backend.held`: one opening for all the channels of a
record being processed).
A truncated file is caught at opening: either HDF5 refuses it, or a channel's stored chunks
end beyond the end of the file or are missing.

A record reads only bytes of its own file (so that its hash covers everything it holds): a
``/channels`` that is a soft or external link, links under it, datasets whose samples are
stored in external raw files (``Dataset.external``) and virtual datasets are refused at
opening, and the same holds for ``/truth`` when it is read. Datasets compressed with a filter
this HDF5 library lacks are refused at opening too, and so is a file whose global heap (where
variable-length strings live) is damaged, before HDF5 reads it (see :mod:`rubexp.io._h5heap`).

``/truth`` (written by the simulator, ignored as record data): one dataset per per-sample
array, the scalars as attributes, and the attribute ``regimes`` naming the regime codes.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from rubexp._validate import RecordError
from rubexp.atomic import GuardedFile, atomic_path
from rubexp.io._common import ChannelMeta, build_record, record_root_attrs, to_python
from rubexp.io._h5heap import check_global_heaps
from rubexp.record import CHANNELS, REGIMES, Record, Truth

__all__ = ["HDF5Backend", "sniff", "read", "write", "read_truth_group", "write_truth_group",
           "check_link", "check_dataset", "check_tree", "read_attrs"]

_SIGNATURE = b"\x89HDF\r\n\x1a\n"
#: Samples per chunk along time (64 Ki samples: 128 KiB of int16, 512 KiB of float64).
CHUNK_SAMPLES = 65536
#: Largest compressed (filtered) chunk a channel may have, inflated: any sample of such a
#: chunk costs inflating all of it, for every slice that reads it (a long record is read
#: segment by segment). 32 times this writer's chunks of float64; the five channels' chunks
#: inflated at once stay under 100 MB. Unfiltered chunks of any size are read in pieces.
MAX_FILTERED_CHUNK_BYTES = 16 * 1024 * 1024


def sniff(path: Path) -> bool:
    """An HDF5 file (signature at offset 0) that is not a MATLAB v7.3 file."""
    with open(path, "rb") as f:
        head = f.read(8)
    return head == _SIGNATURE


def _open(path: Path) -> h5py.File:
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise RecordError(f"cannot open as HDF5 (truncated or corrupt file?): {exc}",
                          source=path, field="file", expected="a complete HDF5 file") from exc


def _check_chunk_size(ds: h5py.Dataset, path: Path, fld: str) -> None:
    """Refuse a compressed dataset whose chunks inflate to more than
    :data:`MAX_FILTERED_CHUNK_BYTES` each (an 800 MB chunk per channel made a 22 h record
    inflate gigabytes for every segment, and the run made no visible progress)."""
    if ds.chunks is None or ds.id.get_create_plist().get_nfilters() == 0:
        return
    chunk_bytes = math.prod(ds.chunks) * ds.dtype.itemsize
    if chunk_bytes > MAX_FILTERED_CHUNK_BYTES:
        raise RecordError(
            f"compressed in chunks of {chunk_bytes / 2**20:.0f} MiB, each inflated whole to "
            f"read any sample of it (at most {MAX_FILTERED_CHUNK_BYTES // 2**20} MiB)",
            source=path, field=fld,
            expected=f"chunks of at most {MAX_FILTERED_CHUNK_BYTES // 2**20} MiB (e.g. "
                     f"h5repack -l CHUNK={CHUNK_SAMPLES}), or no compression")


def _check_storage(ds: h5py.Dataset, file_size: int, path: Path, fld: str) -> None:
    """Refuse a dataset whose stored bytes lie beyond the end of the file or are missing, or
    whose compressed chunks are too large to read (:func:`_check_chunk_size`)."""
    _check_chunk_size(ds, path, fld)
    shape = tuple(ds.shape or ())
    n = math.prod(shape) if shape else 0
    if ds.chunks is None:
        offset = ds.id.get_offset()
        if offset is None:  # compact (in the header) or never written
            if ds.id.get_storage_size() == 0 and n > 0 and ds.layout != h5py.h5d.COMPACT:
                raise RecordError("no samples stored (incomplete file?)", source=path,
                                  field=fld, expected="a complete HDF5 file")
            return
        end = offset + ds.id.get_storage_size()
        if end > file_size:
            raise RecordError(f"samples end at byte {end} beyond the file's {file_size} "
                              "bytes (truncated file)", source=path, field=fld,
                              expected="a complete HDF5 file")
        return
    n_chunks = ds.id.get_num_chunks()
    expected = math.prod(math.ceil(d / c) for d, c in zip(shape, ds.chunks, strict=True)) \
        if n else 0
    if n_chunks < expected:
        raise RecordError(f"only {n_chunks} of {expected} chunks stored (truncated or "
                          "incomplete file)", source=path, field=fld,
                          expected="a complete HDF5 file")
    for i in range(n_chunks):
        info = ds.id.get_chunk_info(i)
        end = info.byte_offset + info.size
        if end > file_size:
            raise RecordError(f"chunk {i} ends at byte {end} beyond the file's {file_size} "
                              "bytes (truncated file)", source=path, field=fld,
                              expected="a complete HDF5 file")


_OWN_BYTES = "data stored in this file (no links, external or virtual storage)"


def check_link(group: h5py.Group, name: str, path: Path, fld: str) -> None:
    """Refuse ``group[name]`` when it is a soft or external link (a record reads itself only)."""
    link = group.get(name, getlink=True)
    if isinstance(link, h5py.ExternalLink):
        raise RecordError(f"is an external link to {link.filename!r}:{link.path}", source=path,
                          field=fld, expected=_OWN_BYTES)
    if isinstance(link, h5py.SoftLink):
        raise RecordError(f"is a soft link to {link.path!r}", source=path, field=fld,
                          expected=_OWN_BYTES)


def check_dataset(ds: h5py.Dataset, path: Path, fld: str) -> None:
    """Refuse a dataset stored outside the file, virtual, null, or behind a missing filter."""
    if getattr(ds, "is_virtual", False):  # (absent when HDF5 lacks virtual datasets)
        raise RecordError("is a virtual dataset (its samples live in other datasets or files)",
                          source=path, field=fld, expected=_OWN_BYTES)
    if ds.external:
        files = ", ".join(repr(e[0]) for e in ds.external)
        raise RecordError(f"stores its samples in external file(s) {files}", source=path,
                          field=fld, expected=_OWN_BYTES)
    if ds.shape is None:
        raise RecordError("is an empty (null) dataset", source=path, field=fld,
                          expected="a vector of samples")
    plist = ds.id.get_create_plist()
    for i in range(plist.get_nfilters()):
        code, _, _, fname = plist.get_filter(i)
        if not h5py.h5z.filter_avail(code):
            raise RecordError(f"is compressed with filter {code} "
                              f"({to_python(fname) or 'unnamed'}), which this HDF5 library "
                              "lacks", source=path, field=fld,
                              expected="gzip, szip, shuffle, fletcher32 or no filter")


def check_tree(group: h5py.Group, path: Path, prefix: str) -> None:
    """:func:`check_link` and :func:`check_dataset` on every member of ``group``, recursively."""
    for name in group:
        fld = f"{prefix}/{name}"
        check_link(group, name, path, fld)
        obj = group[name]
        if isinstance(obj, h5py.Dataset):
            check_dataset(obj, path, fld)
        elif isinstance(obj, h5py.Group):
            check_tree(obj, path, fld)


def read_attrs(obj: h5py.HLObject, path: Path, prefix: str = "") -> dict[str, Any]:
    """An object's attributes as Python values; an unreadable one is named."""
    out: dict[str, Any] = {}
    for key in obj.attrs:
        try:
            out[key] = to_python(obj.attrs[key])
        except (OSError, TypeError, ValueError, KeyError, RuntimeError) as exc:
            raise RecordError(f"cannot read the attribute: {exc}", source=path,
                              field=f"{prefix}{key}",
                              expected="a number, a string or a bool") from exc
    return out


def read_truth_group(group: h5py.Group, path: str | Path = "<hdf5>") -> Truth:
    """The :class:`Truth` stored in an HDF5 group (datasets and attributes)."""
    check_tree(group, Path(path), "truth")
    arrays = {k: np.asarray(v[()]) for k, v in group.items() if isinstance(v, h5py.Dataset)}
    attrs = {k: v for k, v in read_attrs(group, Path(path), "truth.").items()
             if k != "regimes"}
    names = group.attrs.get("regimes")
    if names is not None and "regime" in arrays:
        arrays["regime"] = _recode_regimes(arrays["regime"], [str(to_python(n)) for n in
                                                              np.atleast_1d(names)])
    return Truth(arrays=arrays, attrs=attrs)


def _recode_regimes(codes: np.ndarray, names: list[str]) -> np.ndarray:
    """Map codes written against ``names`` onto :data:`REGIMES` codes."""
    if list(names) == list(REGIMES):
        return codes
    lut = np.array([REGIMES.index(n) if n in REGIMES else -1 for n in names])
    return lut[np.asarray(codes, dtype=int)]


def write_truth_group(group: h5py.Group, truth: Truth) -> None:
    """Store ``truth`` in an (empty) HDF5 group, compressed along time."""
    for k, v in truth.arrays.items():
        arr = np.asarray(v)
        kw = _dataset_kw(arr) if arr.ndim == 1 and arr.size else {}
        group.create_dataset(k, data=arr, **kw)
    for k, v in truth.attrs.items():
        if v is not None:
            group.attrs[k] = to_python(v)
    group.attrs["regimes"] = list(REGIMES)


#: The files held open by :meth:`HDF5Backend.held` in this process, by path.
_HELD: dict[str, h5py.File] = {}


@dataclass(frozen=True)
class HDF5Backend:
    """Samples of an HDF5 record, read by re-opening the file (picklable: holds the path)."""

    path: str

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        """Read the channels from one opening of the file while the block runs (opening the
        file took a fifth of reading a channel of the case-1 sample). A file that cannot be
        opened is not held: each read then fails as it would have."""
        if self.path in _HELD:
            yield
            return
        try:
            f = _open(Path(self.path))
        except RecordError:
            yield
            return
        _HELD[self.path] = f
        try:
            yield
        finally:
            del _HELD[self.path]
            f.close()

    @contextlib.contextmanager
    def _file(self) -> Iterator[h5py.File]:
        held = _HELD.get(self.path)
        if held is not None:
            yield held
            return
        with _open(Path(self.path)) as f:
            yield f

    def read_channel(self, name: str) -> np.ndarray:
        with self._file() as f:
            return np.asarray(f["channels"][name][()])

    def read_slice(self, name: str, start: int, stop: int) -> np.ndarray:
        """Samples ``start:stop`` of one channel (only the chunks that hold them are read)."""
        with self._file() as f:
            return np.asarray(f["channels"][name][start:stop])

    def read_truth(self) -> Truth | None:
        with _open(Path(self.path)) as f:
            if "truth" not in f:
                return None
            check_link(f, "truth", Path(self.path), "truth")
            return read_truth_group(f["truth"], self.path)


#: What h5py raises on a damaged file's structure (object headers, B-trees, heaps).
_H5_ERRORS = (OSError, KeyError, RuntimeError, ValueError, TypeError)


def read(path: Path) -> Record:
    """Open an HDF5 record: validated metadata, samples on demand."""
    path = Path(path)
    size = path.stat().st_size
    check_global_heaps(path)  # before HDF5 reads a string: it can loop on a damaged heap
    with _open(path) as f:
        try:
            attrs = read_attrs(f, path)
            if "channels" not in f:
                raise RecordError("missing group", source=path, field="channels",
                                  expected="a group /channels holding the channel datasets")
            check_link(f, "channels", path, "channels")
            grp = f["channels"]
            if not isinstance(grp, h5py.Group):
                raise RecordError("is not a group", source=path, field="channels",
                                  expected="a group /channels holding the channel datasets")
            metas: dict[str, ChannelMeta] = {}
            for name in grp:
                fld = f"channels/{name}"
                check_link(grp, name, path, fld)
                ds = grp[name]
                if not isinstance(ds, h5py.Dataset):
                    kind = "a group" if isinstance(ds, h5py.Group) else \
                        f"an HDF5 {type(ds).__name__}"
                    raise RecordError(f"is {kind}", source=path, field=fld,
                                      expected="a dataset")
                check_dataset(ds, path, fld)
                if name in CHANNELS and ds.ndim == 1:
                    _check_storage(ds, size, path, fld)
                ch = read_attrs(ds, path, f"{fld}.")
                metas[name] = ChannelMeta(tuple(ds.shape), ds.dtype, ch.get("units"),
                                          ch.get("scale"), ch.get("offset"))
        except RecordError:
            raise
        except _H5_ERRORS as exc:
            raise RecordError(f"cannot read the HDF5 structure (corrupt file?): {exc}",
                              source=path, field="file",
                              expected="a complete HDF5 file") from exc
    return build_record(path, "hdf5", attrs, metas, HDF5Backend(str(path)))


def _dataset_kw(arr: np.ndarray) -> dict[str, Any]:
    return {"chunks": (min(arr.shape[0], CHUNK_SAMPLES),), "compression": "gzip",
            "compression_opts": 4, "shuffle": True, "fletcher32": True}


def write(record: Record, path: Path) -> None:
    """Write ``record`` as an HDF5 record atomically (gzip + shuffle, chunked along time)."""
    path = Path(path)
    attrs = record_root_attrs(record)
    truth = record.truth()
    with atomic_path(path) as tmp:
        guard = GuardedFile(tmp)  # a full disk is an error here, never a crash inside HDF5
        try:
            with h5py.File(guard, "w") as f:
                _write_record(f, record, attrs, truth)
            guard.check()
        finally:
            guard.close()


def _write_record(f: h5py.File, record: Record, attrs: dict[str, Any], truth: Any) -> None:
    """The record's attributes, channels and truth into an open HDF5 file."""
    for k, v in attrs.items():
        f.attrs[k] = v
    grp = f.create_group("channels")
    for name in CHANNELS:
        if name not in record.channels:
            continue
        arr = record.raw(name)
        info = record.channels[name]
        ds = grp.create_dataset(name, data=arr, **_dataset_kw(arr))
        ds.attrs["units"] = info.units
        ds.attrs["scale"] = float(info.scale)
        ds.attrs["offset"] = float(info.offset)
    if truth is not None:
        write_truth_group(f.create_group("truth"), truth)

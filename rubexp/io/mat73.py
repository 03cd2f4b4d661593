"""MATLAB v7.3 records: an HDF5 file behind a 512-byte MATLAB header, read and written by h5py.

MATLAB stores arrays column-major, so an ``n x 1`` vector appears to HDF5 as ``(1, n)``; the
class is the dataset attribute ``MATLAB_class`` (chars as uint16 codes, logicals as uint8,
structs as groups). The variables are those of :mod:`rubexp.io.mat`. As for HDF5 records
(:mod:`rubexp.io.hdf5`), links, external and virtual storage are refused: a record reads only
its own file.
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from rubexp._validate import RecordError
from rubexp.atomic import atomic_path
from rubexp.io._common import record_root_attrs, to_python
from rubexp.io._h5heap import check_global_heaps
from rubexp.io.hdf5 import _H5_ERRORS, _check_storage, check_dataset, check_link, check_tree
from rubexp.io.mat import assemble, mat_version, truth_from_dict
from rubexp.record import CHANNELS, REGIMES, Record, Truth

__all__ = ["Mat73Backend", "sniff", "read", "write"]

_SMALL = 4096


def sniff(path: Path) -> bool:
    """A MAT v7.3 file."""
    return mat_version(path) == "7.3"


def _class(obj: h5py.HLObject) -> str:
    cls = obj.attrs.get("MATLAB_class", b"struct" if isinstance(obj, h5py.Group) else b"")
    return to_python(cls) if not isinstance(cls, str) else cls


def _value(obj: h5py.HLObject) -> Any:
    """A MATLAB variable as a Python value (char -> str, struct -> dict, scalars unpacked)."""
    cls = _class(obj)
    if isinstance(obj, h5py.Group):
        return {k: _value(v) for k, v in obj.items()}
    if np.any(obj.attrs.get("MATLAB_empty", 0)):
        return "" if cls == "char" else np.zeros(0)
    data = np.asarray(obj[()])
    if cls == "char":
        return "".join(chr(int(c)) for c in data.T.ravel())
    if cls == "logical":
        data = data.astype(bool)
    flat = data.T.ravel()
    return to_python(flat) if flat.size == 1 else flat


def _open(path: Path) -> h5py.File:
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise RecordError(f"cannot open as MAT v7.3 / HDF5 (truncated or corrupt file?): "
                          f"{exc}", source=path, field="file",
                          expected="a complete MAT v7.3 file") from exc


@dataclass(frozen=True)
class Mat73Backend:
    """Samples of a MAT v7.3 record, re-opening the file per read (picklable)."""

    path: str

    def read_channel(self, name: str) -> np.ndarray:
        with _open(Path(self.path)) as f:
            data = np.asarray(f[name][()])
        return data.T.ravel()

    def read_slice(self, name: str, start: int, stop: int) -> np.ndarray:
        """Samples ``start:stop`` of one channel vector (stored ``(1, n)`` or ``(n, 1)``)."""
        with _open(Path(self.path)) as f:
            ds = f[name]
            if ds.ndim == 2 and ds.shape[0] == 1:
                return np.asarray(ds[0, start:stop])
            if ds.ndim == 2 and ds.shape[1] == 1:
                return np.asarray(ds[start:stop, 0])
            if ds.ndim == 1:
                return np.asarray(ds[start:stop])
            data = np.asarray(ds[()])  # not a vector: the record's checks name it
        return data.T.ravel()

    def read_truth(self) -> Truth | None:
        with _open(Path(self.path)) as f:
            if "truth" not in f:
                return None
            check_link(f, "truth", Path(self.path), "truth")
            if isinstance(f["truth"], h5py.Group):
                check_tree(f["truth"], Path(self.path), "truth")
            return truth_from_dict(_value(f["truth"]))


def _shape(obj: h5py.HLObject) -> tuple[int, ...]:
    return tuple(reversed(obj.shape)) if isinstance(obj, h5py.Dataset) and obj.shape else ()


def _directory(f: h5py.File, path: Path, size: int
               ) -> tuple[dict[str, tuple[tuple[int, ...], str]], dict[str, Any]]:
    """Variable name -> (MATLAB shape, class), and the small metadata variables' values."""
    directory: dict[str, tuple[tuple[int, ...], str]] = {}
    values: dict[str, Any] = {}
    for name in f:
        if name.startswith("#"):
            continue
        try:
            check_link(f, name, path, name)
            obj = f[name]
            if not isinstance(obj, (h5py.Dataset, h5py.Group)):
                raise RecordError(f"is an HDF5 {type(obj).__name__}", source=path, field=name,
                                  expected="a MATLAB variable (an HDF5 dataset or group)")
            cls = _class(obj)
            directory[name] = (_shape(obj), cls)
            if name == "truth":
                continue
            if isinstance(obj, h5py.Dataset):
                check_dataset(obj, path, name)
            if name in CHANNELS:
                if isinstance(obj, h5py.Dataset):
                    _check_storage(obj, size, path, f"channels/{name}")
                continue
            if isinstance(obj, h5py.Group):
                check_tree(obj, path, name)
                values[name] = _value(obj)
            elif math.prod(obj.shape) <= _SMALL:
                values[name] = _value(obj)
        except RecordError:
            raise
        except (*_H5_ERRORS, OverflowError) as exc:
            raise RecordError(f"cannot read the variable: {type(exc).__name__}: {exc}",
                              source=path, field=name,
                              expected="a MATLAB variable of a numeric, char, logical "
                              "or struct class") from exc
    return directory, values


def read(path: Path) -> Record:
    """Open a MAT v7.3 record: variable directory and metadata now, samples on demand."""
    path = Path(path)
    size = path.stat().st_size
    check_global_heaps(path)  # before HDF5 reads a string: it can loop on a damaged heap
    with _open(path) as f:
        try:
            directory, values = _directory(f, path, size)
        except RecordError:
            raise
        except (*_H5_ERRORS, OverflowError) as exc:
            raise RecordError(f"cannot read the MAT v7.3 structure (corrupt file?): "
                              f"{type(exc).__name__}: {exc}", source=path, field="file",
                              expected="a complete MAT v7.3 file") from exc
    return assemble(path, "mat73", directory, values, Mat73Backend(str(path)))


# --- writer ------------------------------------------------------------------------------
def _put(parent: h5py.Group, name: str, value: Any) -> None:
    if isinstance(value, dict):
        grp = parent.create_group(name)
        grp.attrs["MATLAB_class"] = np.bytes_("struct")
        fields = list(value)
        vlen = h5py.vlen_dtype(np.dtype("S1"))
        names = np.empty(len(fields), dtype=object)
        for i, fld in enumerate(fields):
            names[i] = np.array(list(fld), dtype="S1")
        grp.attrs.create("MATLAB_fields", names, dtype=vlen)
        for k, v in value.items():
            _put(grp, k, v)
        return
    if isinstance(value, str):
        codes = np.array([ord(c) for c in value], dtype=np.uint16).reshape(-1, 1)
        ds = parent.create_dataset(name, data=codes if codes.size else np.zeros(2, np.uint64))
        ds.attrs["MATLAB_class"] = np.bytes_("char")
        ds.attrs["MATLAB_int_decode"] = np.int32(2)
        if not codes.size:
            ds.attrs["MATLAB_empty"] = np.uint8(1)
        return
    arr = np.asarray(value)
    cls = {"f8": "double", "f4": "single", "b1": "logical"}.get(arr.dtype.str[1:],
                                                                arr.dtype.name)
    if arr.dtype == bool:
        arr = arr.astype(np.uint8)
    arr = arr.reshape(1, -1) if arr.ndim <= 1 else arr.T  # MATLAB n x 1 -> HDF5 (1, n)
    kw: dict[str, Any] = {}
    if arr.size > 1024:
        kw = {"chunks": (1, min(arr.shape[1], 65536)), "compression": "gzip",
              "compression_opts": 4, "shuffle": True}
    ds = parent.create_dataset(name, data=arr, **kw)
    ds.attrs["MATLAB_class"] = np.bytes_(cls)
    if cls == "logical":
        ds.attrs["MATLAB_int_decode"] = np.int32(1)


def _header() -> bytes:
    now = _dt.datetime.now(_dt.UTC).strftime("%a %b %d %H:%M:%S %Y")
    text = f"MATLAB 7.3 MAT-file, Platform: rubexp, Created on: {now} HDF5 schema 1.00 ."
    return text.encode("ascii").ljust(116, b" ") + b" " * 8 + b"\x00\x02" + b"IM"


def write(record: Record, path: Path) -> None:
    """Write ``record`` as a MAT v7.3 file atomically."""
    path = Path(path)
    truth = record.truth()
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w", userblock_size=512) as f:
            for k, v in record_root_attrs(record).items():
                _put(f, k, v)
            for name in CHANNELS:
                if name not in record.channels:
                    continue
                info = record.channels[name]
                _put(f, name, record.raw(name))
                _put(f, f"units_{name}", info.units)
                _put(f, f"scale_{name}", float(info.scale))
                _put(f, f"offset_{name}", float(info.offset))
            if truth is not None:
                t: dict[str, Any] = {k: np.asarray(v) for k, v in truth.arrays.items()}
                attrs = {k: to_python(v) for k, v in truth.attrs.items() if v is not None}
                if attrs:
                    t["attrs"] = attrs
                t["regimes"] = ",".join(REGIMES)
                _put(f, "truth", t)
        with open(tmp, "r+b") as fh:
            fh.write(_header())

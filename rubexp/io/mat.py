"""The MATLAB record layout (``.mat``): v5 through scipy.io, v7.3 through h5py (:mod:`.mat73`).

Variables: one vector per channel (``n x 1`` or ``1 x n``, any real class), the scalars
``sample_rate_hz`` and ``stator_present``, optional ``nominal_speed_hz``, ``start_time``,
``description``; units as char variables ``units_<channel>`` or a struct ``units`` with a
field per channel; optional scale and offset as ``scale_<channel>`` / ``offset_<channel>``
scalars or structs ``scale`` / ``offset`` (an extension of the record format). Other small
numeric or char variables are kept in ``Record.extra``.

rubexp's writer stores the simulator's truth in a struct ``truth``: one field per per-sample
array, a sub-struct ``attrs`` with the scalars, a char field ``regimes`` with the regime
code names joined by commas and a char field ``logical`` naming the boolean arrays (MAT v5
stores them as uint8). Readers ignore it as record data.

Opening reads the variable directory (``whosmat``) and the small metadata variables only;
each channel is loaded when asked for. MAT v5 cannot be read in slices: a segment of a long
record (:meth:`rubexp.record.Record.slice`) loads its whole channel and keeps the slice (MAT
v7.3 and HDF5 records are read segment by segment).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.io

from rubexp._validate import RecordError
from rubexp.atomic import atomic_path
from rubexp.io._common import ChannelMeta, build_record, record_root_attrs, to_python
from rubexp.record import CHANNELS, REGIMES, Record, Truth

__all__ = ["MatBackend", "sniff", "read", "write", "mat_version", "assemble", "truth_from_dict"]

#: MATLAB classes and the numpy dtype they store.
MATLAB_CLASSES: dict[str, str] = {
    "double": "float64", "single": "float32", "int8": "int8", "uint8": "uint8",
    "int16": "int16", "uint16": "uint16", "int32": "int32", "uint32": "uint32",
    "int64": "int64", "uint64": "uint64", "logical": "bool",
}
#: Variables larger than this many elements are not loaded as metadata.
_SMALL = 4096
#: Most samples a MAT v5 channel may hold: it is read whole (and inflated whole, when
#: compressed) for every stretch of it analysed, so 16 Mi samples (128 MiB in SI float64,
#: 70 min at 4 kHz) keep a run's memory bounded whatever its directory declares; longer
#: records belong in MAT v7.3 or HDF5, which are read segment by segment.
MAX_V5_CHANNEL_SAMPLES = 16 * 1024 * 1024


def mat_version(path: Path) -> str | None:
    """``"5"`` or ``"7.3"`` from the MAT-file's text header, or None when it is not one."""
    with open(path, "rb") as f:
        head = f.read(128)
    if not head.startswith(b"MATLAB"):
        return None
    return "7.3" if head[7:10] == b"7.3" else "5"


def sniff(path: Path) -> bool:
    """A MAT-file (v5 or v7.3 text header)."""
    return mat_version(path) is not None


def _vector_shape(shape: tuple[int, ...]) -> tuple[int, ...]:
    if len(shape) == 2 and 1 in shape:
        return (max(shape),) if min(shape) == 1 else (0,)
    return tuple(shape)


def _struct_get(values: Mapping[str, Any], table: str, name: str) -> Any:
    if f"{table}_{name}" in values:
        return values[f"{table}_{name}"]
    tab = values.get(table)
    if isinstance(tab, Mapping):
        return tab.get(name)
    return None


def assemble(
    path: Path,
    fmt: str,
    directory: Mapping[str, tuple[tuple[int, ...], str]],
    values: Mapping[str, Any],
    backend: Any,
) -> Record:
    """Build the record of a MAT-file from its variable directory and metadata values.

    Parameters
    ----------
    directory : Mapping
        Variable name -> (MATLAB shape, MATLAB class) for every variable.
    values : Mapping
        The small (metadata) variables, loaded as Python values (structs as dicts).
    """
    metas: dict[str, ChannelMeta] = {}
    for name in CHANNELS:
        if name not in directory:
            continue
        shape, cls = directory[name]
        if cls not in MATLAB_CLASSES:
            raise RecordError(f"is a MATLAB {cls}", source=path, field=f"channels/{name}",
                              expected="a numeric vector")
        metas[name] = ChannelMeta(_vector_shape(tuple(shape)), np.dtype(MATLAB_CLASSES[cls]),
                                  _struct_get(values, "units", name),
                                  _struct_get(values, "scale", name),
                                  _struct_get(values, "offset", name))
    taken = set(CHANNELS) | {"units", "scale", "offset", "truth"}
    taken |= {f"{t}_{c}" for t in ("units", "scale", "offset") for c in CHANNELS}
    attrs = {k: to_python(v) for k, v in values.items() if k not in taken}
    attrs = {k: v for k, v in attrs.items() if not isinstance(v, (dict, np.ndarray))
             or k in ("sample_rate_hz", "stator_present")}
    return build_record(path, fmt, attrs, metas, backend)


def truth_from_dict(d: Mapping[str, Any]) -> Truth:
    """A :class:`Truth` from the ``truth`` struct loaded as a dict."""
    arrays = {k: np.atleast_1d(np.asarray(v)).ravel() for k, v in d.items()
              if k not in ("attrs", "regimes", "logical")}
    logical = d.get("logical")
    for k in (logical.split(",") if isinstance(logical, str) and logical else []):
        if k in arrays:
            arrays[k] = arrays[k].astype(bool)
    attrs = {k: to_python(v) for k, v in dict(d.get("attrs", {}) or {}).items()}
    names = d.get("regimes")
    if isinstance(names, str) and "regime" in arrays:
        names_l = names.split(",")
        if names_l != list(REGIMES):
            lut = np.array([REGIMES.index(n) if n in REGIMES else -1 for n in names_l])
            arrays["regime"] = lut[arrays["regime"].astype(int)]
    return Truth(arrays=arrays, attrs=attrs)


def _load(path: Path, names: list[str]) -> dict[str, Any]:
    try:
        return scipy.io.loadmat(path, variable_names=names, simplify_cells=True)
    except Exception as exc:  # scipy raises many kinds on corrupt files
        raise RecordError(f"cannot read MAT v5 variables {names}: {exc}", source=path,
                          field=names[0] if len(names) == 1 else "file") from exc


@dataclass(frozen=True)
class MatBackend:
    """Samples of a MAT v5 record, loaded variable by variable (picklable)."""

    path: str

    def read_channel(self, name: str) -> np.ndarray:
        path = Path(self.path)
        try:
            value = scipy.io.loadmat(path, variable_names=[name])[name]
        except Exception as exc:
            raise RecordError(f"cannot read samples: {exc}", source=path,
                              field=f"channels/{name}") from exc
        return np.asarray(value).ravel()

    def read_truth(self) -> Truth | None:
        d = _load(Path(self.path), ["truth"]).get("truth")
        return None if d is None else truth_from_dict(d)


def read(path: Path) -> Record:
    """Open a MAT-file record (v5 here, v7.3 handed to :mod:`rubexp.io.mat73`)."""
    path = Path(path)
    version = mat_version(path)
    if version == "7.3":
        from rubexp.io import mat73

        return mat73.read(path)
    if version is None:
        raise RecordError("not a MAT-file (no MATLAB header)", source=path, field="file",
                          expected="a MAT v5 or v7.3 file")
    try:
        who = scipy.io.whosmat(path)
    except Exception as exc:
        raise RecordError(f"cannot read the MAT-file's variables (truncated or corrupt?): "
                          f"{exc}", source=path, field="file",
                          expected="a complete MAT-file") from exc
    directory = {name: (tuple(shape), cls) for name, shape, cls in who}
    for name, (shape, _cls) in directory.items():
        if name in CHANNELS and int(np.prod(shape)) > MAX_V5_CHANNEL_SAMPLES:
            raise RecordError(f"holds {int(np.prod(shape))} samples, which MAT v5 can only "
                              f"read whole (at most {MAX_V5_CHANNEL_SAMPLES})", source=path,
                              field=f"channels/{name}",
                              expected="a long record saved as MAT v7.3 (save -v7.3) or "
                                       "HDF5, read segment by segment")
    small = [n for n, (shape, cls) in directory.items()
             if n not in CHANNELS and n != "truth" and int(np.prod(shape)) <= _SMALL]
    values = _load(path, small) if small else {}
    values = {k: v for k, v in values.items() if not k.startswith("__")}
    return assemble(path, "mat", directory, values, MatBackend(str(path)))


def write(record: Record, path: Path) -> None:
    """Write ``record`` as a MAT v5 file (compressed) atomically."""
    path = Path(path)
    out: dict[str, Any] = {}
    for k, v in record_root_attrs(record).items():
        out[k] = v
    for name in CHANNELS:
        if name not in record.channels:
            continue
        info = record.channels[name]
        out[name] = record.raw(name).reshape(-1, 1)
        out[f"units_{name}"] = info.units
        out[f"scale_{name}"] = float(info.scale)
        out[f"offset_{name}"] = float(info.offset)
    truth = record.truth()
    if truth is not None:
        t: dict[str, Any] = {k: np.asarray(v).reshape(-1, 1) for k, v in truth.arrays.items()}
        attrs = {k: to_python(v) for k, v in truth.attrs.items() if v is not None}
        if attrs:
            t["attrs"] = attrs
        t["regimes"] = ",".join(REGIMES)
        t["logical"] = ",".join(k for k, v in truth.arrays.items()
                                if np.asarray(v).dtype == bool)
        out["truth"] = t
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        scipy.io.savemat(f, out, do_compression=True, oned_as="column")

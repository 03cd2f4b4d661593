"""What every reader and writer shares: metadata validation, value conversion, file checks.

Each reader gathers the root attributes and per-channel metadata of its layout into plain
Python values and hands them to :func:`build_record`, so all layouts are checked by the same
rules and give the same errors (``<file>: <field>: <problem> (expected ...)``).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import os
from collections.abc import Iterator, Mapping
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rubexp._validate import RecordError, check_number
from rubexp.io._names import FOLDER_SIDECAR, FORMAT_VERSIONS, ROOT_KEYS
from rubexp.record import (
    CHANNELS,
    REQUIRED_CHANNELS,
    UNITS_TO_SI,
    Backend,
    ChannelInfo,
    Record,
    channel_kind,
)
from rubexp.sensors import ChannelSpec, SensorMap, resolve_channel

__all__ = [
    "ROOT_KEYS", "FOLDER_SIDECAR", "ChannelMeta", "build_record", "to_python", "check_file",
    "record_root_attrs", "using_sensors",
]

@dataclass(frozen=True)
class ChannelMeta:
    """One channel as a reader found it, before validation.

    Attributes
    ----------
    shape : tuple of int
        Shape of the stored vector (readers flatten MATLAB's n x 1 / 1 x n first).
    dtype : numpy dtype
        Stored dtype.
    units, scale, offset : Any
        As found in the file (None when absent; scale and offset then default to 1 and 0).
    """

    shape: tuple[int, ...]
    dtype: np.dtype
    units: Any = None
    scale: Any = None
    offset: Any = None


def to_python(value: Any) -> Any:
    """Convert a value read from a file (numpy scalar, bytes, 0-d / 1-element array) to Python."""
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "SU" and value.size == 1:
            return to_python(value.reshape(-1)[0])
        if value.dtype.kind == "O" and value.size == 1:
            return to_python(value.reshape(-1)[0])
        if value.size == 1 and value.dtype.kind in "biuf":
            return to_python(value.reshape(-1)[0])
        if value.dtype.kind in "SUO":
            return [to_python(v) for v in value.reshape(-1)]
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.str_):
        return str(value)
    return value


def check_file(path: Path) -> None:
    """Refuse a missing, unreadable or empty file with a RecordError naming it.

    A symbolic link is followed (its target may lie outside the run directory); a link whose
    target is missing, or a loop of links, is refused naming the link.
    """
    if path.is_symlink() and not path.exists():
        try:
            target = os.readlink(path)
        except OSError:  # pragma: no cover - the link vanished meanwhile
            target = "?"
        raise RecordError(f"broken symbolic link: its target {target!r} does not exist (or "
                          "the links loop)", source=path, field="file",
                          expected="a link to an existing record file")
    if not path.exists():
        raise RecordError("no such file", source=path, field="file")
    if not path.is_file():
        raise RecordError("not a regular file", source=path, field="file")
    try:
        size = path.stat().st_size
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise RecordError(f"cannot open: {exc.strerror or exc}", source=path, field="file",
                          expected="a readable file") from exc
    if size == 0:
        raise RecordError("empty file (0 bytes)", source=path, field="file",
                          expected="a record in one of the layouts of the record format")


def _as_bool(value: Any, source: str) -> bool:
    value = to_python(value)
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, float)) and value in (0, 1):
        return bool(value)
    if isinstance(value, str) and value.lower() in ("true", "false"):
        return value.lower() == "true"
    raise RecordError(f"got {value!r}", source=source, field="stator_present",
                      expected="a bool (true/false or 1/0)")


def _as_float(value: Any, field: str, source: str, *, positive: bool = False,
              nonnegative: bool = False) -> float:
    return check_number(to_python(value), field, source=source, error=RecordError,
                        positive=positive, nonnegative=nonnegative)


def _as_str(value: Any, field: str, source: str) -> str:
    value = to_python(value)
    if not isinstance(value, str):
        raise RecordError(f"got {type(value).__name__} {value!r}", source=source, field=field,
                          expected="a string")
    return value


#: The sensor tables of the rig whose run is being read (set by :func:`using_sensors` around a
#: reader that names channels as the record format does: HDF5, MATLAB, TDMS), so that
#: rig.toml's ``[units]`` and ``[sensitivity]`` apply to every layout.
_SENSORS: ContextVar[tuple[SensorMap, str] | None] = ContextVar("rubexp_sensors", default=None)


@contextlib.contextmanager
def using_sensors(sensors: SensorMap | None, rig_source: str) -> Iterator[None]:
    """While inside, :func:`build_record` applies ``sensors`` (units where the file states
    none, volts through their sensitivity; a file stating other units is refused)."""
    token = _SENSORS.set((sensors, rig_source) if sensors else None)
    try:
        yield
    finally:
        _SENSORS.reset(token)


def _sensor_spec(name: str) -> tuple[ChannelSpec, str]:
    found = _SENSORS.get()
    return (ChannelSpec(), "rig.toml") if found is None else (found[0].spec(name), found[1])


def build_record(
    source: str | Path,
    fmt: str,
    attrs: Mapping[str, Any],
    channels: Mapping[str, ChannelMeta],
    backend: Backend,
) -> Record:
    """Validate a layout's metadata and build the lazy :class:`Record`.

    Parameters
    ----------
    source : str or Path
        The file, named in every error.
    fmt : str
        Layout name stored in ``Record.format``.
    attrs : Mapping
        Root attributes as found (``sample_rate_hz``, ``stator_present``, optional
        ``nominal_speed_hz``, ``start_time``, ``description``, ``rubexp_format``,
        ``format_version`` and any extra keys, which are kept in ``Record.extra``).
    channels : Mapping[str, ChannelMeta]
        The channels the file holds, by name (names outside :data:`CHANNELS` are refused).
    backend : Backend
        Where the samples come from.

    Raises
    ------
    RecordError
        On a missing or bad attribute or channel, naming the file and the field.
    """
    src = str(source)
    if "rubexp_format" in attrs and to_python(attrs["rubexp_format"]) != "record":
        raise RecordError(f"is {to_python(attrs['rubexp_format'])!r}", source=src,
                          field="rubexp_format", expected="'record'")
    if "format_version" in attrs:
        version = to_python(attrs["format_version"])
        if isinstance(version, float) and version.is_integer():
            version = int(version)
        if version not in FORMAT_VERSIONS:
            raise RecordError(f"unsupported version {version!r}", source=src,
                              field="format_version",
                              expected="one of " + ", ".join(map(str, FORMAT_VERSIONS)))
    if "sample_rate_hz" not in attrs:
        raise RecordError("missing attribute", source=src, field="sample_rate_hz",
                          expected="the sampling rate in Hz (> 0)")
    fs = _as_float(attrs["sample_rate_hz"], "sample_rate_hz", src, positive=True)
    if "stator_present" not in attrs:
        raise RecordError("missing attribute", source=src, field="stator_present",
                          expected="a bool")
    stator = _as_bool(attrs["stator_present"], src)
    speed = attrs.get("nominal_speed_hz")
    speed = None if speed is None else _as_float(speed, "nominal_speed_hz", src,
                                                 nonnegative=True)
    start = attrs.get("start_time")
    if start is not None:
        start = _as_str(start, "start_time", src)
        try:
            _dt.datetime.fromisoformat(start)
        except ValueError as exc:
            raise RecordError(f"not an ISO 8601 time: {start!r}", source=src,
                              field="start_time",
                              expected="e.g. '2024-05-01T12:00:00'") from exc
    desc = attrs.get("description")
    desc = None if desc is None else _as_str(desc, "description", src)

    for name in channels:
        if name not in CHANNELS:
            raise RecordError("unknown channel", source=src, field=f"channels/{name}",
                              expected="one of " + ", ".join(CHANNELS))
    for name in REQUIRED_CHANNELS:
        if name not in channels:
            raise RecordError("missing channel", source=src, field=f"channels/{name}",
                              expected="both proximeters, prox_x and prox_y (the rotor "
                              "orbit; the gear is optional)")
    if stator and not ("acc_x" in channels or "acc_y" in channels):
        raise RecordError("missing channels acc_x and acc_y", source=src,
                          field="channels/acc_x", expected="at least one accelerometer "
                          "where stator_present is true (the stator's motion)")
    infos: dict[str, ChannelInfo] = {}
    lengths: dict[str, int] = {}
    for name in CHANNELS:
        if name not in channels:
            continue
        meta = channels[name]
        fld = f"channels/{name}"
        if len(meta.shape) != 1:
            raise RecordError(f"has shape {meta.shape}", source=src, field=fld,
                              expected="one dimension (a vector)")
        if meta.dtype.kind not in "biuf":
            raise RecordError(f"has dtype {meta.dtype}", source=src, field=fld,
                              expected="a real dtype (float or integer counts)")
        if meta.shape[0] < 1:
            raise RecordError("has no samples", source=src, field=fld,
                              expected="at least one sample")
        lengths[name] = int(meta.shape[0])
        spec, rig_src = _sensor_spec(name)
        given = meta.units if meta.units is not None else spec.units
        if given is None:
            raise RecordError("missing units", source=src, field=f"{fld}.units",
                              expected=" or ".join(UNITS_TO_SI[channel_kind(name)]))
        units = _as_str(given, f"{fld}.units", src).strip()
        if meta.units is not None and spec.units is not None and units != spec.units:
            raise RecordError(f"units {units!r} here but {spec.units!r} in {rig_src}",
                              source=src, field=f"{fld}.units",
                              expected="one statement of the units (or the same in both)")
        scale = 1.0 if meta.scale is None else _as_float(meta.scale, f"{fld}.scale", src)
        if scale == 0:
            raise RecordError("must not be 0", source=src, field=f"{fld}.scale")
        offset = 0.0 if meta.offset is None else _as_float(meta.offset, f"{fld}.offset", src)
        try:
            # another spelling of a unit (um as "µm", mils) or volts through rig.toml's
            # sensitivity: the record format's unit, scaled
            units, scale, offset = resolve_channel(
                name, units, scale, offset, spec.sensitivity,
                sensitivity_key=f"[sensitivity] {name} in {rig_src}")
        except ValueError as exc:
            raise RecordError(str(exc), source=src, field=f"{fld}.units") from None
        infos[name] = ChannelInfo(name, units, scale, offset)
    if len(set(lengths.values())) > 1:
        first = next(iter(lengths))
        odd = next(k for k, v in lengths.items() if v != lengths[first])
        raise RecordError(f"has {lengths[odd]} samples but {first} has {lengths[first]}",
                          source=src, field=f"channels/{odd}",
                          expected="all channels the same length")
    extra = {k: to_python(v) for k, v in attrs.items() if k not in ROOT_KEYS}
    return Record(source=src, sample_rate_hz=fs, n_samples=next(iter(lengths.values())),
                  stator_present=stator, channels=infos, backend=backend,
                  nominal_speed_hz=speed, start_time=start, description=desc, format=fmt,
                  extra=extra)


def record_root_attrs(record: Record) -> dict[str, Any]:
    """The root attributes a writer stores for ``record`` (format's, then ``extra``)."""
    attrs: dict[str, Any] = {
        "rubexp_format": "record", "format_version": 1,
        "sample_rate_hz": float(record.sample_rate_hz),
        "stator_present": bool(record.stator_present),
    }
    if record.nominal_speed_hz is not None:
        attrs["nominal_speed_hz"] = float(record.nominal_speed_hz)
    if record.start_time is not None:
        attrs["start_time"] = record.start_time
    if record.description is not None:
        attrs["description"] = record.description
    for k, v in record.extra.items():
        if k in attrs:
            raise RecordError("extra attribute shadows a format attribute",
                              source=record.source, field=f"extra/{k}")
        attrs[k] = to_python(v)
    return attrs

"""The CSV record layout: ``<stem>.csv`` (``time_s`` + channel columns) and ``<stem>.toml``.

The ``.toml`` holds the root attributes as keys, a ``[units]`` table and optional ``[scale]``
and ``[offset]`` tables. rubexp's writer adds two optional tables other tools need not write:
``[dtype]`` (stored dtype per channel, so integer counts read back as, e.g., int16) and
``[truth]`` (the simulator's scalar truth plus ``regimes``, the regime code names), with the
per-sample truth arrays in ``<stem>.truth.csv``. Any other root key or table is kept in
``Record.extra``.

Opening reads the ``.toml``, the header row and the ``time_s`` column (the CSV's only source of
length and sample rate), and checks the time steps; channel columns are parsed when read.
A CSV cannot be read in slices: a segment of a long record (:meth:`rubexp.record.Record.slice`)
parses its whole column and keeps the slice, so a long CSV record's peak memory holds one
channel whole (convert long records to HDF5, which is read segment by segment).
A folder's ``sidecar.toml`` holds what every CSV of it shares (a record's own ``.toml``, then
optional, overrides it key by key); ``stator_present`` defaults to the folder (``records/``
true, ``baseline/`` false). rig.toml's ``[channels]`` names the columns (``prox_x = "DX1"``,
``time_s = "Time"``), its ``[units]`` and ``[sensitivity]`` the units where the sidecars give
none and volts' sensitivities (:mod:`rubexp.sensors`); every problem of the sidecars and the
header is reported at once.
Both files may start with a UTF-8 byte-order mark; header names may be quoted and have spaces
around them (``time_s, prox_x, ...``). Columns other than ``time_s`` and the channels are
ignored; a missing channel column is named together with the header's unknown columns (a
renamed column is usually the cause).
Time rule: every ``time_s[k]`` must lie within a quarter step of ``time_s[0] + k / fs`` with
``fs`` the ``.toml``'s ``sample_rate_hz``. This tolerates times printed with few decimals and
catches a dropped or repeated sample, a jittered clock and a sample rate that disagrees with
the time column by more than a quarter step over the record.
"""

from __future__ import annotations

import csv as _csv
import datetime as _dt
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rubexp._toml import dumps_toml
from rubexp._validate import RecordError, combine_errors
from rubexp.atomic import atomic_path
from rubexp.io._common import (
    FOLDER_SIDECAR,
    ChannelMeta,
    build_record,
    record_root_attrs,
    to_python,
)
from rubexp.io.preflight import sidecar_problems
from rubexp.record import CHANNELS, REGIMES, REQUIRED_CHANNELS, Record, Truth
from rubexp.sensors import SensorMap, resolve_channel

__all__ = ["CSVBackend", "sniff", "read", "write", "sidecar_path", "truth_path",
           "TIME_TOLERANCE_STEPS", "FOLDER_SIDECAR", "folder_sidecar_path"]

#: Largest allowed departure of a sample time from the uniform grid, in sample steps.
TIME_TOLERANCE_STEPS = 0.25
_TABLES = ("units", "scale", "offset", "dtype", "truth")
#: ``stator_present`` of a record whose sidecars do not say, by the run folder it lies in.
_FOLDER_STATOR = {"records": True, "baseline": False}


def sidecar_path(path: Path) -> Path:
    """The ``.toml`` beside a ``.csv`` record."""
    return Path(path).with_suffix(".toml")


def truth_path(path: Path) -> Path:
    """Where rubexp's writer puts the per-sample truth of a CSV record."""
    p = Path(path)
    return p.with_name(p.stem + ".truth.csv")


#: Bytes the header row may take: the first line is read from this prefix, never further (a
#: file without a newline would otherwise be read whole as its "first line"); the format's
#: header (time_s and five channels) takes under 100 bytes, this allows hundreds of columns.
HEADER_MAX_BYTES = 64 * 1024


def _header(path: Path) -> list[str]:
    """The header row's names: BOM, quotes and spaces around each name removed.

    Raises
    ------
    RecordError
        When the first :data:`HEADER_MAX_BYTES` bytes hold no line end (and the file goes on).
    """
    with open(path, "rb") as f:
        head = f.read(HEADER_MAX_BYTES + 1)
    end = head.find(b"\n")
    if end < 0 and len(head) > HEADER_MAX_BYTES:
        raise RecordError(f"no line end in the first {HEADER_MAX_BYTES // 1024} KiB: not a CSV "
                          "with a header row", source=path, field="header",
                          expected="a first line naming time_s and the channels")
    line = head[: end if end >= 0 else len(head)].decode("utf-8", errors="replace")
    row = next(_csv.reader([line.rstrip("\r").lstrip("\ufeff")]), [])
    return [c.strip().strip("\ufeff") for c in row]


def sniff(path: Path) -> bool:
    """A text file whose first row names ``time_s`` and channel columns."""
    with open(path, "rb") as f:
        head = f.read(4096)
    if b"\x00" in head:
        return False
    cols = _header(path)
    return "time_s" in cols and any(c in CHANNELS for c in cols)


def _parse_toml(side: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(side.read_text(encoding="utf-8-sig"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise RecordError(f"not valid TOML: {exc}", source=side, field="file") from exc
    except OSError as exc:
        raise RecordError(f"cannot read: {exc.strerror or exc}", source=side,
                          field="file") from exc


def folder_sidecar_path(path: Path) -> Path:
    """The folder's sidecar, :data:`FOLDER_SIDECAR`, beside a ``.csv`` record."""
    return Path(path).with_name(FOLDER_SIDECAR)


def _load_toml(path: Path) -> dict[str, Any]:
    """The record's metadata: the folder's ``sidecar.toml`` (when there is one), overridden
    key by key (tables merged) by the record's own ``.toml`` (required without the former)."""
    side, folder = sidecar_path(path), folder_sidecar_path(path)
    has_own, has_folder = side.is_file(), folder.is_file() and folder != side
    if not has_own and not has_folder:
        raise RecordError("missing metadata file", source=side, field="file",
                          expected=f"a .toml of the same stem beside {Path(path).name}, or "
                          f"one {FOLDER_SIDECAR} for the whole folder")
    meta: dict[str, Any] = _parse_toml(folder) if has_folder else {}
    for key, value in (_parse_toml(side) if has_own else {}).items():
        if isinstance(value, dict) and isinstance(meta.get(key), dict):
            meta[key] = {**meta[key], **value}
        else:
            meta[key] = value
    if "stator_present" not in meta and Path(path).parent.name in _FOLDER_STATOR:
        # records/ holds records with the stator in place, baseline/ stator-free ones
        meta["stator_present"] = _FOLDER_STATOR[Path(path).parent.name]
    return meta


def _metadata_source(path: Path) -> Path:
    """The file to name for a metadata problem: the record's .toml, else the folder's."""
    side = sidecar_path(path)
    return side if side.is_file() else folder_sidecar_path(path)


def _read_column(path: Path, name: str) -> np.ndarray:
    """Column ``name`` of the CSV (found by its position in the cleaned header)."""
    cols = _header(path)
    if name not in cols:
        raise RecordError("no such column in the header", source=path, field=name,
                          expected=f"a column {name!r}")
    try:
        col = pd.read_csv(path, usecols=[cols.index(name)], skipinitialspace=True,
                          encoding="utf-8").iloc[:, 0]
    except (ValueError, pd.errors.ParserError, UnicodeDecodeError, IndexError) as exc:
        raise RecordError(f"cannot parse column: {exc}", source=path, field=name) from exc
    if col.size == 0:
        return np.zeros(0)
    if not pd.api.types.is_numeric_dtype(col.dtype):
        num = pd.to_numeric(col, errors="coerce")
        bad_rows = np.flatnonzero((num.isna() & col.notna()).to_numpy())
        first = int(bad_rows[0]) if bad_rows.size else 0
        raise RecordError(f"non-numeric value {col.iloc[first]!r} at line {first + 2}",
                          source=path, field=name, expected="numbers")
    return col.to_numpy()


def _data_commas(path: Path) -> int | None:
    """Commas after the header row (None when there is no line end), read in pieces of
    1 MiB so that memory does not follow the file."""
    count, seen_header = 0, False
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            if not seen_header:
                end = block.find(b"\n")
                if end < 0:
                    continue
                block, seen_header = block[end + 1:], True
            count += block.count(b",")
    return count if seen_header else None


def _check_row_widths(path: Path, n_cols: int, n_rows: int) -> None:
    """Refuse a row with more or fewer cells than the header.

    Parsing single columns does not see a row's width, so the cells are counted: the data
    rows hold ``n_rows * (n_cols - 1)`` commas when every row is as wide as the header (one
    pass over the bytes); only when they do not is the first odd row looked for.
    """
    if _data_commas(path) in (None, n_rows * (n_cols - 1)):
        return
    with open(path, encoding="utf-8", errors="replace", newline="") as f:
        next(f)
        for i, line in enumerate(f, start=2):
            if not line.strip():
                continue
            width = len(next(_csv.reader([line]), []))
            if width != n_cols:
                raise RecordError(f"line {i} has {width} cells but the header {n_cols}",
                                  source=path, field="rows",
                                  expected="one cell per header column on every row")


def _check_time(path: Path, time_s: np.ndarray, fs: float) -> None:
    n = time_s.shape[0]
    if not np.isfinite(time_s).all():
        i = int(np.flatnonzero(~np.isfinite(time_s))[0])
        raise RecordError(f"non-finite time at line {i + 2}", source=path, field="time_s",
                          expected="finite, uniformly spaced times")
    if n < 2:
        return
    steps = np.diff(time_s)
    if (steps <= 0).any():
        i = int(np.flatnonzero(steps <= 0)[0])
        raise RecordError(f"time does not increase at line {i + 3} ({time_s[i + 1]!r} after "
                          f"{time_s[i]!r})", source=path, field="time_s",
                          expected="strictly increasing, uniform steps")
    dt = 1.0 / fs
    resid = time_s - time_s[0] - np.arange(n) * dt
    if np.abs(resid).max() <= TIME_TOLERANCE_STEPS * dt:
        return
    median = float(np.median(steps))
    jump = np.abs(steps - median) > TIME_TOLERANCE_STEPS * median
    if not jump.any():
        fs_csv = (n - 1) / float(time_s[-1] - time_s[0])
        raise RecordError(f"the .toml says {fs:.6g} Hz but the time_s steps give "
                          f"{fs_csv:.6g} Hz", source=path, field="sample_rate_hz",
                          expected="the sample rate of the time column")
    i = int(np.flatnonzero(jump)[0])
    raise RecordError(f"non-uniform time steps: step {steps[i]:.6g} s at line {i + 3} "
                      f"(typical step {median:.6g} s)", source=path, field="time_s",
                      expected=f"uniform steps of 1/sample_rate_hz = {dt:.6g} s")


@dataclass(frozen=True)
class CSVBackend:
    """Samples of a CSV record, parsed column by column on demand (picklable)."""

    path: str
    dtypes: tuple[tuple[str, str], ...] = ()
    #: channel -> its column in the file, where rig.toml's ``[channels]`` renames it
    columns: tuple[tuple[str, str], ...] = ()

    def read_channel(self, name: str) -> np.ndarray:
        path = Path(self.path)
        col = _read_column(path, dict(self.columns).get(name, name))
        want = dict(self.dtypes).get(name)
        if want is not None and np.dtype(want) != col.dtype:
            dt = np.dtype(want)
            if dt.kind in "iu" and col.size:
                info = np.iinfo(dt)
                if col.dtype.kind == "f" and not np.all(np.isfinite(col)):
                    raise RecordError("empty or non-finite cells in an integer channel",
                                      source=path, field=f"channels/{name}")
                if col.min() < info.min or col.max() > info.max or np.any(col != np.round(col)):
                    raise RecordError(f"values do not fit the declared dtype {dt}",
                                      source=path, field=f"channels/{name}")
            col = col.astype(dt)
        return col

    def read_truth(self) -> Truth | None:
        tpath = truth_path(Path(self.path))
        if not tpath.is_file():
            return None
        meta = _load_toml(Path(self.path)).get("truth", {})
        table = pd.read_csv(tpath)
        arrays = {c: table[c].to_numpy() for c in table.columns}
        names = meta.get("regimes")
        if names is not None and "regime" in arrays and list(names) != list(REGIMES):
            lut = np.array([REGIMES.index(n) if n in REGIMES else -1 for n in names])
            arrays["regime"] = lut[arrays["regime"].astype(int)]
        return Truth(arrays=arrays, attrs={k: v for k, v in meta.items() if k != "regimes"})


def _dtypes(meta: dict[str, Any], side: Path) -> dict[str, np.dtype]:
    """The ``[dtype]`` table, validated: channel -> a real numpy dtype."""
    out: dict[str, np.dtype] = {}
    for c, v in meta.get("dtype", {}).items():
        if c not in CHANNELS:
            raise RecordError("unknown channel", source=side, field=f"dtype.{c}",
                              expected="one of " + ", ".join(CHANNELS))
        try:
            if not isinstance(v, str):
                raise TypeError(type(v).__name__)
            dt = np.dtype(v)
        except TypeError as exc:
            raise RecordError(f"{v!r} is not a dtype", source=side, field=f"dtype.{c}",
                              expected="a numpy dtype name such as 'int16' or "
                              "'float64'") from exc
        if dt.kind not in "biuf":
            raise RecordError(f"{v!r} is not a real dtype", source=side, field=f"dtype.{c}",
                              expected="a float, integer or bool dtype")
        out[c] = dt
    return out


def _check_columns(path: Path, cols: list[str], meta: dict[str, Any],
                   sensors: SensorMap) -> list[RecordError]:
    """The header's problems: no time column, a repeated name, a missing channel (named with
    the header's unknown columns: a renamed column is usually the cause)."""
    problems: list[RecordError] = []
    time_col = sensors.column("time_s")
    if time_col not in cols:
        problems.append(RecordError(f"no {time_col} column in the header {cols!r}",
                                    source=path, field="time_s",
                                    expected="a header row with the time and the channels"
                                    + ("" if time_col != "time_s" else " (or [channels] "
                                       "time_s = \"<your column>\" in rig.toml)")))
    if len(set(cols)) != len(cols):
        dup = next(c for c in cols if cols.count(c) > 1)
        problems.append(RecordError("column appears twice in the header", source=path,
                                    field=dup))
    stator = meta.get("stator_present")
    mapped = {sensors.column(c): c for c in CHANNELS}
    missing = [c for c in REQUIRED_CHANNELS if sensors.column(c) not in cols]
    if stator is not False and not any(sensors.column(c) in cols for c in ("acc_x", "acc_y")):
        missing += ["acc_x", "acc_y"]
    if missing:
        known = set(mapped) | {time_col}
        unknown = [c for c in cols if c not in known]
        named = ", ".join(c if sensors.column(c) == c else f"{c} (column "
                          f"{sensors.column(c)!r})" for c in missing)
        hint = (f"; the header's unknown columns: {', '.join(map(repr, unknown))} (rig.toml's "
                "[channels] maps your column names, e.g. prox_x = \"DX1\")" if unknown
                else "")
        problems.append(RecordError(
            f"missing column(s) {named} in the header{hint}", source=path,
            field=f"channels/{missing[0]}", expected="a header row naming the time and the "
            "channels prox_x, prox_y" + (", acc_x and/or acc_y" if stator is not False else "")
            + " (gear optional)"))
    return problems


def _channel_metas(path: Path, side: Path, meta: dict[str, Any], cols: list[str],
                   n: int, dtypes: dict[str, np.dtype], sensors: SensorMap,
                   rig_source: str, problems: list[RecordError]) -> dict[str, ChannelMeta]:
    """Each channel the header holds, its units resolved to the record format's (the
    sidecars' ``[units]`` or rig.toml's, volts through rig.toml's ``[sensitivity]``)."""
    units = meta.get("units", {})
    scales, offsets = meta.get("scale", {}), meta.get("offset", {})
    metas: dict[str, ChannelMeta] = {}
    for c in CHANNELS:
        if sensors.column(c) not in cols:
            continue
        spec = sensors.spec(c)
        own = units.get(c)
        if own is not None and spec.units is not None and str(own).strip() != spec.units:
            problems.append(RecordError(
                f"units {own!r} here but {spec.units!r} in {rig_source}", source=side,
                field=f"units.{c}", expected="one statement of the units (or the same in "
                "both)"))
            continue
        given = own if own is not None else spec.units
        if given is None:
            metas[c] = ChannelMeta((n,), dtypes.get(c, np.dtype("float64")), None)
            continue
        scale, offset = scales.get(c), offsets.get(c)
        if not isinstance(given, str) or not all(
                v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))
                for v in (scale, offset)):
            # left to build_record, which names the bad value
            metas[c] = ChannelMeta((n,), dtypes.get(c, np.dtype("float64")), given, scale,
                                   offset)
            continue
        try:
            u, k, o = resolve_channel(c, given, 1.0 if scale is None else float(scale),
                                      0.0 if offset is None else float(offset),
                                      spec.sensitivity,
                                      sensitivity_key=f"[sensitivity] {c} in {rig_source}")
        except ValueError as exc:
            problems.append(RecordError(str(exc), source=side if own is not None
                                        else rig_source, field=f"channels/{c}.units"))
            continue
        metas[c] = ChannelMeta((n,), dtypes.get(c, np.dtype("float64")), u,
                               None if (scale is None and k == 1.0) else k,
                               None if (offset is None and o == 0.0) else o)
    return metas


def read(path: Path, *, sensors: SensorMap | None = None,
         rig_source: str = "rig.toml") -> Record:
    """Open a CSV record (its sidecars, header and time column); channels on demand.

    Parameters
    ----------
    path : Path
        The ``.csv``.
    sensors : SensorMap, optional
        rig.toml's column names, units and sensitivities (:attr:`rubexp.rig.Rig.sensors`).
    rig_source : str
        The rig file, named in messages about its tables.

    Raises
    ------
    RecordError
        Every problem of the sidecars and the header at once (one line each), then those of
        the time column.
    """
    path = Path(path)
    sensors = sensors or SensorMap()
    meta = _load_toml(path)
    side = _metadata_source(path)
    problems: list[RecordError] = []
    for tab in ("units", "scale", "offset", "dtype"):
        if tab in meta and not isinstance(meta[tab], dict):
            problems.append(RecordError(f"is a {type(meta[tab]).__name__}", source=side,
                                        field=tab, expected=f"a [{tab}] table"))
            meta.pop(tab)
    if "units" not in meta and not any(sensors.spec(c).units for c in CHANNELS):
        problems.append(RecordError("missing table", source=side, field="units",
                                    expected="a [units] table, e.g. prox_x = \"mm\" (or "
                                    "rig.toml's [units])"))
    problems += [e for e in sidecar_problems(meta, side, sensors)
                 if isinstance(e, RecordError)]
    try:
        dtypes = _dtypes(meta, side)
    except RecordError as exc:
        problems.append(exc)
        dtypes = {}
    cols = _header(path)
    problems += _check_columns(path, cols, meta, sensors)
    if problems:
        raise combine_errors(list(problems), one_line=True)
    time_s = _read_column(path, sensors.column("time_s")).astype(np.float64)
    n = int(time_s.shape[0])
    _check_row_widths(path, len(cols), n)
    attrs = {k: (v.isoformat() if isinstance(v, (_dt.datetime, _dt.date, _dt.time)) else v)
             for k, v in meta.items() if k not in _TABLES}
    metas = _channel_metas(path, side, meta, cols, n, dtypes, sensors, rig_source, problems)
    if problems:
        raise combine_errors(list(problems), one_line=True)
    columns = tuple((c, sensors.column(c)) for c in metas if sensors.column(c) != c)
    # metadata errors of the .toml name the .toml; column errors name the .csv
    try:
        rec = build_record(path, "csv", attrs, metas, CSVBackend(
            str(path), tuple(sorted((c, str(d)) for c, d in dtypes.items())), columns))
    except RecordError as exc:
        if exc.field in ("sample_rate_hz", "stator_present", "nominal_speed_hz",
                         "start_time", "description", "rubexp_format", "format_version") or (
                exc.field or "").endswith((".units", ".scale", ".offset")):
            raise RecordError(exc.problem, source=side, field=exc.field,
                              expected=exc.expected) from exc
        raise
    _check_time(path, time_s, rec.sample_rate_hz)
    return rec


def write(record: Record, path: Path) -> None:
    """Write ``record`` as ``.csv`` + ``.toml`` (and ``.truth.csv`` when it has a truth)."""
    path = Path(path)
    names = [c for c in CHANNELS if c in record.channels]
    meta: dict[str, Any] = dict(record_root_attrs(record))
    meta["units"] = {c: record.channels[c].units for c in names}
    meta["scale"] = {c: float(record.channels[c].scale) for c in names}
    meta["offset"] = {c: float(record.channels[c].offset) for c in names}
    columns = {"time_s": record.time_s}
    columns.update({c: record.raw(c) for c in names})
    meta["dtype"] = {c: str(columns[c].dtype) for c in names}
    truth = record.truth()
    if truth is not None:
        meta["truth"] = {k: to_python(v) for k, v in truth.attrs.items() if v is not None}
        meta["truth"]["regimes"] = list(REGIMES)
    def plain(v: Any) -> Any:  # arrays (a truth's pulse times) as TOML lists, at any depth
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v.tolist() if isinstance(v, np.ndarray) else v

    text = dumps_toml(plain(meta))
    with atomic_path(sidecar_path(path)) as tmp:
        tmp.write_text(text, encoding="utf-8")
    if truth is not None:
        with atomic_path(truth_path(path)) as tmp:
            pd.DataFrame({k: np.asarray(v) for k, v in truth.arrays.items()}).to_csv(
                tmp, index=False)
    else:
        truth_path(path).unlink(missing_ok=True)
    with atomic_path(path) as tmp:
        pd.DataFrame(columns).to_csv(tmp, index=False)

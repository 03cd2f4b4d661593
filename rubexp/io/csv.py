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

from rubexp._validate import RecordError
from rubexp.atomic import atomic_path
from rubexp.io._common import ChannelMeta, build_record, record_root_attrs, to_python
from rubexp.record import CHANNELS, REGIMES, Record, Truth
from rubexp.rig import dumps_toml

__all__ = ["CSVBackend", "sniff", "read", "write", "sidecar_path", "truth_path",
           "TIME_TOLERANCE_STEPS"]

#: Largest allowed departure of a sample time from the uniform grid, in sample steps.
TIME_TOLERANCE_STEPS = 0.25
_TABLES = ("units", "scale", "offset", "dtype", "truth")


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


def _load_toml(path: Path) -> dict[str, Any]:
    side = sidecar_path(path)
    if not side.is_file():
        raise RecordError("missing metadata file", source=side, field="file",
                          expected=f"a .toml of the same stem beside {Path(path).name}")
    try:
        return tomllib.loads(side.read_text(encoding="utf-8-sig"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise RecordError(f"not valid TOML: {exc}", source=side, field="file") from exc
    except OSError as exc:
        raise RecordError(f"cannot read: {exc.strerror or exc}", source=side,
                          field="file") from exc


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

    def read_channel(self, name: str) -> np.ndarray:
        path = Path(self.path)
        col = _read_column(path, name)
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


def _check_columns(path: Path, cols: list[str], meta: dict[str, Any]) -> None:
    if "time_s" not in cols:
        raise RecordError(f"no time_s column in the header {cols!r}", source=path,
                          field="time_s", expected="a header row with time_s and the channels")
    if len(set(cols)) != len(cols):
        dup = next(c for c in cols if cols.count(c) > 1)
        raise RecordError("column appears twice in the header", source=path, field=dup)
    stator = meta.get("stator_present")
    required = ["prox_x", "prox_y", "gear"] + (["acc_x", "acc_y"] if stator is not False
                                               else [])
    missing = [c for c in required if c not in cols]
    if missing:
        unknown = [c for c in cols if c not in CHANNELS and c != "time_s"]
        hint = (f"; the header's unknown columns: {', '.join(map(repr, unknown))}" if unknown
                else "")
        raise RecordError(f"missing column(s) {', '.join(missing)} in the header{hint}",
                          source=path, field=f"channels/{missing[0]}",
                          expected="a header row naming time_s and the channels "
                          + ", ".join(required))


def read(path: Path) -> Record:
    """Open a CSV record (its ``.toml``, header and time column); channels on demand."""
    path = Path(path)
    meta = _load_toml(path)
    side = sidecar_path(path)
    for tab in ("units", "scale", "offset", "dtype"):
        if tab in meta and not isinstance(meta[tab], dict):
            raise RecordError(f"is a {type(meta[tab]).__name__}", source=side, field=tab,
                              expected=f"a [{tab}] table")
    units = meta.get("units")
    if units is None:
        raise RecordError("missing table", source=side, field="units",
                          expected="a [units] table, e.g. prox_x = \"mm\"")
    dtypes = _dtypes(meta, side)
    cols = _header(path)
    _check_columns(path, cols, meta)
    time_s = _read_column(path, "time_s").astype(np.float64)
    n = int(time_s.shape[0])
    _check_row_widths(path, len(cols), n)
    attrs = {k: (v.isoformat() if isinstance(v, (_dt.datetime, _dt.date, _dt.time)) else v)
             for k, v in meta.items() if k not in _TABLES}
    metas = {}
    for c in cols:
        if c not in CHANNELS:  # time_s and any other column: not channel data
            continue
        metas[c] = ChannelMeta((n,), dtypes.get(c, np.dtype("float64")), units.get(c),
                               meta.get("scale", {}).get(c), meta.get("offset", {}).get(c))
    # metadata errors of the .toml name the .toml; column errors name the .csv
    try:
        rec = build_record(path, "csv", attrs, metas, CSVBackend(
            str(path), tuple(sorted((c, str(d)) for c, d in dtypes.items()))))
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
    text = dumps_toml({k: (v.tolist() if isinstance(v, np.ndarray) else v)
                       for k, v in meta.items()})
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

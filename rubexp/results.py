"""The results of processing a run: one typed object, one writer, one loader.

:class:`RunResults` stands in the middle of rubexp: :func:`rubexp.process_run` makes it and
writes it with :class:`ResultsWriter`; :func:`read_results` gives the same object back from
disk; the report, the command line and batch only read it. What it holds:

* ``table``: one row per analysed window (a pandas DataFrame, units in the column names);
* ``arrays``: per window, the full spectra and orbits of rotor, stator and relative motion
  (read lazily from ``results.h5``);
* ``run_level``: run-level results (the eccentricity fit, the measured transitions), also
  written to ``run.json``;
* ``warnings`` and ``failures``: ``(source, message)`` pairs a user must see;
* ``provenance``: what was read (input hashes, the fingerprint), with which settings and
  rubexp version, which products were computed, and the size and hash of every output file.

On disk, ``RESULTS_DIR`` (default ``RUN_DIR/results``) holds ``results.csv`` (the table for
people), ``results.h5`` (the table at full precision, and the arrays), ``run.json`` and
``provenance.json`` - written last, naming the size and sha256 of the others, so that a
damaged or mixed set is recognised and never trusted (:func:`check_results`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import glob
import json
import math
import os
import shutil
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from rubexp._validate import RubexpError
from rubexp.atomic import (
    TMP_SUFFIX,
    GuardedFile,
    check_writable,
    file_digest,
    fsync_files,
    is_leftover,
    json_bytes,
    os_error_message,
    read_json,
    remove_leftovers,
    swap_folder,
    write_file,
    write_json,
    writer_tag,
)
from rubexp.vocabulary import OUTPUTS

__all__ = [
    "OUTPUTS", "RESULT_COLUMNS", "RESULTS_CSV", "RESULTS_H5", "RUN_JSON", "PROVENANCE_JSON",
    "RESULT_FILES", "RunResults", "ResultsError", "ResultsWriter", "WindowStore",
    "read_results", "check_results", "results_frame", "results_dir", "file_digest",
    "write_json", "read_json", "clean_leftovers", "foreign_entries", "writer_failure",
    "RESULT_ENTRIES",
]

#: The contract columns of the results table, in order (more columns follow them).
RESULT_COLUMNS: tuple[str, ...] = (
    "record", "window", "t_start_s", "t_end_s", "speed_hz", "whirl_hz", "regime",
    "confidence", "rotor_runout_mm", "stator_runout_mm", "relative_runout_mm",
)
RESULTS_CSV = "results.csv"
RESULTS_H5 = "results.h5"
RUN_JSON = "run.json"
PROVENANCE_JSON = "provenance.json"
#: The files of a results set, each named with its size and hash in ``provenance.json``.
RESULT_FILES: tuple[str, ...] = (RESULTS_CSV, RESULTS_H5, RUN_JSON)
#: Version of the results layout (``provenance.json["results_format_version"]``).
RESULTS_FORMAT_VERSION = 2

Status = Literal["processed", "skipped", "failed", "loaded"]
_TEXT_COLUMNS = ("record", "regime", "sweep_direction", "reasons", "speed_source",
                 "gear_reason", "quality")


class ResultsError(RubexpError):
    """Results that are missing, damaged or of another layout."""


def results_dir(run_dir: str | Path, out_dir: str | Path | None = None) -> Path:
    """Where a run's results are: ``out_dir``, or ``RUN_DIR/results``."""
    return Path(out_dir) if out_dir is not None else Path(run_dir) / "results"


# --- the table ------------------------------------------------------------------------------
def _column_values(name: str, values: Sequence[Any]) -> np.ndarray:
    """One column with one dtype: text, bool, int or float (missing -> '' or NaN)."""
    present = [v for v in values if v is not None and not (isinstance(v, float)
                                                             and math.isnan(v))]
    if name in _TEXT_COLUMNS or any(isinstance(v, str) for v in present):
        return np.asarray(["" if v is None or (isinstance(v, float) and math.isnan(v))
                           else str(v) for v in values], dtype=object)
    if present and all(isinstance(v, (bool, np.bool_)) for v in present) \
            and len(present) == len(values):
        return np.asarray(values, dtype=bool)
    if present and all(isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))
                       for v in present) and len(present) == len(values):
        return np.asarray(values, dtype=np.int64)
    return np.asarray([math.nan if v is None else float(v) for v in values], dtype=np.float64)


def results_frame(rows: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """Rows to the results table: contract columns first, one dtype per column.

    Missing contract columns are added (empty text or NaN); text columns hold ``str`` (empty
    for missing), flags ``bool``, counts ``int64``, everything else ``float64``.
    """
    names: list[str] = list(RESULT_COLUMNS)
    for row in rows:
        names.extend(k for k in row if k not in names)
    data = {n: _column_values(n, [row.get(n) for row in rows]) for n in names}
    df = pd.DataFrame(data, columns=names)
    for n in names:
        if df[n].dtype == object:
            df[n] = df[n].astype(object)
    return df


def _read_table(h5: Any) -> pd.DataFrame:
    tab = h5["table"]
    order = json.loads(str(tab.attrs.get("columns", "[]"))) or list(tab.keys())
    data: dict[str, np.ndarray] = {}
    for col in order:
        a = tab[col][...]
        if a.dtype.kind in "SO":
            a = np.asarray([x.decode("utf-8") if isinstance(x, bytes) else str(x) for x in a],
                           dtype=object)
        data[col] = a
    return pd.DataFrame(data, columns=order)


# --- per-window arrays ----------------------------------------------------------------------
class WindowStore(Mapping[str, Mapping[str, np.ndarray]]):
    """Per-window arrays of ``results.h5``, read on access: ``arrays["<record>/window_<k>"]``.

    Each value maps array names (``rotor_spectrum_freq_hz``, ``relative_orbit_m``, ...) to
    numpy arrays; scalar attributes (``orbit_sample_rate_hz``) come as 0-d arrays.
    """

    def __init__(self, h5_path: Path | None, keys: Sequence[str] = ()) -> None:
        self.h5_path = h5_path
        self._keys = tuple(keys)

    def __getitem__(self, key: str) -> Mapping[str, np.ndarray]:
        if key not in self._keys or self.h5_path is None:
            raise KeyError(key)
        import h5py

        with h5py.File(self.h5_path, "r") as f:
            g = f["records"][key]
            out: dict[str, np.ndarray] = {k: g[k][...] for k in g}
            out.update({k: np.asarray(v) for k, v in g.attrs.items()})
        return out

    def read(self, key: str, names: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """Only ``names`` of one window (all when None)."""
        if names is None:
            return dict(self[key])
        if key not in self._keys or self.h5_path is None:
            raise KeyError(key)
        import h5py

        with h5py.File(self.h5_path, "r") as f:
            g = f["records"][key]
            out = {k: g[k][...] for k in names if k in g}
            out.update({k: np.asarray(g.attrs[k]) for k in names if k in g.attrs})
        return out

    def __iter__(self) -> Iterator[str]:
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)


# --- the object -----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class RunResults:
    """The results of one run: per-window table, arrays, run-level results, provenance.

    Returned by :func:`rubexp.process_run` and by :func:`read_results`; small to pickle (the
    arrays stay in ``results.h5`` until read).

    Attributes
    ----------
    run_dir, out_dir : str
        The run directory and its results folder.
    status : {"processed", "skipped", "failed", "loaded"}
        Computed now, up to date (read back), failed as a whole (``message`` says why), or
        read by :func:`read_results`.
    table : pandas.DataFrame
        One row per analysed window, columns :data:`RESULT_COLUMNS` first.
    arrays : WindowStore
        Per-window spectra and orbits (``"<record>/window_<k>"`` -> arrays).
    run_level : dict
        Run-level results (``eccentricity``, ``transitions``), as in ``run.json``.
    provenance : dict
        As in ``provenance.json``.
    failures, warnings : tuple of (str, str)
        ``(source, message)``: inputs that failed, and what a user must know.
    message : str
        One line on what happened.
    elapsed_s : float
        Wall time of the call that made this object.
    computed : tuple of str
        Products computed by this call (empty when nothing was computed).
    n_cached : int
        Records whose products came from the per-record cache.
    """

    run_dir: str
    out_dir: str
    status: Status
    table: pd.DataFrame = field(default_factory=pd.DataFrame)
    arrays: WindowStore = field(default_factory=lambda: WindowStore(None))
    run_level: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)
    failures: tuple[tuple[str, str], ...] = ()
    warnings: tuple[tuple[str, str], ...] = ()
    message: str = ""
    elapsed_s: float = 0.0
    computed: tuple[str, ...] = ()
    n_cached: int = 0

    @property
    def n_records(self) -> int:
        """Records of the run (processed or failed)."""
        return int(self.provenance.get("n_records", 0))

    @property
    def n_failed(self) -> int:
        """Inputs (records, baselines) that failed."""
        return len(self.failures)

    @property
    def ok(self) -> bool:
        """True when nothing failed."""
        return self.status != "failed" and not self.failures

    @property
    def results_csv(self) -> str | None:
        """The results table on disk (None when nothing was written)."""
        p = Path(self.out_dir) / RESULTS_CSV
        return str(p) if self.status != "failed" and p.is_file() else None

    @property
    def input_hash(self) -> str:
        """Fingerprint of everything the processing read."""
        return str(self.provenance.get("fingerprint", ""))

    @property
    def settings_hash(self) -> str:
        """Hash of the processing settings."""
        return str(self.provenance.get("settings_hash", ""))

    @property
    def settings(self) -> dict[str, Any]:
        """The processing settings the results were made with (plain values)."""
        return dict(self.provenance.get("settings", {}))

    @property
    def outputs(self) -> tuple[str, ...]:
        """The outputs computed (``speed``, ``whirl``, ...)."""
        return tuple(self.provenance.get("outputs", ()))

    @property
    def eccentricity(self) -> dict[str, Any] | None:
        """The run's eccentricity (fit or rig value) and its uncertainty, when computed."""
        e = self.run_level.get("eccentricity")
        return dict(e) if isinstance(e, Mapping) else None

    @property
    def transitions(self) -> dict[str, Any] | None:
        """Measured regime transitions, when regimes were computed."""
        t = self.run_level.get("transitions")
        return dict(t) if isinstance(t, Mapping) else None

    def replace(self, **changes: Any) -> RunResults:
        """A copy with ``changes``."""
        return dataclasses.replace(self, **changes)


# --- freshness of the files -----------------------------------------------------------------
def check_results(out_dir: str | Path) -> str | None:
    """Why the results set in ``out_dir`` cannot be trusted, or None when it is whole.

    Whole means: ``provenance.json`` parses, is of this layout, and every file it names has
    the size and sha256 it records (so a truncated, garbage, hand-edited or mixed set - an old
    ``results.h5`` beside a new ``results.csv`` - is refused).
    """
    out = Path(out_dir)
    prov = read_json(out / PROVENANCE_JSON)
    if prov is None:
        return "no provenance.json" if not (out / PROVENANCE_JSON).exists() else \
            "provenance.json unreadable"
    if prov.get("results_format_version") != RESULTS_FORMAT_VERSION:
        return f"results layout {prov.get('results_format_version')!r}, not " \
               f"{RESULTS_FORMAT_VERSION}"
    files = prov.get("files")
    if not isinstance(files, Mapping) or set(files) != set(RESULT_FILES):
        return "provenance.json does not list the result files"
    for name, want in files.items():
        p = out / name
        if not p.is_file():
            return f"{name} missing"
        if not isinstance(want, Mapping):
            return f"{name}: no size and hash in provenance.json"
        try:
            if p.stat().st_size != want.get("size"):
                return f"{name} changed (size)"
            if file_digest(p)["sha256"] != want.get("sha256"):
                return f"{name} changed (hash)"
        except OSError as exc:
            return f"{name} unreadable: {exc.strerror or exc}"
    return None


def read_results(path: str | Path) -> RunResults:
    """Read a run's results back: the same :class:`RunResults` that processing returned.

    Parameters
    ----------
    path : str or Path
        A run directory (its ``results/``) or a results folder.

    Returns
    -------
    RunResults
        With ``status="loaded"``; the arrays are read when accessed.

    Raises
    ------
    ResultsError
        When there are no results, or the set is damaged or mixed (see :func:`check_results`).

    Examples
    --------
    >>> import rubexp, tempfile, pathlib
    >>> run = rubexp.simulate_run("choi1994-case1", pathlib.Path(tempfile.mkdtemp()) / "run",
    ...                           speeds_hz=[5.0], sweep="up", baseline=False)
    >>> made = rubexp.process_run(run, only="whirl")
    >>> back = rubexp.read_results(run)
    >>> back.table.equals(made.table), back.settings == made.settings
    (True, True)
    """
    p = Path(path)
    out = p if (p / PROVENANCE_JSON).exists() or not (p / "results").is_dir() else p / "results"
    if not out.is_dir():
        raise ResultsError("no results", source=p, expected="a processed run directory "
                           "(run `rubexp process` first) or its results folder")
    why = check_results(out)
    if why is not None:
        raise ResultsError(f"results cannot be trusted: {why}", source=out,
                           expected="a whole results set (run `rubexp process` again)")
    import h5py

    prov = read_json(out / PROVENANCE_JSON) or {}
    run_level = read_json(out / RUN_JSON) or {}
    try:
        with h5py.File(out / RESULTS_H5, "r") as f:
            table = _read_table(f)
            keys = json.loads(str(f.attrs.get("window_keys", "[]")))
    except (OSError, KeyError, ValueError) as exc:
        raise ResultsError(f"unreadable: {exc}", source=out / RESULTS_H5) from exc
    return RunResults(
        run_dir=str(prov.get("run_dir", out.parent)), out_dir=str(out), status="loaded",
        table=table, arrays=WindowStore(out / RESULTS_H5, keys), run_level=run_level,
        provenance=prov, failures=tuple((str(a), str(b)) for a, b in prov.get("failures", [])),
        warnings=tuple((str(a), str(b)) for a, b in prov.get("warnings", [])),
        message=f"read from {out}")


# --- the writer -----------------------------------------------------------------------------
#: What a results folder may hold: the set, the per-record cache and the report.
RESULT_ENTRIES: frozenset[str] = frozenset({*RESULT_FILES, PROVENANCE_JSON, "cache", "report"})
_CARRIED = ("cache", "report")  # carried over from the old set (each validated on its own)


def foreign_entries(out_dir: str | Path) -> list[str]:
    """Entries of ``out_dir`` that a results set never holds (sorted; empty when none)."""
    try:
        names = [e.name for e in os.scandir(out_dir)]
    except FileNotFoundError:
        return []
    return sorted(n for n in names if n not in RESULT_ENTRIES and n != ".DS_Store"
                  and not (n.startswith(".") and n.endswith(TMP_SUFFIX)))


def _check_target(out: Path) -> None:
    """Refuse to replace what is not a results folder, and fail now when it cannot be."""
    if out.exists() and not out.is_dir():
        raise ResultsError("exists and is not a folder", source=out,
                           expected="a results folder")
    foreign = foreign_entries(out)
    if foreign:
        shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        raise ResultsError(
            f"holds files rubexp did not write ({shown}): it is not a results folder, and "
            "writing the results set there would delete them", source=out,
            expected="a new or empty folder, or a results folder of rubexp")
    for folder in (out.parent, out) if out.is_dir() else (out.parent,):
        check_writable(folder)


class ResultsWriter:
    """Write a results set as one unit: stream windows in, then swap the whole set in.

    Everything goes to a staging folder beside ``out_dir``; :meth:`commit` writes the table,
    ``run.json`` and ``provenance.json`` (last, with the size and hash of the others), then
    swaps the set in (:func:`~rubexp.atomic.swap_folder`: ``cache/`` and ``report/`` carried
    over, a failed swap rolled back). A failure or interruption leaves the old set untouched
    and the staging folder removed (a killed writer's by the next one: :func:`clean_leftovers`).
    ``results.h5`` is written through a :class:`~rubexp.atomic.GuardedFile`, so no write error
    (no space, read-only) ever reaches HDF5, which can crash on one. A folder holding anything
    but a results set (:func:`foreign_entries`) is refused, never replaced::

        with ResultsWriter(out) as w:
            w.add_windows(rows, arrays)
            res = w.commit(run_level=..., provenance=...)

    Raises
    ------
    ResultsError
        When ``out_dir`` is not a results folder.
    OSError
        When the set cannot be written (no space, read-only, permission), naming the file.
    """

    def __init__(self, out_dir: str | Path) -> None:
        self.out_dir = Path(out_dir)
        self.rows: list[dict[str, Any]] = []
        self.keys: list[str] = []
        self._staging: Path | None = None
        self._guard: GuardedFile | None = None
        self._h5: Any = None

    def __enter__(self) -> ResultsWriter:
        import h5py

        parent = self.out_dir.parent
        parent.mkdir(parents=True, exist_ok=True)
        clean_leftovers(self.out_dir)
        _check_target(self.out_dir)
        self._staging = parent / f".{self.out_dir.name}.staging-{writer_tag()}"
        try:
            self._staging.mkdir()
            self._guard = GuardedFile(self._staging / RESULTS_H5)
            self._h5 = h5py.File(self._guard, "w")
            self._h5.attrs["rubexp_format"] = "results"
            self._h5.create_group("records")
            self._guard.check()
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._h5 is not None:
            with contextlib.suppress(Exception):  # write errors are held by the guard
                self._h5.close()
            self._h5 = None
        if self._guard is not None:
            self._guard.close()
            self._guard = None
        if self._staging is not None:
            shutil.rmtree(self._staging, ignore_errors=True)
            self._staging = None

    def projected_bytes(self, n_done: int, n_total: int) -> int:
        """Disk space the rest of the set needs, projected from ``n_done`` of ``n_total``
        records: their share of ``results.h5`` for each record to come, the table (in
        ``results.h5`` and ``results.csv``, about 24 bytes a cell and 4 KiB of HDF5 metadata
        a column) and the JSON files; a quarter more and 1 MiB for what varies between
        records."""
        size = self._guard.size if self._guard is not None else 0
        n_done = max(n_done, 1)
        rows = len(self.rows) / n_done * max(n_total, n_done)
        cols = len(self.rows[0]) if self.rows else len(RESULT_COLUMNS)
        rest = size / n_done * max(n_total - n_done, 0) + rows * cols * 24 + cols * 4096
        return int(1.25 * (rest + 64 * 1024) + (1 << 20))

    def add_windows(self, rows: Sequence[Mapping[str, Any]],
                    arrays: Mapping[str, Mapping[str, np.ndarray]]) -> None:
        """Add one record's rows and its per-window arrays (written to disk now; an
        ``OSError`` when that failed)."""
        assert self._guard is not None
        self._guard.check()
        self.rows.extend(dict(r) for r in rows)
        grp = self._h5["records"]
        for name, named in arrays.items():
            g = grp.require_group(name)
            self.keys.append(name)
            for key, arr in named.items():
                a = np.asarray(arr)
                if a.ndim == 0:
                    g.attrs[key] = a.item()
                    continue
                # single precision is plenty for plots (7 digits); light gzip keeps it fast
                a = a.astype(np.complex64 if np.iscomplexobj(a) else np.float32)
                g.create_dataset(key, data=a, compression="gzip", compression_opts=1,
                                 shuffle=True)
        self._guard.check()

    def commit(self, *, run_dir: str | Path, run_level: Mapping[str, Any],
               provenance: Mapping[str, Any], **result: Any) -> RunResults:
        """Write the rest of the set, swap it in, and return the :class:`RunResults`.

        ``result`` holds further :class:`RunResults` fields (``status``, ``failures``,
        ``warnings``, ``message``, ``elapsed_s``, ``computed``, ``n_cached``). An ``OSError``
        when writing or swapping failed (the old set is then untouched).
        """
        import h5py

        assert self._staging is not None and self._h5 is not None and self._guard is not None
        stage = self._staging
        table = results_frame(self.rows)
        tab = self._h5.create_group("table")
        tab.attrs["columns"] = json.dumps(list(table.columns))
        for col in table.columns:
            values = table[col].to_numpy()
            if values.dtype == object:
                tab.create_dataset(col, data=np.asarray([str(x) for x in values],
                                                        dtype=h5py.string_dtype()))
            else:
                tab.create_dataset(col, data=values)
        self._h5.attrs["window_keys"] = json.dumps(self.keys)
        self._h5.close()
        self._h5 = None
        self._guard.check()
        self._guard.close()
        write_file(stage / RESULTS_CSV, table.to_csv(index=False, float_format="%.9g",
                                                     lineterminator="\n").encode("utf-8"))
        write_file(stage / RUN_JSON, json_bytes(run_level))
        prov = dict(provenance)
        prov["results_format_version"] = RESULTS_FORMAT_VERSION
        prov["files"] = {n: file_digest(stage / n) for n in RESULT_FILES}
        write_file(stage / PROVENANCE_JSON, json_bytes(prov))
        fsync_files(stage)
        swap_folder(stage, self.out_dir, carry=_CARRIED)
        self._staging = None
        return RunResults(
            run_dir=str(run_dir), out_dir=str(self.out_dir), table=table,
            arrays=WindowStore(self.out_dir / RESULTS_H5, self.keys),
            run_level=dict(run_level), provenance=prov, **result)


def writer_failure(exc: OSError, out_dir: str | Path) -> str:
    """One line for a results set that could not be written: the file (named in the results
    folder, not the staging folder), what went wrong, and that the old set is untouched."""
    out = Path(out_dir)
    where = Path(exc.filename) if exc.filename else out
    if where.parent.name.startswith(f".{out.name}.staging-"):
        where = out / where.name
    elif where.name.startswith(f".{out.name}.staging-"):
        where = out
    return (f"{os_error_message(exc, path=where, free=True)}: results not written "
            "(the earlier results are untouched)")


def clean_leftovers(out_dir: str | Path) -> list[Path]:
    """Tidy what writers that are gone left beside ``out_dir`` and in it; returns what was
    removed (:func:`~rubexp.atomic.remove_leftovers`; a live writer's files are left alone).

    When ``out_dir`` is missing and a dead writer's staging folder holds a whole set (it was
    killed between the two renames of the swap), that set is moved in. Never raises.
    """
    out = Path(out_dir)
    if not out.exists() and out.parent.is_dir():
        for stage in sorted(out.parent.glob(f".{glob.escape(out.name)}.staging-*")):
            if is_leftover(stage.name) and check_results(stage) is None:
                with contextlib.suppress(OSError):
                    os.replace(stage, out)
                    break
    return remove_leftovers(out)

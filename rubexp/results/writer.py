"""The writer of a results set: stream the windows in, then swap the whole set in.

Re-exported by :mod:`rubexp.results`; see :class:`ResultsWriter`.
"""

from __future__ import annotations

import contextlib
import glob
import json
import os
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rubexp.atomic import (
    TMP_SUFFIX,
    GuardedFile,
    check_writable,
    file_digest,
    fsync_files,
    is_leftover,
    json_bytes,
    os_error_message,
    remove_leftovers,
    swap_folder,
    write_file,
    writer_tag,
)
from rubexp.results._set import (
    PROVENANCE_JSON,
    RESULT_COLUMNS,
    RESULT_FILES,
    RESULTS_CSV,
    RESULTS_FORMAT_VERSION,
    RESULTS_H5,
    RUN_JSON,
    ResultsError,
    RunResults,
    WindowStore,
    check_results,
    h5_stamp,
    results_frame,
)
from rubexp.results.packed import DEFLATE_LEVEL, PackedArray, pack_array, stored_dtype

__all__ = ["RESULT_ENTRIES", "ResultsWriter", "foreign_entries", "writer_failure",
           "clean_leftovers", "inert_text"]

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
                    arrays: Mapping[str, Mapping[str, np.ndarray | PackedArray]]) -> None:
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
                packed = pack_array(arr)
                if isinstance(packed, PackedArray):
                    # the worker's chunk as HDF5's shuffle + deflate filters would write it
                    d = g.create_dataset(key, shape=packed.shape, dtype=np.dtype(packed.dtype),
                                         chunks=packed.shape, compression="gzip",
                                         compression_opts=DEFLATE_LEVEL, shuffle=True)
                    d.id.write_direct_chunk((0,) * len(packed.shape), packed.data)
                    continue
                a = np.asarray(packed)
                if a.ndim == 0:
                    g.attrs[key] = a.item()
                    continue
                # single precision is plenty for plots (7 digits); small arrays stored plain
                g.create_dataset(key, data=a.astype(stored_dtype(a)))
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
        write_file(stage / RESULTS_CSV, inert_text(table).to_csv(
            index=False, float_format="%.9g", lineterminator="\n").encode("utf-8"))
        write_file(stage / RUN_JSON, json_bytes(run_level))
        prov = dict(provenance)
        prov["results_format_version"] = RESULTS_FORMAT_VERSION
        prov["files"] = {n: file_digest(stage / n) for n in RESULT_FILES}
        write_file(stage / PROVENANCE_JSON, json_bytes(prov))
        fsync_files(stage)
        stamp = h5_stamp(stage / RESULTS_H5)  # (the same file once the folder is swapped in)
        swap_folder(stage, self.out_dir, carry=_CARRIED)
        self._staging = None
        return RunResults(
            run_dir=str(run_dir), out_dir=str(self.out_dir), table=table,
            arrays=WindowStore(self.out_dir / RESULTS_H5, self.keys, stamp),
            run_level=dict(run_level), provenance=prov, **result)


#: What a spreadsheet reads as the start of a formula in a cell (OWASP's CSV injection list).
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def inert_text(table: Any) -> Any:
    """``table`` for ``results.csv``: a text cell that a spreadsheet would run as a formula
    (a record named ``=HYPERLINK(...)``) starts with ``'``, which makes it text there.
    Numbers are not text cells, so a negative number stays a number."""
    from pandas.api.types import is_bool_dtype, is_numeric_dtype

    out = table
    for col in table.columns:
        if is_numeric_dtype(table[col].dtype) or is_bool_dtype(table[col].dtype):
            continue
        values = table[col]
        risky = values.map(lambda v: isinstance(v, str) and v.startswith(_FORMULA_START))
        if risky.any():
            if out is table:
                out = table.copy()
            out[col] = values.where(~risky, "'" + values.astype(str))
    return out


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

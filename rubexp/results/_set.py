"""The results set's table, loader and checks (re-exported by :mod:`rubexp.results`)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from rubexp._validate import RubexpError

if TYPE_CHECKING:  # pandas is imported where a table is made: checking a set needs none
    import pandas as pd
from rubexp.atomic import (
    file_digest,
    read_json,
)

__all__ = ["RESULT_COLUMNS", "RunResults", "ResultsError", "WindowStore", "read_results",
           "check_results", "results_frame", "results_dir", "DECISION_LOG_COLUMNS",
           "decision_log_frame", "h5_stamp"]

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
    import pandas as pd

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
    import pandas as pd

    return pd.DataFrame(data, columns=order)


#: The columns of the windows' decision logs (:attr:`RunResults.decision_log`), one row per
#: entry of :class:`rubexp.pipeline.verdict.Entry`, in each window's order (``step``).
DECISION_LOG_COLUMNS: tuple[str, ...] = (
    "record", "window", "step", "check", "outcome", "statistic", "threshold", "bound",
    "regime", "reason", "cap_reason", "test")


def decision_log_frame(log: Mapping[str, Any]) -> pd.DataFrame:
    """``run.json["decision_log"]`` as a table (:data:`DECISION_LOG_COLUMNS`)."""
    import pandas as pd

    cols: dict[str, list[Any]] = {c: [] for c in DECISION_LOG_COLUMNS}
    for key, entries in (log.get("windows") or {}).items():
        record, _, window = str(key).rpartition("/window_")
        for step, e in enumerate(entries):
            cols["record"].append(record)
            cols["window"].append(int(window))
            cols["step"].append(step)
            for c in DECISION_LOG_COLUMNS[3:]:
                v = e.get(c, 1.0 if c == "bound" else None)  # (a bound of 1: none)
                if c in ("statistic", "threshold", "bound"):
                    cols[c].append(math.nan if v is None else float(v))
                else:
                    cols[c].append("" if v is None else str(v))
    df = pd.DataFrame({c: np.asarray(v, dtype=np.int64 if c in ("window", "step") else
                                     np.float64 if c in ("statistic", "threshold", "bound")
                                     else object) for c, v in cols.items()},
                      columns=list(DECISION_LOG_COLUMNS))
    return df


# --- per-window arrays ----------------------------------------------------------------------
def h5_stamp(path: Path) -> tuple[int, ...]:
    """What tells one ``results.h5`` from another without reading it: device, inode, size,
    modification and change time (a new set is a new file, never one rewritten)."""
    st = os.stat(path)
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


class WindowStore(Mapping[str, Mapping[str, np.ndarray]]):
    """Per-window arrays of ``results.h5``, read on access: ``arrays["<record>/window_<k>"]``.

    Each value maps array names (``rotor_spectrum_freq_hz``, ``relative_orbit_m``, ...) to
    numpy arrays; scalar attributes (``orbit_sample_rate_hz``) come as 0-d arrays.

    The arrays are those of the set the table came from: with ``stamp`` (of
    :func:`h5_stamp`) a ``results.h5`` that a later run has replaced since is refused
    (:class:`ResultsError`), never read as if it belonged to this table.
    """

    def __init__(self, h5_path: Path | None, keys: Sequence[str] = (),
                 stamp: tuple[int, ...] | None = None) -> None:
        self.h5_path = h5_path
        self._keys = tuple(keys)
        self.stamp = stamp

    def __getitem__(self, key: str) -> Mapping[str, np.ndarray]:
        if key not in self:
            raise KeyError(key)
        return self.read_selected([key], lambda name: True)[key]

    def read(self, key: str, names: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """Only ``names`` of one window (all when None)."""
        if names is None:
            return dict(self[key])
        if key not in self:
            raise KeyError(key)
        return self.read_selected([key], set(names).__contains__)[key]

    def read_selected(self, keys: Sequence[str], select: Callable[[str], bool]
                      ) -> dict[str, dict[str, np.ndarray]]:
        """The arrays and attributes whose names ``select`` accepts, of each window of
        ``keys`` held here (absent ones left out), read with the file opened once."""
        held = [k for k in keys if k in self]
        if not held or self.h5_path is None:
            return {}
        import h5py

        out: dict[str, dict[str, np.ndarray]] = {}
        try:
            f = h5py.File(self.h5_path, "r")
        except OSError as exc:
            raise ResultsError(f"cannot be read: {exc}", source=self.h5_path,
                               expected="the results set these results were read from "
                               "(read_results again)") from exc
        with f:
            if self.stamp is not None:
                self._check_same(f)
            records = f["records"]
            for key in held:
                g = records[key]
                got = {k: g[k][...] for k in g if select(k)}
                got.update({k: np.asarray(v) for k, v in g.attrs.items() if select(k)})
                out[key] = got
        return out

    def _check_same(self, f: Any) -> None:
        """Refuse a ``results.h5`` that is not the file this store was made for (checked on
        the file opened, so that a swap between the check and the read cannot slip by)."""
        assert self.h5_path is not None
        st = os.fstat(f.id.get_vfd_handle()) if _has_handle(f) else os.stat(self.h5_path)
        now = (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)
        if now != self.stamp:
            raise ResultsError(
                "was replaced by a later run since these results were read: its arrays "
                "belong to another results set", source=self.h5_path,
                expected="read_results() again for the current set")

    def __contains__(self, key: object) -> bool:
        return self.h5_path is not None and key in self._keys

    def __iter__(self) -> Iterator[str]:
        return iter(self._keys)

    def __len__(self) -> int:
        return len(self._keys)


def _empty_table() -> pd.DataFrame:
    import pandas as pd

    return pd.DataFrame()


def _has_handle(f: Any) -> bool:
    try:
        return isinstance(f.id.get_vfd_handle(), int)
    except Exception:  # noqa: BLE001 - a driver without a file descriptor: stat the path
        return False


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
    table: pd.DataFrame = field(default_factory=_empty_table)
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
    def decision_log(self) -> pd.DataFrame:
        """Every window's decision log, one row per entry (:data:`DECISION_LOG_COLUMNS`): how
        its regime and confidence were decided (:mod:`rubexp.pipeline.verdict`); empty when
        no regime was computed."""
        log = self.run_level.get("decision_log")
        return decision_log_frame(log if isinstance(log, Mapping) else {})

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


#: Times a set that another run swaps in while it is read is read again.
_READ_ATTEMPTS = 3


def _read_set(out: Path) -> tuple[dict[str, Any], dict[str, Any], pd.DataFrame, list[str],
                                  tuple[int, ...]] | None:
    """The provenance, run level, table, window keys and ``results.h5``'s stamp of the set
    in ``out``, all of one set; None when the set was replaced while it was read."""
    import h5py

    try:
        stamp: tuple[int, ...] | None = h5_stamp(out / RESULTS_H5)
    except OSError:
        stamp = None
    why = check_results(out)
    if why is not None:
        raise ResultsError(f"results cannot be trusted: {why}", source=out,
                           expected="a whole results set (run `rubexp process` again)")
    if stamp is None:  # it came meanwhile
        return None
    prov = read_json(out / PROVENANCE_JSON) or {}
    run_level = read_json(out / RUN_JSON) or {}
    try:
        with h5py.File(out / RESULTS_H5, "r") as f:
            table = _read_table(f)
            keys = json.loads(str(f.attrs.get("window_keys", "[]")))
    except (OSError, KeyError, ValueError) as exc:
        raise ResultsError(f"unreadable: {exc}", source=out / RESULTS_H5) from exc
    try:
        same = h5_stamp(out / RESULTS_H5) == stamp
    except OSError:
        same = False
    # the set checked is the set read: the file read is the one provenance.json describes
    if not same or prov.get("files", {}).get(RESULTS_H5, {}).get("size") != stamp[2]:
        return None
    return prov, run_level, table, keys, stamp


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
    for _attempt in range(_READ_ATTEMPTS):
        loaded = _read_set(out)
        if loaded is not None:
            break
    else:
        raise ResultsError("replaced by another run each time it was read", source=out,
                           expected="a results folder that one run at a time writes")
    prov, run_level, table, keys, stamp = loaded
    return RunResults(
        run_dir=str(prov.get("run_dir", out.parent)), out_dir=str(out), status="loaded",
        table=table, arrays=WindowStore(out / RESULTS_H5, keys, stamp), run_level=run_level,
        provenance=prov, failures=tuple((str(a), str(b)) for a, b in prov.get("failures", [])),
        warnings=tuple((str(a), str(b)) for a, b in prov.get("warnings", [])),
        message=f"read from {out}")



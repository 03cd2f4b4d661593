"""Whether a run's results (and its report) are up to date, decided without the processing stack.

Checking that nothing is to be done reads ``rig.toml``, hashes the inputs, the code and the
settings (:func:`~rubexp.pipeline.fingerprint.fingerprint_run`) and checks the results set's
files against ``provenance.json`` (:func:`~rubexp.results.check_results`); none of it needs
scipy, matplotlib or pandas, so this module imports none of them (a test runs it in a fresh
interpreter and looks). :func:`up_to_date` is the whole check of ``rubexp process`` on a run
with nothing to do: it returns what the command prints (:class:`RunSummary`) from the files
on disk, or None when there is something to do, which :func:`~rubexp.pipeline.process.
process_run` then does.
"""

from __future__ import annotations

import csv
import time
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rubexp._validate import RubexpError, SettingsError, check_option
from rubexp.pipeline.fingerprint import RunFingerprint, fingerprint_run, what_changed
from rubexp.pipeline.settings import OUTPUTS, ProcessSettings
from rubexp.results import (
    PROVENANCE_JSON,
    RESULTS_CSV,
    RUN_JSON,
    check_results,
    clean_leftovers,
    read_json,
    results_dir,
)

__all__ = ["resolve_outputs", "freshness", "is_up_to_date", "up_to_date", "RunSummary",
           "summarize"]


def resolve_outputs(only: Iterable[str] | str | None) -> tuple[str, ...]:
    """The outputs to produce (all when ``only`` is None), validated, in pipeline order.

    Raises
    ------
    SettingsError
        For an unknown output, or an empty selection (nothing to compute).
    """
    if only is None:
        return OUTPUTS
    names = [only] if isinstance(only, str) else list(only)
    flat = [n.strip() for item in names for n in str(item).split(",") if n.strip()]
    if not flat:
        raise SettingsError("no output named", field="only",
                            expected="one or more of " + ", ".join(OUTPUTS))
    for n in flat:
        check_option(n, OUTPUTS, "only", error=SettingsError)
    return tuple(o for o in OUTPUTS if o in flat)


def freshness(out: Path, fp: RunFingerprint, outputs: tuple[str, ...]) -> str | None:
    """Why the results in ``out`` are not fresh for this fingerprint and these outputs, or
    None when they can be used as they are."""
    prov = read_json(out / PROVENANCE_JSON)
    if prov is None:
        return "no results yet"
    damaged = check_results(out)
    if damaged is not None:
        return f"results damaged or incomplete ({damaged})"
    if prov.get("fingerprint") != fp.run:
        return f"inputs changed ({what_changed(prov.get('fingerprint_parts', {}), fp.parts())})"
    missing = [o for o in outputs if o not in prov.get("outputs", [])]
    if missing:
        return f"outputs not computed before: {', '.join(missing)}"
    return None


def is_up_to_date(run_dir: str | Path, out_dir: str | Path | None = None,
                  settings: ProcessSettings | None = None,
                  only: Iterable[str] | str | None = None) -> bool:
    """Whether the run's results are whole and fresh for these settings and outputs."""
    from rubexp.rig import load_rig

    settings = settings or ProcessSettings()
    try:
        rig = load_rig(run_dir)
    except RubexpError:
        return False
    fp = fingerprint_run(run_dir, rig, settings.settings_hash())
    return freshness(results_dir(run_dir, out_dir), fp, resolve_outputs(only)) is None


@dataclass(frozen=True)
class RunSummary:
    """What ``rubexp process`` prints of a run's results (:func:`summarize`,
    :func:`up_to_date`).

    Attributes
    ----------
    run_dir, out_dir, status, message : str
        As in :class:`~rubexp.results.RunResults`.
    elapsed_s : float
        Wall time of the call.
    n_records, n_windows : int
        Records with a row in the table, and rows.
    regimes : dict
        ``{regime: windows}`` of the classified windows (empty: none classified).
    n_low_confidence : int or None
        Windows flagged of low confidence (None: no such column).
    eccentricity : dict or None
        ``run.json["eccentricity"]``.
    warnings, failures : tuple of (str, str)
        ``(source, message)``.
    """

    run_dir: str
    out_dir: str
    status: str
    message: str
    elapsed_s: float
    n_records: int
    n_windows: int
    regimes: dict[str, int] = field(default_factory=dict)
    n_low_confidence: int | None = None
    eccentricity: dict[str, Any] | None = None
    warnings: tuple[tuple[str, str], ...] = ()
    failures: tuple[tuple[str, str], ...] = ()

    @property
    def n_failed(self) -> int:
        """Inputs that failed."""
        return len(self.failures)

    @property
    def ok(self) -> bool:
        """True when nothing failed."""
        return self.status != "failed" and not self.failures


def summarize(result: Any) -> RunSummary:
    """The :class:`RunSummary` of a :class:`~rubexp.results.RunResults` (its table)."""
    df = result.table
    regimes: dict[str, int] = {}
    low = None
    if len(df) and "regime" in df.columns:
        regimes = dict(Counter(str(r) for r in df["regime"] if r))
    if len(df) and "flag_low_confidence" in df.columns:
        low = int(df["flag_low_confidence"].astype(bool).sum())
    return RunSummary(result.run_dir, result.out_dir, result.status, result.message,
                      result.elapsed_s, int(df["record"].nunique()) if len(df) else 0,
                      len(df), regimes, low, result.eccentricity, tuple(result.warnings),
                      tuple(result.failures))


def up_to_date(run_dir: str | Path, *, out_dir: str | Path | None = None,
               settings: ProcessSettings | None = None,
               only: Iterable[str] | str | None = None,
               report_formats: Iterable[str] | None = None) -> RunSummary | None:
    """The summary of the run's results when they are whole and fresh (and, with
    ``report_formats``, its report too, in those formats), read from the files on disk;
    None when something is to be done (or may be: the full check of
    :func:`~rubexp.pipeline.process.process_run` then decides).

    The same decision as ``process_run``'s for a run with nothing to do, what a killed
    writer left tidied first as there; an input that cannot be read is left to it too.
    """
    from rubexp.rig import load_rig

    t0 = time.perf_counter()
    run_path = Path(run_dir)
    settings = settings or ProcessSettings()
    out = results_dir(run_path, out_dir)
    try:
        fp = fingerprint_run(run_path, load_rig(run_path), settings.settings_hash())
    except (RubexpError, OSError):
        return None
    clean_leftovers(out)
    if freshness(out, fp, resolve_outputs(only)) is not None:
        return None
    prov = read_json(out / PROVENANCE_JSON) or {}
    if report_formats is not None:
        from rubexp.report.current import report_current

        if not report_current(out, prov, report_formats):
            return None
    counts = _table_counts(out / RESULTS_CSV)
    if counts is None:
        return None
    run_level = read_json(out / RUN_JSON) or {}
    ecc = run_level.get("eccentricity")
    return RunSummary(
        str(prov.get("run_dir", out.parent)), str(out), "skipped", "up to date",
        time.perf_counter() - t0, *counts,
        eccentricity=dict(ecc) if isinstance(ecc, Mapping) else None,
        warnings=tuple((str(a), str(b)) for a, b in prov.get("warnings", [])),
        failures=tuple((str(a), str(b)) for a, b in prov.get("failures", [])))


def _table_counts(path: Path) -> tuple[int, int, dict[str, int], int | None] | None:
    """Records, rows, regimes and low-confidence windows of ``results.csv`` (checked whole
    against the provenance just before); None when it cannot be read."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            reader = csv.DictReader(fh)
            cols = set(reader.fieldnames or ())
            records: set[str] = set()
            regimes: Counter[str] = Counter()
            n = low = 0
            for row in reader:
                n += 1
                records.add(row.get("record", ""))
                if row.get("regime"):
                    regimes[row["regime"]] += 1
                low += row.get("flag_low_confidence") == "True"
    except (OSError, UnicodeDecodeError, csv.Error):
        return None
    return (len(records), n, dict(regimes),
            low if n and "flag_low_confidence" in cols else None)

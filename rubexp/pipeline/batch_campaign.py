"""The campaign table: every run's ``results.csv`` joined, with the run and rig named."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import pandas as pd

from rubexp._validate import RubexpError
from rubexp.atomic import atomic_write_text
from rubexp.pipeline.batch_result import RunOutcome
from rubexp.rig import load_rig

__all__ = ["CAMPAIGN_CSV", "build_campaign", "write_campaign"]

#: File name of the campaign table, written in the batch root (or its ``out`` directory).
CAMPAIGN_CSV = "campaign.csv"
# Columns put first, in this order, when the runs' tables have them.
_LEADING = ("run", "rig", "sweep_direction", "nominal_speed_hz", "record", "window", "speed_hz")


def _results_csv(outcome: RunOutcome) -> Path | None:
    if outcome.results_csv:
        return Path(outcome.results_csv)
    if outcome.out_dir:
        return Path(outcome.out_dir) / "results.csv"
    return None


def _rig_name(run_dir: str) -> str:
    try:
        return load_rig(run_dir).name
    except RubexpError:
        return ""


def build_campaign(outcomes: Iterable[RunOutcome]) -> tuple[pd.DataFrame, tuple[str, ...]]:
    """Join the results of the runs that have them (processed or skipped), in the given order.

    Parameters
    ----------
    outcomes : iterable of RunOutcome
        The batch's runs; failed runs are left out (their old results may be stale).

    Returns
    -------
    table : pandas.DataFrame
        One row per row of each run's ``results.csv``, with ``run`` (the run's name in the
        batch) and ``rig`` (its rig name) in front, then ``sweep_direction``,
        ``nominal_speed_hz`` and the rest of the results columns.
    notes : tuple of str
        One line for each run whose results table could not be read.
    """
    frames: list[pd.DataFrame] = []
    notes: list[str] = []
    for o in outcomes:
        if o.status == "failed":
            continue
        path = _results_csv(o)
        if path is None or not path.is_file():
            notes.append(f"{o.run or '.'}: no results table to add to the campaign")
            continue
        try:
            df = pd.read_csv(path)
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
            notes.append(f"{path}: unreadable results table left out of the campaign: {exc}")
            continue
        df = df.drop(columns=[c for c in ("run", "rig") if c in df.columns])
        # the two columns joined at once: a wide table read from CSV is one block per
        # column, and inserting into it warns (and copies) once it holds over a hundred
        lead_cols = pd.DataFrame({"run": o.run or ".", "rig": _rig_name(o.run_dir)},
                                 index=df.index)
        frames.append(pd.concat([lead_cols, df], axis=1))
    if not frames:
        return pd.DataFrame(columns=["run", "rig"]), tuple(notes)
    table = pd.concat(frames, ignore_index=True, sort=False)
    lead = [c for c in _LEADING if c in table.columns]
    table = table[lead + [c for c in table.columns if c not in lead]]
    return table, tuple(notes)


def write_campaign(table: pd.DataFrame, path: str | Path) -> Path:
    """Write the campaign table as CSV, atomically; returns the path."""
    return atomic_write_text(path, table.to_csv(index=False, lineterminator="\n"))

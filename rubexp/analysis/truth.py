"""Results against the truth a simulator stored beside its records (``/truth``)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rubexp.record import REGIMES
from rubexp.vocabulary import text_name

__all__ = ["truth_table", "compare_with_truth"]


def truth_table(records: Iterable[Any], windows: pd.DataFrame) -> pd.DataFrame:
    """Per results row, the true speed, whirl (median and interquartile spread) and majority
    regime over the same window.

    Parameters
    ----------
    records : iterable of Record
        The run's records (with truth).
    windows : DataFrame
        Rows with ``record``, ``window``, ``t_start_s``, ``t_end_s`` (a results table).
    """
    by_name = {text_name(Path(r.source).name): r for r in records}
    out = []
    for row in windows.itertuples(index=False):
        rec = by_name.get(row.record)
        truth = rec.truth() if rec is not None else None
        if rec is None or truth is None:
            continue
        fs = rec.sample_rate_hz
        i0, i1 = int(round(row.t_start_s * fs)), int(round(row.t_end_s * fs))
        reg = np.asarray(truth.arrays["regime"][i0:i1], dtype=int)
        counts = np.bincount(reg, minlength=len(REGIMES))
        whirl = np.asarray(truth.arrays["whirl_hz"][i0:i1], dtype=float)
        q25, q75 = np.percentile(whirl, [25, 75]) if whirl.size else (np.nan, np.nan)
        out.append({
            "record": row.record, "window": row.window,
            "true_speed_hz": float(np.mean(truth.arrays["speed_hz"][i0:i1])),
            "true_whirl_hz": float(np.median(truth.arrays["whirl_hz"][i0:i1])),
            "true_regime": REGIMES[int(np.argmax(counts))],
            "true_regime_fraction": float(counts.max() / max(counts.sum(), 1)),
            # spread of the true whirl over the window: small when it is one whirl line
            "true_whirl_iqr_hz": float(q75 - q25),
        })
    return pd.DataFrame(out)


def compare_with_truth(run_dir: str | Path, results: pd.DataFrame | None = None
                       ) -> pd.DataFrame:
    """The results table joined with the truth (``true_*`` columns) and per-row errors."""
    from rubexp.io import read_run

    run_dir = Path(run_dir)
    if results is None:
        results = pd.read_csv(run_dir / "results" / "results.csv")
    run = read_run(run_dir)
    truth = truth_table(run.records, results)
    df = results.merge(truth, on=["record", "window"], how="left")
    errors = pd.DataFrame({  # added at once (a wide table added to column by column fragments)
        "speed_error_rel": (df["speed_hz"] - df["true_speed_hz"]) / df["true_speed_hz"],
        "whirl_error_hz": df["whirl_hz"] - df["true_whirl_hz"],
        "regime_ok": df["regime"] == df["true_regime"]}, index=df.index)
    return pd.concat([df, errors], axis=1)

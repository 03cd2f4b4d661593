"""The generalization suite (``rubexp bench generalize``): regimes on rigs nobody tuned on.

Ten rigs drawn at random with a fixed seed over the physical box of
:mod:`rubexp.bench._rigbox` (mass ratio 0.3-3, f_s/f_r 0.5-3, C 0.3-2 mm, a/C 1.5-6, contact
stiffness 1e6-1e8 N/m, friction 0.05-0.5, e 0.05-0.5 C, noise x0.5-3, 2-20 kHz, records
1-8 s, either spin; the lab box, ``lab=True`` and what ``rubexp bench generalize`` runs, adds
supports Ky/Kx 0.75-1, the drive's speed fluctuation up to +-0.5 %, mains hum at 50 or 60 Hz,
DAQ rates 2.56-20 kHz and a near-miss step whose free 1X is 0.95-1.0 C), each swept up and
down with backward-whirl taps by the simulator, processed with the default settings and
scored against the truth stored in the records:

* per rig and overall, the share of windows whose regime is the truth's majority regime;
* the whirl, within ``max(1 %, one bin)`` of the truth wherever the truth is one whirl line
  (its interquartile spread over the window within the same tolerance);
* the reliability diagram: windows binned by confidence (tenths), the mean confidence and the
  share right in each bin, and the expected calibration error (:func:`calibration_error`:
  the windows' share-weighted gap between the two); the mean and median confidence of right
  and of wrong answers.

:func:`score_suite` is what the test suite runs (tests/pipeline/test_generalize.py).
"""

from __future__ import annotations

import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["SEED", "score_suite", "reliability_table", "reliability_diagram",
           "calibration_error", "per_rig_table", "whirl_one_line", "run"]

#: The suite's seed (drawn once; nothing was tuned on it).
SEED = 42
_BINS = (0.0, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99, 1.0)


def score_suite(root: str | Path, *, n_rigs: int = 10, seed: int = SEED, lab: bool = False
                ) -> pd.DataFrame:
    """Simulate the suite under ``root``, process every run, and join the truth.

    Returns one row per window: the results columns, ``rig``, the ``true_*`` columns and
    ``regime_ok``.
    """
    from rubexp.analysis.truth import compare_with_truth
    from rubexp.bench._rigbox import make_suite
    from rubexp.pipeline.process import process_run

    root = Path(root)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the simulator's penetration warnings: soft contacts
        runs = make_suite(root, n_rigs=n_rigs, seed=seed, lab=lab)
    frames = []
    for r in runs:
        res = process_run(r.path, only=["whirl", "regime"])
        df = compare_with_truth(r.path, res.table)
        df.insert(0, "rig", r.path.name)
        frames.append(df)
    return pd.concat(frames, ignore_index=True)


def whirl_one_line(df: pd.DataFrame) -> pd.DataFrame:
    """The windows whose true whirl is one line, with ``whirl_ok`` (within ``max(1 %, one
    bin)`` of the truth, a bin being ``1 / window length``)."""
    bin_hz = 1.0 / (df["t_end_s"] - df["t_start_s"])
    tol = np.maximum(0.01 * df["true_whirl_hz"].abs(), bin_hz)
    one = df[df["true_whirl_iqr_hz"] <= tol].copy()
    one["whirl_ok"] = (one["whirl_hz"] - one["true_whirl_hz"]).abs() <= tol[one.index]
    return one


def per_rig_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per rig: windows, regime accuracy, whirl accuracy (one-line windows), wrong answers
    with confidence above 0.8."""
    one = whirl_one_line(df)
    rows = []
    for rig, g in df.groupby("rig"):
        o = one[one["rig"] == rig]
        rows.append({"rig": rig, "windows": len(g), "regime_ok": g["regime_ok"].mean(),
                     "whirl_ok": o["whirl_ok"].mean() if len(o) else np.nan,
                     "wrong_confident": int(((~g["regime_ok"]) & (g["confidence"] > 0.8)).sum()),
                     "regimes": ", ".join(sorted(set(g["true_regime"])))})
    rows.append({"rig": "all", "windows": len(df), "regime_ok": df["regime_ok"].mean(),
                 "whirl_ok": one["whirl_ok"].mean(),
                 "wrong_confident": int(((~df["regime_ok"]) & (df["confidence"] > 0.8)).sum()),
                 "regimes": ""})
    return pd.DataFrame(rows)


def reliability_table(df: pd.DataFrame) -> pd.DataFrame:
    """Windows binned by confidence: count and share right per bin."""
    cut = pd.cut(df["confidence"], _BINS, include_lowest=True)
    g = df.groupby(cut, observed=False)["regime_ok"]
    return pd.DataFrame({"windows": g.size(), "right": g.mean()}).reset_index()


#: The reliability diagram's bins: tenths of confidence.
DIAGRAM_BINS = tuple(k / 10 for k in range(11))


def reliability_diagram(df: pd.DataFrame) -> pd.DataFrame:
    """Windows binned by confidence in tenths: count, mean confidence and share right (a
    calibrated confidence has the two equal in every bin)."""
    cut = pd.cut(df["confidence"], DIAGRAM_BINS, include_lowest=True)
    g = df.groupby(cut, observed=False)
    return pd.DataFrame({"windows": g.size(), "mean_confidence": g["confidence"].mean(),
                         "right": g["regime_ok"].mean()}).reset_index()


def calibration_error(df: pd.DataFrame) -> float:
    """The expected calibration error: ``sum_b n_b / N |right_b - mean confidence_b|`` over the
    bins of :func:`reliability_diagram`."""
    d = reliability_diagram(df)
    d = d[d["windows"] > 0]
    n = float(d["windows"].sum())
    return float((d["windows"] / n * (d["right"] - d["mean_confidence"]).abs()).sum()) \
        if n else float("nan")


def run(seed: int = SEED, lab: bool = True) -> str:
    """The benchmark's tables as text (the suite of ``seed``, on the lab box by default)."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        df = score_suite(Path(tmp) / "suite", seed=seed, lab=lab)
    wall = time.perf_counter() - t0
    right, wrong = df[df["regime_ok"]], df[~df["regime_ok"]]
    fmt = {"float_format": lambda v: f"{v:.3f}"}
    box = "lab box" if lab else "box"
    lines = [f"generalization suite: 10 rigs of the {box}, seed {seed}, {len(df)} windows, "
             f"{wall:.0f} s",
             "", per_rig_table(df).to_string(index=False, **fmt),  # type: ignore[arg-type]
             "", "reliability diagram (confidence bin: windows, mean confidence, share right)",
             reliability_diagram(df).to_string(index=False, **fmt),  # type: ignore[arg-type]
             "", f"expected calibration error: {calibration_error(df):.3f}",
             f"confidence: right mean {right['confidence'].mean():.3f}, median "
             f"{right['confidence'].median():.3f}; wrong mean {wrong['confidence'].mean():.3f}"
             f", above 0.8: {int((wrong['confidence'] > 0.8).sum())}"]
    return "\n".join(lines)

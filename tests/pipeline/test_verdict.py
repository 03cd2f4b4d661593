"""The verdict: one ordered list of checks, one decision log per window, and the regime,
confidence, reasons and flags rebuilt from the log alone."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rubexp.pipeline.verdict import (
    CHECK,
    CHECKS,
    FLAG_CAPS,
    KEPT_OUT_OF_FITS,
    Entry,
    Ledger,
    rebuild,
)


def test_the_caps_and_the_fits_come_from_the_one_list() -> None:
    """The flags the results table has always had, each with its cap, every one from a check
    of the list (and every flag of the list a cap or a bound of its own)."""
    assert set(FLAG_CAPS) == {
        "flag_clipped", "flag_dead_channel", "flag_implausible_runout", "flag_spin_reversed",
        "flag_stator_mirrored", "flag_unexplained_whirl", "flag_stator_driven",
        "flag_rolling_off_clearance", "flag_free_orbit_beyond_clearance",
        "flag_contact_radius_off", "flag_one_accelerometer", "flag_sensor_scale_off"}
    assert FLAG_CAPS["flag_implausible_runout"][0] == FLAG_CAPS["flag_sensor_scale_off"][0] == 0.0
    assert FLAG_CAPS["flag_dead_channel"][0] == FLAG_CAPS["flag_one_accelerometer"][0] == 0.5
    assert set(KEPT_OUT_OF_FITS) == set(FLAG_CAPS) - {"flag_clipped", "flag_dead_channel",
                                                      "flag_one_accelerometer"}
    assert [c.name for c in CHECKS][0] == "kinematics"  # the decision comes first
    assert len({c.name for c in CHECKS}) == len(CHECKS)
    assert {c.name for c in CHECKS if c.fails_run} == {"spin", "stator_sense"}


def _row() -> dict:
    return {"record": "r.h5", "window": 0, "regime": "no_rub", "confidence": 0.9,
            "reasons": "", "speed_confidence_cap": 0.8, "speed_source": "nominal",
            "flag_dead_channel": True}


def test_each_cap_is_applied_once_with_its_reason() -> None:
    log = [Entry("kinematics", "decide", regime="no_rub", reason="never at the clearance"),
           Entry("kinematics", "test", 0.9, 0.95, 0.9),
           Entry("speed_source", "cap", 0.8, 1.0, 0.8, cap_reason="speed from nominal"),
           Entry("dead_channel", "flag", 1.0, 0.0, 0.5, cap_reason=CHECK["dead_channel"].why)]
    v = rebuild(log + log[2:])  # the same caps found twice count once
    assert v.regime == "no_rub" and v.confidence == 0.5
    assert v.flags == {"flag_dead_channel": True}
    text = "; ".join(v.reasons)
    assert text.count("capped at 0.5") == 1 and text.count("capped at 0.8") == 1
    assert text.startswith("never at the clearance")
    # a later, milder cap does not lower it again nor add its text
    v2 = rebuild([*log, Entry("free_whirl", "flag", None, None, 0.5, reason="whirls",
                              cap_reason="x")])
    assert v2.confidence == 0.5 and "capped at 0.5: x" not in v2.reasons
    assert v2.flags["flag_unexplained_whirl"] and "whirls" in v2.reasons


def test_the_ledger_renders_its_log_into_the_row() -> None:
    """A window's verdict is written from its log: rendering twice changes nothing."""
    from rubexp.analysis.classify import KinematicTest, RegimeDecision

    row = _row()
    ledger = Ledger()
    ledger.decide(row, RegimeDecision("partial_rub", 0.97, ("touches",),
                                      (KinematicTest("contact_partial", 1.0, 0.95, 0.97),)))
    first = dict(row)
    ledger.render(row)
    assert row == first
    assert row["regime"] == "partial_rub" and row["confidence"] == 0.5
    assert row["flag_low_confidence"]
    ledger.flag(row, "free_whirl", True, "a whirl no free rotor makes")
    assert row["flag_unexplained_whirl"] and "a whirl no free rotor makes" in row["reasons"]


@pytest.fixture(scope="module")
def processed(case1_run_dir: Path, tmp_path_factory: pytest.TempPathFactory):
    from rubexp.pipeline.process import process_run
    from rubexp.results import read_results

    out = tmp_path_factory.mktemp("verdict") / "results"
    process_run(case1_run_dir, out_dir=out, report=False)
    return read_results(out)


def test_every_window_is_rebuilt_from_its_log_alone(processed) -> None:
    """The regime, the confidence, the reasons and every flag of each window, from the
    decision log read back from run.json (and the same log in results.h5)."""
    import h5py

    from rubexp.results import DECISION_LOG_COLUMNS

    log = processed.decision_log
    assert list(log.columns) == list(DECISION_LOG_COLUMNS) and len(log)
    table = processed.table
    assert len(table) > 0
    for _, row in table.iterrows():
        entries = log[(log["record"] == row["record"]) & (log["window"] == row["window"])]
        v = rebuild({k: (None if isinstance(val, float) and np.isnan(val) else val)
                     for k, val in e.items()} for _, e in entries.sort_values("step").iterrows())
        assert v.regime == row["regime"]
        assert v.confidence == pytest.approx(row["confidence"], abs=0, rel=1e-12)
        assert "; ".join(v.reasons) == row["reasons"]
        for flag, value in v.flags.items():
            assert bool(row[flag]) == value, flag
        assert {"kinematics", "speed_source"} <= set(entries["check"])
    with h5py.File(Path(processed.out_dir) / "results.h5", "r") as f:
        g = f["decision_log"]
        stored = {(r.decode() if isinstance(r, bytes) else str(r), int(w), int(k)): b
                  for r, w, k, b in zip(g["record"][...], g["window"][...], g["step"][...],
                                        g["bound"][...], strict=True)}
    assert stored == {(r, int(w), int(k)): b for r, w, k, b in zip(
        log["record"], log["window"], log["step"], log["bound"], strict=True)}

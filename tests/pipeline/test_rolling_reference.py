"""The run's rolling reference: the contact radius's error is common to a run, not random.

A window's slip uncertainty is dominated by the stated tolerance of ``a`` (0.5 %), so a
record slipping 0.9 % slower than rolling sat 1.8 sigma from rolling and was reported
``backward_rolling`` at confidence 0.88 (generalization suite, seed 42, rig-01). The run's
rolling windows show the error of ``a`` as it is in this run: against them the slip is
measured with the windows' own uncertainty (a few 0.01 %), and a decision they contradict
is not trusted.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rubexp.analysis.features import RubFeatures
from rubexp.pipeline.regime_pass import MIN_ROLLING, calibrate_rolling, rolling_reference
from rubexp.pipeline.settings import ProcessSettings

TOL = ProcessSettings().contact_radius_tolerance


def _row(slip: float, measured_sigma: float, regime: str, k: int) -> dict[str, Any]:
    """A full backward window of slip ``slip`` whose measured uncertainty is
    ``measured_sigma`` (the tolerance of ``a`` added in quadrature, as the product does)."""
    sigma = math.hypot(measured_sigma, (1 - slip) * TOL)
    f = RubFeatures(
        speed_hz=10.0, whirl_hz=-30.0, whirl_sigma_hz=1e-3, whirl_ratio=-3.0,
        rate_whirl_hz=-30.0, rate_whirl_sigma_hz=1e-3, directivity=-1.0, direction_z=500.0,
        relative_radius_ratio=1.001, contact_fraction=1.0, contact_threshold_ratio=0.95,
        contact_low_ratio=0.99, contact_high_ratio=1.01, noise_ratio=0.003,
        contact_state="full", contact_confidence=1.0, slip=slip, slip_sigma=sigma,
        rolling_ratio=1 - slip, stator_impulsiveness=1.5, stator_to_rotor=0.5)
    row: dict[str, Any] = {f"feature_{n}": v for n, v in f.to_dict().items()
                           if n not in ("speed_hz", "whirl_hz")}
    row.update(record=f"r{k}", window=0, speed_hz=10.0, whirl_hz=-30.0, regime=regime,
               confidence=0.9, reasons="")
    return row


def test_a_small_slip_is_seen_against_the_runs_rolling_windows() -> None:
    rng = np.random.default_rng(5)
    bias = 0.002  # a off by 0.2 %: well within its stated tolerance
    rows = [_row(bias + 3e-4 * rng.standard_normal(), 3e-4, "backward_rolling", k)
            for k in range(6)]
    rows.append(_row(bias + 0.009, 3e-4, "backward_rolling", 6))  # 1.8 tolerances: "rolling"
    ref, warnings = calibrate_rolling(rows, ProcessSettings(), "run")
    assert ref is not None and ref.used and not warnings
    assert abs(ref.slip - bias) < 3 * ref.sigma and ref.sigma < 5e-4
    assert all(r["regime"] == "backward_rolling" for r in rows[:6])
    assert min(r["confidence"] for r in rows[:6]) > 0.8  # they agree with the reference
    # the tolerance's decision stands (rolling), but the run's own windows say it slips
    assert rows[6]["regime"] == "backward_rolling" and rows[6]["confidence"] < 0.01
    assert abs(rows[6]["slip_vs_run"] - 0.009) < 1e-3 and rows[6]["slip_vs_run_sigma"] < 6e-4
    assert "rolling windows" in rows[6]["reasons"]


def test_no_reference_from_too_few_rolling_windows() -> None:
    rows = [_row(0.0, 3e-4, "backward_rolling", k) for k in range(MIN_ROLLING - 1)]
    rows.append(_row(0.009, 3e-4, "backward_rolling", 9))
    rows.append(_row(0.05, 3e-4, "backward_slipping", 10))
    assert rolling_reference(rows[:MIN_ROLLING - 1] + rows[-1:], TOL) is None
    before = [dict(r) for r in rows]
    ref, _ = calibrate_rolling(rows[:MIN_ROLLING - 1] + rows[-1:], ProcessSettings(), "run")
    assert ref is None
    kept = rows[:MIN_ROLLING - 1] + rows[-1:]
    assert not any(r.pop("flag_contact_radius_off") for r in kept)
    assert kept == before[:MIN_ROLLING - 1] + before[-1:]


def test_a_reference_beyond_the_tolerance_is_not_used_and_said() -> None:
    # beyond 3 x 0.5 %, and rolling by each window's own test (slip within 3 of its sigma)
    rows = [_row(0.03, 0.012, "backward_rolling", k) for k in range(5)]
    before = [dict(r) for r in rows]
    ref, warnings = calibrate_rolling(rows, ProcessSettings(), "run")
    assert ref is not None and not ref.used and ref.source == "rolling"
    assert len(warnings) == 1 and "contact_radius_mm" in warnings[0][1]
    # the regimes stay the tolerance's decision; their confidence no longer stands
    assert [r["regime"] for r in rows] == [r["regime"] for r in before]
    assert all(r["flag_contact_radius_off"] and r["confidence"] <= 0.5 for r in rows)
    assert all("a = 0.97 x rig.toml's" in r["reasons"] for r in rows)


def _at(row: dict[str, Any], speed_hz: float) -> dict[str, Any]:
    return {**row, "speed_hz": speed_hz, "whirl_hz": -3.0 * speed_hz}


def test_a_contact_radius_too_large_shows_as_one_slip_at_every_speed() -> None:
    """a 10 % too large in rig.toml: every rolling window slips +9.1 % alike and is called
    slipping (the case-1 sample so: 41 rolling windows from 4.5 to 20 Hz, all
    ``backward_slipping`` at confidence 0.68-1, with exit 0). The common slip across speeds is
    rolling against a wrong a; a true slip changes with the speed by many of its sigma."""
    rng = np.random.default_rng(3)
    speeds = np.linspace(4.5, 20.0, 8)
    rows = [_at(_row(0.0909 + 3e-4 * rng.standard_normal(), 3e-4, "backward_slipping", k), v)
            for k, v in enumerate(speeds)]
    rows += [_at(_row(0.12 + 0.08 * k, 3e-4, "backward_slipping", 10 + k), 6.0 + 0.5 * k)
             for k in range(4)]  # slipping truly: the slip grows with the speed
    ref, warnings = calibrate_rolling(rows, ProcessSettings(), "run")
    assert ref is not None and ref.source == "common_slip" and not ref.used
    assert ref.n_windows == len(speeds) and abs(ref.slip - 0.0909) < 3 * ref.sigma
    assert ref.speeds_hz == (4.5, 20.0)
    (why,) = [w for _, w in warnings]
    assert "slip alike" in why and "a = 0.909" in why and "contact_radius_mm" in why
    assert all(r["flag_contact_radius_off"] and r["confidence"] <= 0.5 for r in rows)


def test_no_common_slip_from_one_speed_or_from_slips_that_follow_the_speed() -> None:
    one_speed = [_row(0.05, 3e-4, "backward_slipping", k) for k in range(6)]  # up and down
    assert rolling_reference(one_speed, TOL) is None
    following = [_at(_row(0.1 + 0.01 * k, 3e-4, "backward_slipping", k), 5.0 + k)
                 for k in range(8)]  # 0.01 apart: 24 of their sigma
    assert rolling_reference(following, TOL) is None
    ref, warnings = calibrate_rolling(following, ProcessSettings(), "run")
    assert ref is None and not warnings
    assert not any(r["flag_contact_radius_off"] for r in following)


def test_the_case1_sample_with_its_contact_radius_a_tenth_too_large(tmp_path: Path) -> None:
    """rig.toml's contact radius 3.52 mm for the true 3.2 mm: before the common slip, its 41
    rolling windows came out ``backward_slipping`` at confidence 0.68-1, with exit 0, and the
    friction coefficient was measured on them (0.108 for the true 0.3). Now the run says the
    rig's a is 0.909 of itself (3.2 / 3.52 = 0.9091) and no window is wrong at 0.7 or more."""
    from rubexp.analysis.truth import compare_with_truth
    from rubexp.pipeline.process import process_run

    samples = Path(__file__).resolve().parents[2] / "data_samples" / "choi1994-case1"
    run = tmp_path / "run"
    shutil.copytree(samples, run, ignore=shutil.ignore_patterns("results"))
    text = (run / "rig.toml").read_text()
    assert "contact_radius_mm = 3.2\n" in text
    (run / "rig.toml").write_text(text.replace("contact_radius_mm = 3.2\n",
                                               "contact_radius_mm = 3.52\n"))
    res = process_run(run, report=False, jobs=2, only=["regime"])
    ref = res.run_level["rolling_reference"]
    assert ref["source"] == "common_slip" and not ref["used"] and ref["n_windows"] >= 30
    assert 1 - ref["slip"] == pytest.approx(3.2 / 3.52, abs=3 * ref["sigma"] + 1e-3)
    assert any("slip alike" in w and "contact_radius_mm" in w for _, w in res.warnings)
    df = compare_with_truth(run, res.table)
    wrong = df[~df["regime_ok"]]
    assert len(wrong) >= 30 and not (wrong["confidence"] >= 0.7).any()


def test_a_window_is_held_against_how_far_rolling_windows_stray_one_by_one() -> None:
    """Rolling windows whose slips scatter by 0.2 % from one speed to the next (far beyond
    their measured 0.03 %: the contact's compliance and the radius's errors vary with the
    speed) show what one more rolling window may stray: on the lab box four rolling windows
    0.2-0.8 % from their run's reference were put at confidence 0.000-0.012 against the
    reference's own uncertainty (the median's, the scatter over sqrt(n))."""
    rng = np.random.default_rng(11)
    rows = [_row(2e-3 * rng.standard_normal(), 3e-4, "backward_rolling", k) for k in range(8)]
    rows.append(_row(0.0035, 3e-4, "backward_rolling", 8))
    ref, _ = calibrate_rolling(rows, ProcessSettings(), "run")
    assert ref is not None and ref.used
    assert ref.scatter == pytest.approx(2e-3, rel=0.6)
    assert ref.sigma < ref.scatter  # the median's uncertainty is the smaller
    assert rows[8]["slip_vs_run_sigma"] > ref.scatter
    assert rows[8]["confidence"] > 0.5

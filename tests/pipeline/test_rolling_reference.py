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
from typing import Any

import numpy as np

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
    assert rows[:MIN_ROLLING - 1] + rows[-1:] == before[:MIN_ROLLING - 1] + before[-1:]


def test_a_reference_beyond_the_tolerance_is_not_used_and_said() -> None:
    rows = [_row(0.03, 3e-4, "backward_rolling", k) for k in range(5)]  # beyond 3 x 0.5 %
    before = [dict(r) for r in rows]
    ref, warnings = calibrate_rolling(rows, ProcessSettings(), "run")
    assert ref is not None and not ref.used
    assert len(warnings) == 1 and "contact_radius_mm" in warnings[0][1]
    assert rows == before

"""Tooth-signature alignment recovers which tooth a record started on."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rubexp.analysis.phase import tooth_offset, tooth_signature


def _pulses(errors: np.ndarray, start_tooth: int, n_rev: int, speed_hz: float,
            jitter_s: float, rng: np.random.Generator) -> np.ndarray:
    teeth = errors.size
    # angle of tooth k edge: (k + errors[k]) / teeth revolutions
    k = np.arange(start_tooth, start_tooth + n_rev * teeth + 1)
    rev = (k + errors[k % teeth]) / teeth
    return rev / speed_hz + rng.normal(0, jitter_s, k.size)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 59), st.integers(0, 2**31 - 1))
def test_offset_recovered(start: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    errors = rng.normal(0, 0.02, 60)  # 2 % of a tooth pitch spacing error (typical gear)
    ref = tooth_signature(_pulses(errors, 0, 10, 12.0, 2e-6, rng), 60)
    sig = tooth_signature(_pulses(errors, start, 10, 12.0, 2e-6, rng), 60)
    assert ref is not None and sig is not None
    al = tooth_offset(ref, sig)
    assert al.distinct
    assert al.offset == start


def test_perfect_gear_is_not_distinct() -> None:
    rng = np.random.default_rng(1)
    errors = np.zeros(60)
    ref = tooth_signature(_pulses(errors, 0, 10, 12.0, 5e-6, rng), 60)
    sig = tooth_signature(_pulses(errors, 7, 10, 12.0, 5e-6, rng), 60)
    assert ref is not None and sig is not None
    assert not tooth_offset(ref, sig).distinct


def test_too_short_gives_none() -> None:
    assert tooth_signature(np.arange(70) / 720.0, 60) is None

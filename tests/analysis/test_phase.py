"""Tooth-signature alignment recovers which tooth a record started on."""

from __future__ import annotations

import numpy as np
import pytest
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


def test_phase_groups_align_or_keep_their_own() -> None:
    """Records whose signature matches the reference join its group with both 1X vectors
    turned by their tooth offset (forward by exp(-2 pi i m / 60), backward the other way);
    a perfect gear's record and one without a gear keep a group of their own, with a note."""
    from rubexp.analysis.phase import TOOTH_GROUP, BaselinePoint, phase_groups

    rng = np.random.default_rng(5)
    errors = rng.normal(0, 0.02, 60)
    ref = BaselinePoint("a", 12.0, 1 + 0j, _pulses(errors, 0, 10, 12.0, 2e-6, rng),
                        backward_m=0.1 + 0j)
    moved = BaselinePoint("b", 12.0, 1 + 0j, _pulses(errors, 7, 10, 12.0, 2e-6, rng),
                          backward_m=0.1 + 0j)
    weak = BaselinePoint("c", 12.0, 1 + 0j, _pulses(np.zeros(60), 3, 10, 12.0, 2e-6, rng))
    gearless = BaselinePoint("d", 12.0, 1 + 0j, np.zeros(0), speed_source="orbit_1x")
    points, groups, notes = phase_groups([ref, moved, weak, gearless], 60)
    assert groups[:2] == [TOOTH_GROUP, TOOTH_GROUP]
    assert len({groups[2], groups[3], TOOTH_GROUP}) == 3
    turn = np.exp(-2j * np.pi * 7 / 60)
    assert points[1].vector_m == pytest.approx(turn)
    assert points[1].backward_m == pytest.approx(0.1 * np.conj(turn))
    assert moved.vector_m == 1 + 0j  # the input is not modified
    assert [n[0] for n in notes] == ["c", "d"]
    assert "too weak" in notes[0][1] and "no shaft angle" in notes[1][1]

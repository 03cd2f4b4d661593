"""The normal force of a full contact against zero (rubexp.analysis.contact_hold): a force
held above zero is a full contact, one at zero part of the time a partial rub whose gaps the
radius does not resolve."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rubexp.analysis.contact_hold import contact_hold

FS, BAND, HP = 5000.0, 200.0, 4.0
C = 1e-3


def _window(n2_over_n0: float, *, noise_n: float = 0.05, seconds: float = 4.0,
            seed: int = 0, low_n: float = 0.0) -> tuple[np.ndarray, np.ndarray, float]:
    """A synchronous whirl at 15 Hz pressed with ``N = 5 (1 + r cos 2 Omega t)`` N, clipped
    at zero (the rotor away from the bore), with 10 % friction, accelerometer-like noise and
    ``low_n`` of force below the high-pass; and the true share of the time away."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * FS)) / FS
    w = 2 * math.pi * 15.0
    normal = np.maximum(5.0 * (1 + n2_over_n0 * np.cos(2 * w * t)), 0.0)
    n = np.exp(1j * w * t)
    force = normal * n * (1 + 0.1j)
    force = force + noise_n * (rng.standard_normal(t.size) + 1j * rng.standard_normal(t.size))
    force = force + low_n * np.exp(2j * math.pi * 1.5 * t)
    return force, C * n, float(np.mean(normal == 0))


def test_a_held_force_is_a_full_contact() -> None:
    force, z, away = _window(0.7)  # the force's lowest 1.5 N, far above its noise
    h = contact_hold(force, z, FS, BAND, HP)
    assert away == 0.0
    assert h.resolved
    assert h.away_share == 0.0
    assert h.probability > 0.999
    assert h.lowest_force_n == pytest.approx(1.5, abs=0.3)


@pytest.mark.parametrize("ratio", [1.1, 1.5, 3.0])
def test_a_force_at_zero_part_of_the_time_is_no_full_contact(ratio: float) -> None:
    force, z, away = _window(ratio)
    h = contact_hold(force, z, FS, BAND, HP)
    assert away > 0.05
    assert h.resolved
    assert h.probability < 0.01
    # the share away read from the values below zero, within the noise's smear
    assert h.away_share == pytest.approx(away, abs=0.05 + 0.2 * away)


def test_a_force_the_integration_does_not_measure_says_nothing() -> None:
    """Force below the stator's high-pass (its quasi-static estimate) as large as the
    contact's: the mean does not stand clear of that uncertainty, so no probability."""
    force, z, _ = _window(0.7, low_n=4.0)
    h = contact_hold(force, z, FS, BAND, HP)
    assert not h.resolved
    assert math.isnan(h.probability)


def test_a_short_window_clear_of_zero_holds() -> None:
    """0.5 s (200 values of the band): none below zero and each 20 sigma clear of it."""
    force, z, _ = _window(0.5, seconds=0.5)
    h = contact_hold(force, z, FS, BAND, HP)
    assert h.probability > 0.99


@settings(max_examples=25, deadline=None)
@given(angle=st.floats(0.0, 2 * math.pi), ratio=st.sampled_from([0.7, 2.0]))
def test_the_frame_does_not_matter(angle: float, ratio: float) -> None:
    """Rotating force and orbit together changes no statistic (rotation invariance)."""
    force, z, _ = _window(ratio, seconds=1.0)
    a = contact_hold(force, z, FS, BAND, HP)
    r = np.exp(1j * angle)
    b = contact_hold(force * r, z * r, FS, BAND, HP)
    assert b.mean_force_n == pytest.approx(a.mean_force_n, rel=1e-9)
    assert b.away_share == a.away_share
    assert (math.isnan(a.probability) and math.isnan(b.probability)) or \
        b.probability == pytest.approx(a.probability, rel=1e-9, abs=1e-12)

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
    # the whole force (normal and 10 % friction) never comes near zero either
    assert h.lowest_magnitude_n == pytest.approx(1.5 * math.hypot(1, 0.1), abs=0.3)


@pytest.mark.parametrize("ratio", [1.1, 1.5, 3.0])
def test_a_force_at_zero_part_of_the_time_is_no_full_contact(ratio: float) -> None:
    force, z, away = _window(ratio)
    h = contact_hold(force, z, FS, BAND, HP)
    assert away > 0.05
    assert h.resolved
    assert h.probability < 0.01
    # the share away read from the values below zero, within the noise's smear
    assert h.away_share == pytest.approx(away, abs=0.05 + 0.2 * away)
    # in the gaps the whole force is at its noise
    assert h.lowest_magnitude_n <= h.sigma_n


def test_a_force_the_integration_does_not_measure_says_nothing() -> None:
    """Force below the stator's high-pass (its quasi-static estimate) as large as the
    contact's: the mean does not stand clear of that uncertainty, so no probability."""
    force, z, _ = _window(0.7, low_n=4.0)
    h = contact_hold(force, z, FS, BAND, HP)
    assert not h.resolved
    assert h.columns()["hold_resolved"] is False


def test_an_unresolved_force_at_zero_leaves_a_coin_toss() -> None:
    """A synchronous rub at the bore whose normal force (0.13 N) is 2.5 times its
    uncertainty and at zero 29 % of the time (lab box seed 625563402, rig 0, truth partial
    rub): it came out forward_whirl at 0.84-0.94; the force cannot decide, but it leaves
    the full contact no more than a coin toss."""
    from rubexp.analysis.classify import KinematicTest, RegimeDecision, weigh_lift_off

    d = RegimeDecision("forward_whirl", 0.94, ("full contact (100.0 %)",),
                       (KinematicTest("contact_full", 0.93, 0.87, 0.94),))
    out = weigh_lift_off(d, 0.13, -0.18, 0.052, 0.29, 0.0, resolved=False)
    assert out.regime == "forward_whirl" and out.confidence == 0.5
    assert "force_held" in [t.name for t in out.tests]
    # a resolved force at zero that long is a partial rub
    flipped = weigh_lift_off(d, 0.5, -0.18, 0.052, 0.29, 0.0, resolved=True)
    assert flipped.regime == "partial_rub" and flipped.confidence == 1.0
    # and an unresolved force that never touches zero says nothing
    assert weigh_lift_off(d, 0.13, 0.01, 0.052, 0.0, 0.99, resolved=False) is d


def test_a_force_clear_of_zero_decides_a_contact_the_radius_blurs() -> None:
    """A slipping full contact whose relative radius spreads 0.70-1.29 C, far beyond its noise
    model (orbit consistency 0, its contact test 0), while the normal force, 0.39 N +- 0.033
    N, never comes within 3.2 sigma of zero (lab box seed 1225, rig 3, 3.16 Hz, truth slipping
    throughout): right at confidence 0 before; the force decides the contact, so the
    confidence is the force's. A force that dips within 3 sigma of zero decides nothing
    (seed 633647088, rig 2: a partial rub, its lowest 1.07 sigma), nor does one for a
    partial contact."""
    from rubexp.analysis.classify import KinematicTest, RegimeDecision, weigh_lift_off

    tests = (KinematicTest("contact_full", 0.70, 0.685, 0.0),
             KinematicTest("whirl_sense", 201.8, 0.0, 1.0),
             KinematicTest("slip_z", 50.4, 3.0, 1.0))
    d = RegimeDecision("backward_slipping", 0.0, ("full contact (100.0 %)",), tests)
    out = weigh_lift_off(d, 0.392, 0.105, 0.0329, 0.0, 0.9946, consistency=0.0)
    assert out.regime == "backward_slipping"
    assert out.confidence == pytest.approx(0.9946)
    assert {t.name: t.confidence for t in out.tests}["contact_full"] == pytest.approx(0.9946)
    assert any("clear of zero" in r for r in out.reasons)
    # the whirl's own tests still bound it
    weak = RegimeDecision("backward_slipping", 0.0, d.reasons,
                          (*tests[:2], KinematicTest("slip_z", 3.2, 3.0, 0.58)))
    assert weigh_lift_off(weak, 0.392, 0.105, 0.0329, 0.0, 0.9946).confidence == \
        pytest.approx(0.58)
    # lowest 1.07 sigma above zero: the radius's doubt stands
    dip = weigh_lift_off(d, 7.89, 0.807, 0.753, 0.0, 0.875, consistency=0.0)
    assert dip.confidence == 0.0
    partial = RegimeDecision("partial_rub", 0.0, ("at the clearance 60.0 % of the time",),
                             (KinematicTest("contact_partial", 1.2, 0.9, 0.0),))
    assert weigh_lift_off(partial, 2.7, -1.0, 0.3, 0.45, 0.0) is partial


def test_a_gap_of_the_whole_force_backs_a_partial_contact_the_radius_blurs() -> None:
    """A partial rub away from the bore 56 % of the time whose radius spreads beyond its
    noise model (orbit consistency 0; issue-10 box seed 42, rig 9, 11.35 Hz): right at
    confidence 0 before. Its normal force is at zero in the gaps and so is the whole contact
    force (0.05 sigma): the force shows the gaps, and the partial contact is the force's
    1 - held. A normal force at zero while the whole force stays 1.75 sigma clear of it is a
    projection on a wrong direction (case-1 sample, x proximeter's scale halved: a slipping
    rotor read as a partial rub), and backs nothing."""
    from rubexp.analysis.classify import KinematicTest, RegimeDecision, weigh_lift_off

    d = RegimeDecision("partial_rub", 0.0, ("at the clearance 43.0 % of the time",),
                       (KinematicTest("contact_partial", 1.21, 0.93, 0.0),))
    out = weigh_lift_off(d, 9.80, -4.1, 1.17, 0.56, 0.0, consistency=0.0,
                         magnitude_n=0.06)
    assert out.regime == "partial_rub" and out.confidence == 1.0
    assert any("whole contact force" in r for r in out.reasons)
    assert weigh_lift_off(d, 5.66, -0.44, 1.10, 0.028, 0.048, consistency=0.57,
                          magnitude_n=1.93) is d
    # nor does an unresolved force, or one that holds
    assert weigh_lift_off(d, 2.0, -4.1, 1.17, 0.56, 0.0, magnitude_n=0.06,
                          resolved=False) is d
    assert weigh_lift_off(d, 9.80, 2.0, 0.1, 0.0, 0.99, magnitude_n=0.06) is d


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
    assert b.lowest_magnitude_n == pytest.approx(a.lowest_magnitude_n, rel=1e-9)
    assert (math.isnan(a.probability) and math.isnan(b.probability)) or \
        b.probability == pytest.approx(a.probability, rel=1e-9, abs=1e-12)

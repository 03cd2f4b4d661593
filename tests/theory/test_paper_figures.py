"""Every figure of the theory-notes table, from the bundled cases.

Tolerances are the issue's: crossings 0.5 %, transition rotor speeds 3 % (a = 3.2 mm; the
paper's speeds fit a = 3.15-3.2 mm, i.e. a 1.6 % spread), Omega_slip 5 % of the paper's 10.6 Hz.
Each speed is checked twice: against the paper's value and against the notes' closed form
(C f / a), the latter more tightly where damping only moves it by tenths of a percent.
"""

from __future__ import annotations

import pytest

from rubexp.rig import load_rig
from rubexp.theory import (
    crossing_frequencies,
    normal_force_bands_hz,
    omega_slip_hz,
    receptance_crossings_hz,
    regimes_at,
    transitions,
)

CASE1 = load_rig("choi1994-case1")
CASE2 = load_rig("choi1994-case2")


def c_over_a(rig):  # rotor speed per whirl speed for rolling, Omega = C |w| / a
    return rig.clearance_m / rig.contact_radius_m


def test_crossings_case1() -> None:
    plus, minus = crossing_frequencies(CASE1)
    assert plus == pytest.approx(19.5, rel=5e-3)
    assert minus == pytest.approx(34.1, rel=5e-3)
    assert plus == pytest.approx(19.50, abs=0.005)  # notes' re-derivation, 2 decimals
    assert minus == pytest.approx(34.11, abs=0.005)


def test_crossings_case2() -> None:
    plus, minus = crossing_frequencies(CASE2)
    assert plus == pytest.approx(14.3, rel=5e-3)
    assert plus == pytest.approx(14.26, abs=0.005)
    assert minus is None


def test_damped_crossings_close_to_undamped() -> None:
    # light damping (eta <= 0.08) moves the receptance crossings by well under 1 %
    plus, minus = crossing_frequencies(CASE1)
    damped = receptance_crossings_hz(CASE1)
    assert damped == pytest.approx([plus, minus], rel=1e-2)
    assert receptance_crossings_hz(CASE2) == pytest.approx([crossing_frequencies(CASE2)[0]],
                                                           rel=1e-3)


def test_positive_normal_force_bands_case1() -> None:
    # notes: 11.71-19.64 Hz and above 22.87 Hz (damped); printed to 2 decimals -> 0.5 %
    (lo1, hi1), (lo2, hi2) = normal_force_bands_hz(CASE1)
    assert lo1 == pytest.approx(11.71, rel=5e-3)
    assert hi1 == pytest.approx(19.64, rel=5e-3)
    assert lo2 == pytest.approx(22.87, rel=5e-3)
    assert hi2 is None
    # paper: w_r < w < w_rs and w > w_s
    assert lo1 == pytest.approx(CASE1.rotor_natural_frequency_hz, rel=5e-3)
    assert lo2 == pytest.approx(CASE1.stator_natural_frequency_hz, rel=1e-2)


def test_transitions_case1() -> None:
    t = transitions(CASE1)
    plus, minus = crossing_frequencies(CASE1)
    k = c_over_a(CASE1)
    assert t.backward_rolling_from_hz == pytest.approx(3.86, rel=0.03)
    assert t.backward_rolling_from_hz == pytest.approx(k * CASE1.rotor_natural_frequency_hz,
                                                       rel=5e-3)
    assert t.backward_slipping_from_hz == pytest.approx(6.4, rel=0.03)
    assert t.backward_slipping_from_hz == pytest.approx(k * plus, rel=5e-3)
    assert t.backward_slipping_whirl_hz == pytest.approx(-plus)
    assert t.rolling_down_to_hz == pytest.approx(11.2, rel=0.03)
    assert t.rolling_down_to_hz == pytest.approx(k * minus, rel=5e-3)


def test_omega_slip_case1() -> None:
    o = omega_slip_hz(CASE1)
    assert o == pytest.approx(10.6, rel=0.05)  # paper
    assert o == pytest.approx(10.4, abs=0.05)  # notes' re-derivation, printed to 0.1 Hz
    assert transitions(CASE1).backward_slipping_to_hz == pytest.approx(o)


def test_transitions_case2() -> None:
    t = transitions(CASE2)
    k = c_over_a(CASE2)
    assert t.backward_rolling_from_hz == pytest.approx(4.3, rel=0.03)
    assert t.backward_rolling_from_hz == pytest.approx(4.34, rel=0.01)  # C f_r / a
    assert k * t.w_rs_plus_hz == pytest.approx(3.8, rel=0.03)
    assert k * t.w_rs_plus_hz == pytest.approx(3.73, abs=0.005)
    assert t.backward_slipping_from_hz is None  # paper: no backward slipping
    assert t.w_rs_minus_hz is None


def test_forward_and_partial_bands() -> None:
    # case 2: forward synchronous whirl w_s < Omega < w_rs+ (paper 11.9-14.3 Hz)
    (lo, hi), = transitions(CASE2).forward_whirl_bands_hz
    assert lo == pytest.approx(11.9, rel=0.03)
    assert hi == pytest.approx(14.3, rel=0.03)
    # case 1: partial rub where the free rotor reaches the clearance (measured 9.7-16.3 Hz)
    t1 = transitions(CASE1)
    lo1, hi1 = t1.free_contact_band_hz
    assert lo1 == pytest.approx(9.7, rel=0.03)
    assert hi1 == pytest.approx(16.3, rel=0.03)
    # ... and no forward full rub there: the forward band lies between w_s and w_rs-
    for blo, _bhi in t1.forward_whirl_bands_hz:
        assert blo > hi1


def test_regimes_hysteresis_case1() -> None:
    speeds = [3.0, 5.0, 8.0, 10.0, 10.8, 13.0, 20.0]
    up = regimes_at(CASE1, speeds, "up")
    down = regimes_at(CASE1, speeds, "down")
    assert up["backward_rolling"].tolist() == [False, True, False, False, False, False, False]
    assert up["backward_slipping"].tolist() == [False, False, True, True, False, False, False]
    # coast-down: rolling holds from high speed to C w_rs- / a = 11.0 Hz, then slips
    assert down["backward_rolling"].tolist() == [False, True, False, False, False, True, True]
    assert down["backward_slipping"].tolist() == [False, False, True, True, True, False, False]
    assert up["partial_rub"].tolist() == [False, False, False, True, True, True, False]
    assert (up["no_rub"] == ~up["partial_rub"]).all()


def test_friction_criterion_reported_and_differs() -> None:
    t = transitions(CASE1)
    w = t.slipping_whirl_friction_hz
    assert w is not None and -t.w_rs_plus_hz < w < 0
    # Black's limit sets slip in before the receptance crossing (|T/N| grows towards w_rs+)
    assert t.friction_backward_slipping_from_hz < t.backward_slipping_from_hz
    assert any("backward slipping" in s for s in t.criteria_disagree)
    tf = transitions(CASE1, "friction")
    assert tf.backward_slipping_from_hz == pytest.approx(t.friction_backward_slipping_from_hz)

"""Emergent regimes, hysteresis, triggers, chaining and bad input of the contact simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rubexp._validate import RubexpError, SettingsError
from rubexp.record import REGIMES
from rubexp.rig import load_rig
from rubexp.sim.dynamics import SimState, Trigger, simulate_motion
from rubexp.sim.profiles import SpeedProfile
from rubexp.sim.settings import ContactSettings, IntegratorSettings

CASE1 = load_rig("choi1994-case1")
CASE2 = load_rig("choi1994-case2")
CODE = {n: i for i, n in enumerate(REGIMES)}
FS = 4000.0
#: Penetration guaranteed by the default contact stiffness (1e7 N/m), as a fraction of C:
#: continuous contact (rolling, slipping, forward full rub; N up to ~20 N, measured <= 0.3 %)
#: and impacts in partial rub (peaks of N ~ 200 N, measured <= 1.9 %).
MAX_PENETRATION_CONTINUOUS = 0.005
MAX_PENETRATION_IMPACT = 0.025


def _check_penetration(motion, rig) -> None:  # noqa: ANN001
    limit = (MAX_PENETRATION_CONTINUOUS if motion.in_contact.all() else MAX_PENETRATION_IMPACT)
    assert motion.attrs["max_penetration_m"] < limit * rig.clearance_m


def _majority(motion) -> str:  # noqa: ANN001
    return REGIMES[int(np.bincount(motion.regime, minlength=len(REGIMES)).argmax())]


def _step(rig, speed_hz, state, seconds=1.0, settle=2.0):  # noqa: ANN001, ANN202
    return simulate_motion(rig, SpeedProfile.steady(speed_hz), seconds, settle_s=settle,
                           initial_state=state, output_rate_hz=FS)


def test_free_whirl_below_contact() -> None:
    # settle 12 s: the start-up free whirl at 11.7 Hz decays as exp(-0.735 t) to 1.5e-4
    motion, _ = simulate_motion(CASE1, SpeedProfile.steady(5.0), 1.0, settle_s=12.0,
                                output_rate_hz=FS)
    assert not motion.in_contact.any()
    assert (motion.regime == CODE["no_rub"]).all()
    assert np.median(motion.whirl_hz) == pytest.approx(5.0, rel=2e-3)  # forward 1X
    assert np.all(motion.normal_force_n == 0) and np.all(motion.tangential_force_n == 0)


def test_forward_synchronous_full_rub_case2() -> None:
    # case 2: the paper sees forward whirl from 11.9 to 14.3 Hz; from rest at 13 Hz the
    # unbalance drives the rotor into synchronous full rub
    motion, _ = _step(CASE2, 13.0, None, settle=3.0)
    assert motion.in_contact.all()
    assert (motion.regime == CODE["forward_whirl"]).all()
    assert np.median(motion.whirl_hz) == pytest.approx(13.0, rel=1e-3)
    _check_penetration(motion, CASE2)


def test_partial_rub_after_tap_case1() -> None:
    # case 1 at 10 Hz after a backward tap: rolling is unstable there on the way up, the
    # rotor bounces (intermittent impacts) instead of keeping contact
    motion, _ = _step(CASE2, 13.0, None, settle=3.0)  # steady forward full rub, for scale
    tapped, _ = simulate_motion(CASE1, SpeedProfile.steady(10.0), 1.0, settle_s=2.0,
                                initial_state=_step(CASE1, 9.0, SimState.backward_whirl(
                                    CASE1, 6.0), settle=2.0)[1], output_rate_hz=FS)
    frac = tapped.in_contact.mean()
    assert 0.1 < frac < 0.9
    assert _majority(tapped) == "partial_rub"
    # impacts: the stator acceleration peaks far above its level in steady forward full rub
    assert np.max(np.abs(tapped.stator_acceleration_m_s2)) > 5 * np.max(
        np.abs(motion.stator_acceleration_m_s2))
    _check_penetration(tapped, CASE1)


def test_case1_hysteresis_up_and_down() -> None:
    # run-up with backward whirl triggered early: rolling at 5 Hz, dry whip (whirl locked near
    # -18 Hz, below the coupled natural frequency 19.5 Hz) at 8 and 9 Hz, then contact breaks
    # up (partial rub) by 10 Hz. Coast-down from rolling at 13 Hz: rolling holds at 10 Hz.
    up: dict[float, tuple[str, float]] = {}
    state = SimState.backward_whirl(CASE1, 5.0)
    for f in (5.0, 7.0, 8.0, 9.0, 10.0):
        m, state = _step(CASE1, f, state)
        up[f] = (_majority(m), float(np.median(m.whirl_hz)))
        _check_penetration(m, CASE1)
    down: dict[float, tuple[str, float]] = {}
    state = SimState.backward_whirl(CASE1, 13.0)
    for f in (13.0, 11.0, 10.0):
        m, state = _step(CASE1, f, state)
        down[f] = (_majority(m), float(np.median(m.whirl_hz)))
        _check_penetration(m, CASE1)
    assert up[5.0][0] == "backward_rolling"
    for f in (7.0, 8.0, 9.0):
        assert up[f][0] == "backward_slipping"
        assert -19.5 < up[f][1] < -17.0  # locked near w_rs+, not at -a Omega / C
    assert up[10.0][0] == "partial_rub"
    for f in (13.0, 11.0, 10.0):
        assert down[f][0] == "backward_rolling"
        rolling = -CASE1.contact_radius_m * f / CASE1.clearance_m
        assert down[f][1] == pytest.approx(rolling, rel=5e-3)  # compliance: < 0.5 %


def test_backward_whirl_trigger_and_impulse() -> None:
    base, _ = simulate_motion(CASE1, SpeedProfile.steady(5.0), 2.0, settle_s=1.0,
                              output_rate_hz=FS)
    kicked, _ = simulate_motion(CASE1, SpeedProfile.steady(5.0), 2.0, settle_s=1.0,
                                output_rate_hz=FS,
                                triggers=[Trigger(0.25, backward_whirl=True)])
    assert not base.in_contact.any()
    assert not kicked.in_contact[: int(0.25 * FS)].any()
    late = slice(int(1.0 * FS), None)
    assert (kicked.regime[late] == CODE["backward_rolling"]).all()
    # an impulse J changes the rotor velocity by J / M_r at its instant, nothing else
    j = 0.01 + 0.02j
    tap, _ = simulate_motion(CASE1, SpeedProfile.steady(5.0), 0.5, output_rate_hz=FS,
                             triggers=[Trigger(0.25, impulse_n_s=j)])
    ref, _ = simulate_motion(CASE1, SpeedProfile.steady(5.0), 0.5, output_rate_hz=FS)
    k = int(0.25 * FS)
    assert np.allclose(tap.rotor_m[:k], ref.rotor_m[:k], rtol=0, atol=1e-12)
    # samples after the tap start from the kicked state; compare the first one at the instant
    assert tap.rotor_velocity_m_s[k] - ref.rotor_velocity_m_s[k] == pytest.approx(
        j / CASE1.rotor_mass_kg, rel=1e-6)


def test_chained_runs_continue_the_state() -> None:
    # a stepped sweep continues from the previous end state: two 0.5 s runs equal one 1 s run
    # up to the integrator tolerance (rtol 1e-7; 1e-3 of C is far above it, far below motion)
    prof = SpeedProfile.ramp(6.0, 8.0, 1.0)
    start = SimState.backward_whirl(CASE1, 6.0)
    one, end_one = simulate_motion(CASE1, prof, 1.0, initial_state=start, output_rate_hz=FS)
    first, mid = simulate_motion(CASE1, prof, 0.5, initial_state=start, output_rate_hz=FS)
    later = SpeedProfile.ramp(7.0, 8.0, 0.5)
    second, end_two = simulate_motion(CASE1, later, 0.5, initial_state=mid, output_rate_hz=FS)
    joined = np.concatenate([first.rotor_m, second.rotor_m])
    assert np.max(np.abs(joined - one.rotor_m)) < 1e-3 * CASE1.clearance_m
    assert end_two.shaft_angle_rad == pytest.approx(end_one.shaft_angle_rad, rel=1e-12)
    assert end_two.time_s == pytest.approx(1.0)
    # the shaft angle is the profile's exact integral, continued from the start state
    np.testing.assert_allclose(one.shaft_angle_rad, prof.angle_rad(one.time_s), atol=1e-9)
    np.testing.assert_allclose(one.speed_hz, prof.speed_hz(one.time_s))


def test_labels_and_outputs_are_consistent() -> None:
    motion, _ = _step(CASE1, 8.0, SimState.backward_whirl(CASE1, 8.0), settle=1.0)
    for name in ("rotor_m", "stator_m", "normal_force_n", "tangential_force_n",
                 "slip_velocity_m_s", "stator_acceleration_m_s2", "whirl_hz"):
        arr = getattr(motion, name)
        assert arr.shape == (motion.n_samples,) and np.all(np.isfinite(arr))
    assert motion.regime.dtype == np.int8
    np.testing.assert_array_equal(motion.in_contact, motion.normal_force_n > 0)
    # Coulomb cone everywhere
    mu = motion.attrs["friction_coefficient"]
    assert np.all(np.abs(motion.tangential_force_n) <= mu * motion.normal_force_n + 1e-12)
    # slip velocity is a Omega + tangential relative velocity of the centres
    d = motion.rotor_m - motion.stator_m
    dv = motion.rotor_velocity_m_s - motion.stator_velocity_m_s
    vt = (np.conj(d / np.abs(d)) * dv).imag + CASE1.contact_radius_m * 2 * math.pi * 8.0
    np.testing.assert_allclose(motion.slip_velocity_m_s, vt, rtol=1e-9, atol=1e-12)


def test_stiffer_contact_penetrates_less() -> None:
    rig = CASE1.replace(eccentricity_m=0.0)
    pens = []
    for kc in (2e6, 2e7):
        m, _ = simulate_motion(rig, SpeedProfile.steady(5.0), 0.5, settle_s=1.0,
                               initial_state=SimState.backward_whirl(rig, 5.0),
                               settings=ContactSettings(contact_stiffness_n_m=kc),
                               output_rate_hz=FS)
        pens.append(np.mean(np.abs(m.rotor_m - m.stator_m)) - rig.clearance_m)
        # penetration is N / k_c in steady rolling (1 % covers the integrator and settling)
        assert pens[-1] == pytest.approx(np.mean(m.normal_force_n) / kc, rel=1e-2)
    assert pens[1] < pens[0] / 5


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"duration_s": -1.0}, "duration_s"),
    ({"output_rate_hz": 0.0}, "output_rate_hz"),
    ({"friction_coefficient": -0.1}, "friction_coefficient"),
    ({"settle_s": float("nan")}, "settle_s"),
    ({"profile": 5.0}, "profile"),
    ({"settings": "fast"}, "settings"),
    ({"initial_state": (0, 0)}, "initial_state"),
])
def test_bad_arguments_name_the_field(kwargs: dict, field: str) -> None:
    args = {"rig": CASE1, "profile": SpeedProfile.steady(5.0), "duration_s": 0.1, **kwargs}
    with pytest.raises(SettingsError) as info:
        simulate_motion(**args)
    assert info.value.field == field


def test_unknown_friction_and_bad_settings() -> None:
    with pytest.raises(SettingsError, match="friction"):
        simulate_motion(CASE1.replace(friction_coefficient=None), SpeedProfile.steady(5.0), 0.1)
    with pytest.raises(SettingsError):
        ContactSettings(contact_stiffness_n_m=0.0)
    with pytest.raises(SettingsError):
        IntegratorSettings(method="euler")  # type: ignore[arg-type]
    with pytest.raises(RubexpError):
        simulate_motion("no-such-rig.toml", SpeedProfile.steady(5.0), 0.1)
    with pytest.raises(SettingsError):
        Trigger(float("inf"))


def test_diverging_integration_is_an_error_not_nan() -> None:
    # a far too soft contact lets the rotor pass through the stator: refused, not NaN
    with pytest.raises(SettingsError, match="diverged"):
        simulate_motion(CASE1, SpeedProfile.steady(13.0), 1.0,
                        initial_state=SimState.backward_whirl(CASE1, 13.0),
                        settings=ContactSettings(contact_stiffness_n_m=1e3))

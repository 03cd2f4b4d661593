"""The gear pickup: 60 pulses per revolution, tooth errors, jitter, missing and extra pulses."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rubexp._validate import RigError
from rubexp.rig import load_rig, rig_to_toml
from rubexp.sim.sensors import SensorSettings, measure
from rubexp.sim.sensors_gear import gear_signal, tooth_errors_rad

RIG = load_rig("choi1994-case1")


def crossings(t: np.ndarray, v: np.ndarray, level: float, rising: bool = True) -> np.ndarray:
    """Times where v crosses level (linear interpolation between samples)."""
    if rising:
        i = np.flatnonzero((v[:-1] < level) & (v[1:] >= level))
    else:
        i = np.flatnonzero((v[:-1] >= level) & (v[1:] < level))
    frac = (level - v[i]) / (v[i + 1] - v[i])
    return t[i] + frac * (t[i + 1] - t[i])


def gear_volts(rec) -> np.ndarray:
    return rec.data("gear")


@pytest.mark.parametrize("settings_", [SensorSettings.ideal(), SensorSettings()],
                         ids=["ideal", "default"])
def test_sixty_pulses_per_revolution(make_motion, settings_: SensorSettings) -> None:
    # 7 Hz for 1.0 s: 420 teeth pass; the first sample is at angle 0, i.e. a pulse centre, so
    # the pulse cut by the record start gives no rising edge: 420 edges in [0, 1) s
    rec = measure(make_motion(speed_hz=7.0, duration_s=1.0), RIG, settings_,
                  np.random.default_rng(0))
    edges = crossings(rec.time_s, gear_volts(rec), 2.5)
    revs = 7.0 * rec.duration_s
    assert abs(edges.size - 60 * revs) <= 1
    assert abs(edges.size - rec.truth().attrs["gear_teeth_passed"]) <= 1
    # pulse train period is one tooth: 1 / (60 x 7 Hz); 2 us jitter and 0.5 mrad tooth errors
    # (12 us at 7 Hz) spread the intervals by far less than 10 %
    np.testing.assert_allclose(np.diff(edges), 1 / 420, rtol=0.1)


def test_gear_is_not_lowpassed(make_motion) -> None:
    # 20 Hz x 60 = 1200 pulses/s, 100 Hz low-pass would flatten them; the pickup reaches its
    # 5 V plateau and returns to 0 on every tooth (4.17 samples per tooth at 5 kHz)
    rec = measure(make_motion(speed_hz=20.0, duration_s=0.5), RIG, SensorSettings.ideal(),
                  np.random.default_rng(0), sample_rate_hz=5000.0)
    v = gear_volts(rec)
    # quantisation 0.3 mV: the extremes are exact to half a step
    assert v.max() == pytest.approx(5.0, abs=2e-4)
    assert v.min() == pytest.approx(0.0, abs=2e-4)
    assert rec.channels["gear"].units == "V"
    edges = crossings(rec.time_s, v, 2.5)
    assert abs(edges.size - 600) <= 1


def test_missing_pulse_is_really_missing(make_motion) -> None:
    m = make_motion(speed_hz=5.0, duration_s=1.0)
    full = measure(m, RIG, SensorSettings.ideal(), np.random.default_rng(0))
    gap = measure(m, RIG, SensorSettings.ideal(gear_missing_pulses=1), np.random.default_rng(0))
    e_full = crossings(full.time_s, gear_volts(full), 2.5)
    e_gap = crossings(gap.time_s, gear_volts(gap), 2.5)
    assert e_gap.size == e_full.size - 1
    (t_miss,) = gap.truth().attrs["gear_missing_times_s"]
    period = 1 / 300
    # no edge within half a tooth of the missing pulse's rising edge, and one interval of two
    # teeth where it was
    rise = t_miss - 0.2 * period  # trapezoid, duty 0.4: the rising edge is 0.2 tooth earlier
    assert np.min(np.abs(e_gap - rise)) > 0.5 * period
    assert np.min(np.abs(e_full - rise)) < 0.01 * period
    d = np.diff(e_gap)
    assert np.sum(d > 1.5 * period) == 1
    assert d.max() == pytest.approx(2 * period, rel=1e-3)
    assert gap.truth().attrs["gear_missing_pulses"] == 1


def test_extra_pulse_half_way(make_motion) -> None:
    m = make_motion(speed_hz=5.0, duration_s=1.0)
    full = measure(m, RIG, SensorSettings.ideal(), np.random.default_rng(0))
    more = measure(m, RIG, SensorSettings.ideal(gear_extra_pulses=1), np.random.default_rng(0))
    e_full = crossings(full.time_s, gear_volts(full), 2.5)
    e_more = crossings(more.time_s, gear_volts(more), 2.5)
    assert e_more.size == e_full.size + 1
    (t_extra,) = more.truth().attrs["gear_extra_times_s"]
    period = 1 / 300
    # the glitch is half as wide (duty 0.2): its rising edge is 0.1 tooth before its centre,
    # half way between two teeth; sampling at 16.7 samples per tooth on edges 0.05 tooth wide
    # (under one sample) places a crossing within one sample interval
    new = np.setdiff1d(np.round(e_more, 9), np.round(e_full, 9))
    assert new.size == 1
    assert new[0] == pytest.approx(t_extra - 0.1 * period, abs=1 / 5000)


def test_tooth_spacing_errors_are_recovered(make_motion) -> None:
    # at 2 Hz a tooth spans 41.7 samples and an edge (0.1 tooth) 4.2 samples: the half-height
    # crossings of the trapezoid are found exactly by linear interpolation, so pulse centres
    # give each tooth's angle to ~1e-6 rad; the errors have 0.5 mrad rms
    s = SensorSettings.ideal(gear_tooth_error_rms_rad=5e-4)
    rec = measure(make_motion(speed_hz=2.0, duration_s=1.05), RIG, s, np.random.default_rng(0))
    v = gear_volts(rec)
    up = crossings(rec.time_s, v, 2.5)
    down = crossings(rec.time_s, v, 2.5, rising=False)
    down = down[down > up[0]][: up.size]
    up = up[: down.size]
    centre_rad = 2 * np.pi * 2.0 * (up + down) / 2  # shaft angle at each pulse centre
    k = np.rint(centre_rad * 60 / (2 * np.pi)).astype(int)
    err = centre_rad - 2 * np.pi * k / 60
    expect = tooth_errors_rad(60, 5e-4, s.hardware_seed)[k % 60]
    assert np.std(expect) > 3e-4
    np.testing.assert_allclose(err, expect, atol=2e-6)


def test_jitter_level(make_motion) -> None:
    # jitter 20 us rms, no tooth errors, no noise otherwise; each pulse moves as a whole, so its
    # centre moves by the jitter; ~480 pulses give the rms to ~3 % (1 sigma), 15 % is 5 sigma
    s = SensorSettings.ideal(gear_jitter_s=20e-6, noise=1.0, gear_noise_v=0.0)
    rec = measure(make_motion(speed_hz=2.0, duration_s=4.0), RIG, s, np.random.default_rng(2))
    v = gear_volts(rec)
    up = crossings(rec.time_s, v, 2.5)
    down = crossings(rec.time_s, v, 2.5, rising=False)
    down = down[down > up[0]][: up.size]
    up = up[: down.size]
    centre = (up + down) / 2
    k = np.rint(centre * 120)
    dev = centre - k / 120
    assert np.std(dev) == pytest.approx(20e-6, rel=0.15)


@settings(max_examples=40, deadline=None)
@given(speed_hz=st.floats(1.0, 20.0), duration_s=st.floats(0.2, 1.0),
       angle0=st.floats(0.0, 2 * math.pi), missing=st.integers(0, 2),
       extra=st.integers(0, 2))
def test_pulse_count_law(speed_hz: float, duration_s: float, angle0: float, missing: int,
                         extra: int) -> None:
    # law: rising edges = teeth passed - missing + extra, and teeth passed = 60 revolutions
    # (+-1 for the pulses the record ends cut). A glitch half way between two teeth is only
    # resolved when the gap either side of it holds a sample: >= ~8 samples per tooth, i.e.
    # up to 10 Hz at 5 kHz (above, it merges with a neighbour, as on a real acquisition)
    fs = 5000.0
    if extra:
        speed_hz = min(speed_hz, 10.0)
    t = np.arange(int(duration_s * fs)) / fs
    theta = angle0 + 2 * np.pi * speed_hz * t
    p = gear_signal(t, theta, np.full(t.size, speed_hz), teeth=60, errors_rad=np.zeros(60),
                    amplitude_v=5.0, shape="trapezoid", duty=0.4, edge=0.1, jitter_s=0.0,
                    missing=missing, extra=extra, rng=np.random.default_rng(0))
    n_edges = crossings(t, p.volts, 2.5).size
    revs = speed_hz * (t[-1] - t[0])
    # (+1e-9: 60 * revs is rounded; on a record that starts and ends on a tooth the
    # law is met with equality, which the rounding can overshoot by 1e-14)
    assert abs(p.n_teeth_passed - 60 * revs) <= 1 + 1e-9
    assert abs(n_edges - (p.n_teeth_passed - missing + extra)) <= 1


def _rig_toml(tmp_path, gear_lines: str):
    text = rig_to_toml(RIG).replace("[gear]\nteeth = 60", "[gear]\n" + gear_lines)
    path = tmp_path / "rig.toml"
    path.write_text(text)
    return path


def test_missing_tooth_wheel_from_the_rig(tmp_path, make_motion) -> None:
    # [gear] teeth = 60, missing_teeth = 2: 58 pulses per revolution; positions 58 and 59
    # empty, so the interval across the gap is 3 pitches once per revolution, and tooth 0
    # (the first after the gap) is centred at shaft angle 0
    rig = load_rig(_rig_toml(tmp_path, "teeth = 60\nmissing_teeth = 2"))
    assert (rig.gear_teeth, rig.gear_missing_teeth) == (60, 2)
    assert rig_to_toml(rig).count("missing_teeth = 2") == 1
    rec = measure(make_motion(speed_hz=5.0, duration_s=1.0), rig, SensorSettings.ideal(),
                  np.random.default_rng(0))
    up = crossings(rec.time_s, gear_volts(rec), 2.5)
    down = crossings(rec.time_s, gear_volts(rec), 2.5, rising=False)
    down = down[down > up[0]][: up.size]
    up = up[: down.size]
    centre = 2 * np.pi * 5.0 * (up + down) / 2  # shaft angle at each pulse centre
    pos = np.rint(centre * 60 / (2 * np.pi)).astype(int) % 60
    assert set(pos) == set(range(58))
    d = np.diff(up) * 300  # in pitches (300 teeth/s at 5 Hz)
    assert np.sum(d > 1.5) == 4 and np.allclose(d[d > 1.5], 3.0, rtol=1e-3)  # 5 revolutions
    assert rec.truth().attrs["gear_teeth_passed"] == pytest.approx(58 * 5, abs=1)


def test_keyphasor_from_the_rig(tmp_path, make_motion) -> None:
    rig = load_rig(_rig_toml(tmp_path, "teeth = 1"))
    rec = measure(make_motion(speed_hz=7.0, duration_s=1.0, t0_s=0.3), rig,
                  SensorSettings.ideal(), np.random.default_rng(0))
    up = crossings(rec.time_s, gear_volts(rec), 2.5)
    down = crossings(rec.time_s, gear_volts(rec), 2.5, rising=False)
    down = down[down > up[0]][: up.size]
    up = up[: down.size]
    # one pulse per revolution, centred on shaft angle 0 (mod 2 pi); time origin of the motion
    centre = 2 * np.pi * 7.0 * ((up + down) / 2 + 0.3)
    # 1e-5 of a revolution: 0.007 sample at 5 kHz, the crossing interpolation's error
    np.testing.assert_allclose(np.diff(up), 1 / 7.0, rtol=1e-5)
    np.testing.assert_allclose(np.angle(np.exp(1j * centre)), 0.0, atol=1e-3)


@pytest.mark.parametrize("lines,words", [
    ("teeth = 60\nmissing_teeth = 58", "gear.missing_teeth: 58 of 60"),
    ("teeth = 60\nmissing_teeth = -1", "gear.missing_teeth: must be >= 0"),
    ("teeth = 60\nmissing_teeth = 1.5", "gear.missing_teeth"),
    ("teeth = 1\nmissing_teeth = 1", "gear.missing_teeth: 1 of 1"),
])
def test_bad_missing_teeth_is_refused(tmp_path, lines: str, words: str) -> None:
    with pytest.raises(RigError, match=re.escape(words)):
        load_rig(_rig_toml(tmp_path, lines))


def test_gear_chain_to_decoder_on_a_60_2_rig(tmp_path, make_motion) -> None:
    """End to end through the sensor chain (default settings: noise, jitter, tooth errors,
    4 kHz): two records starting at different shaft angles give the same decoded-minus-true
    angle, so their 1X phases compare directly. Tolerance: half a sample of edge timing at
    4.4 samples per tooth (2 pi / 60 x 0.5 / 4.4 = 0.012 rad)."""
    from rubexp.signal.speed import gear_speed

    rig = load_rig(_rig_toml(tmp_path, "teeth = 60\nmissing_teeth = 2"))
    offsets = []
    for seed, t0 in enumerate([0.0, 0.0123]):
        m = make_motion(speed_hz=15.0, duration_s=1.0, sample_rate_hz=20000.0, t0_s=t0)
        rec = measure(m, rig, SensorSettings(), np.random.default_rng(seed),
                      sample_rate_hz=4000.0)
        g = gear_speed(rec.si("gear"), 4000.0, rig.gear_teeth,
                       missing_teeth=rig.gear_missing_teeth, expected_speed_hz=15.0)
        assert g.usable and g.absolute_phase, g.reason
        assert (g.n_missing_filled, g.n_spurious_removed) == (0, 0)
        theta = 2 * np.pi * 15.0 * (rec.time_s + t0)
        offsets.append(np.angle(np.mean(np.exp(1j * (g.shaft_angle_rad - theta)))))
    assert abs(offsets[1] - offsets[0]) < 2 * np.pi / 60 * 0.5 / 4.4

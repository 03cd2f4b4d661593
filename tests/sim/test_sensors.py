"""The sensor chain against analytic truth: a known orbit in, known counts out."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rubexp._validate import SettingsError
from rubexp.record import REGIMES
from rubexp.rig import load_rig
from rubexp.sim.sensors import G_M_S2, SensorSettings, measure
from rubexp.sim.sensors_analog import adc_lsb, lowpass_response

RIG = load_rig("choi1994-case1")
RIG_Y_TO_X = RIG.replace(spin="y_to_x")
LSB_MM = adc_lsb(16, 10.0) / 2.0  # default ADC and 2 V/mm proximeters


def fit_lines(t: np.ndarray, z: np.ndarray, freqs_hz: list[float]) -> np.ndarray:
    """Least-squares complex amplitudes of exp(i 2 pi f t) for each f (plus a DC term)."""
    basis = np.column_stack([np.exp(2j * np.pi * f * t) for f in freqs_hz] + [np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(basis, z, rcond=None)
    return coef


def prox_z_mm(rec) -> np.ndarray:
    return rec.data("prox_x") + 1j * rec.data("prox_y")


@pytest.mark.parametrize("whirl_hz", [-30.0, 20.0, 80.0, -150.0])
def test_circular_orbit_through_lowpass(make_motion, whirl_hz: float) -> None:
    # a circle of 0.5 mm whirling at whirl_hz comes out as R H(f) at +whirl_hz and nothing at
    # -whirl_hz, H the analog 4th-order 100 Hz Butterworth (|H(80)| = 0.93, |H(150)| = 0.20)
    motion = make_motion(whirl_hz=whirl_hz, rotor_radius_m=0.5e-3, duration_s=1.05)
    rec = measure(motion, RIG, SensorSettings.ideal(), np.random.default_rng(0), warmup_s=0.05)
    t = rec.time_s + 0.05  # record time 0 is motion time 0.05
    fwd, bwd, dc = fit_lines(t, prox_z_mm(rec), [whirl_hz, -whirl_hz])
    h = lowpass_response(whirl_hz, 100.0, 4)[0]
    # tolerance: the bilinear twin of the analog filter at 10 kHz is within 1e-3 in magnitude
    # and 0.1 deg in phase below 150 Hz; quantisation (0.15 um) averages out
    assert abs(fwd) == pytest.approx(0.5 * abs(h), rel=2e-3)
    assert np.angle(fwd / h) == pytest.approx(0.0, abs=math.radians(0.2))
    assert abs(bwd) < 1e-4 * 0.5
    assert abs(dc) < 2 * LSB_MM


def test_circle_residual_within_half_lsb(make_motion) -> None:
    # ideal chain: every sample is the filtered truth quantised. The filter is the bilinear
    # twin of the analog one (cutoff pre-warped), which responds at digital frequency f as the
    # analog filter does at f_a = fc tan(pi f / fs) / tan(pi fc / fs) (29.991 Hz for 30 Hz,
    # a 0.014 deg phase difference). Against that response the error is half an ADC step plus
    # float rounding (the start transient, exp(-2 pi 100 sin(pi/8) 0.1 s) = 4e-11, is gone).
    motion = make_motion(whirl_hz=-30.0, rotor_radius_m=0.5e-3, duration_s=0.6)
    rec = measure(motion, RIG, SensorSettings.ideal(), np.random.default_rng(0), warmup_s=0.1)
    t = rec.time_s + 0.1
    f_a = 100.0 * math.tan(math.pi * 30.0 / 1e4) / math.tan(math.pi * 100.0 / 1e4)
    h = lowpass_response(-f_a, 100.0, 4)[0]
    expect = 0.5 * h * np.exp(-2j * np.pi * 30.0 * t)
    z = prox_z_mm(rec)
    assert np.max(np.abs(z.real - expect.real)) <= 0.5 * LSB_MM * (1 + 1e-6)
    assert np.max(np.abs(z.imag - expect.imag)) <= 0.5 * LSB_MM * (1 + 1e-6)


def test_spin_y_to_x_is_the_mirror_image(make_motion) -> None:
    # a forward circle in the spin frame is seen as backward by probes mounted y-to-x;
    # conj() undoes it (what processing does)
    motion = make_motion(whirl_hz=25.0, rotor_radius_m=0.4e-3, duration_s=0.55)
    a = measure(motion, RIG, SensorSettings.ideal(), np.random.default_rng(0), warmup_s=0.05)
    b = measure(motion, RIG_Y_TO_X, SensorSettings.ideal(), np.random.default_rng(0),
                warmup_s=0.05)
    t = a.time_s
    fa, ba, _ = fit_lines(t, prox_z_mm(a), [25.0, -25.0])
    fb, bb, _ = fit_lines(t, prox_z_mm(b), [25.0, -25.0])
    assert abs(fa) > 0.39 and abs(ba) < 1e-4  # |H(25)| = 0.99998: 0.4 mm forward
    assert abs(bb) == pytest.approx(abs(fa), rel=1e-6) and abs(fb) < 1e-4
    np.testing.assert_array_equal(b.raw("prox_x"), a.raw("prox_x"))
    np.testing.assert_allclose(np.conj(prox_z_mm(b)), prox_z_mm(a), atol=1.01 * LSB_MM)
    assert b.truth().attrs["spin"] == "y_to_x"


def test_accelerometer_amplitude_units_and_offset(make_motion) -> None:
    # stator circle r_s = 0.2 mm at -40 Hz: |a| = r_s w^2 = 12.6 m/s^2 = 1.29 g, times |H(40)|
    motion = make_motion(whirl_hz=-40.0, stator_radius_m=0.2e-3, duration_s=1.05)
    settings = SensorSettings.ideal(acc_offset_g=(0.01, -0.02))
    rec = measure(motion, RIG, settings, np.random.default_rng(0), warmup_s=0.05)
    assert rec.channels["acc_x"].units == "g"
    t = rec.time_s + 0.05
    z = rec.data("acc_x") + 1j * rec.data("acc_y")
    fwd, bwd, dc = fit_lines(t, z, [-40.0, 40.0])
    w = 2 * np.pi * 40.0
    h = lowpass_response(-40.0, 100.0, 4)[0]
    expect = -(w**2) * 0.2e-3 / G_M_S2 * h  # acceleration is -w^2 z
    assert abs(fwd - expect) < 2e-3 * abs(expect)
    assert abs(bwd) < 1e-4
    # DC offset: quantisation of 0.6 mg averages down, the filter has unit DC gain
    assert dc.real == pytest.approx(0.01, abs=1e-4)
    assert dc.imag == pytest.approx(-0.02, abs=1e-4)
    np.testing.assert_allclose(rec.si("acc_x"), rec.data("acc_x") * G_M_S2)


def test_noise_levels_and_scaling(make_motion) -> None:
    # the rotor and stator at rest: what is left is offset + runout + noise; noise rms inside
    # the band is the setting. 8 s of 100 Hz-band noise has ~2 B T = 1670 degrees of freedom,
    # so the sample rms is within ~1.7 % (1 sigma); 8 % is about 5 sigma.
    motion = make_motion(rotor_radius_m=0.0, stator_radius_m=0.0, speed_hz=0.0,
                         duration_s=8.05)
    base = SensorSettings.ideal(prox_noise_mm=0.002, acc_noise_g=0.005, noise=1.0)
    r1 = measure(motion, RIG, base, np.random.default_rng(5), warmup_s=0.05)
    r2 = measure(motion, RIG, base.replace(noise=2.0), np.random.default_rng(5), warmup_s=0.05)
    r0 = measure(motion, RIG, base.replace(noise=0.0), np.random.default_rng(5), warmup_s=0.05)
    for name, rms in (("prox_x", 0.002), ("prox_y", 0.002), ("acc_x", 0.005),
                      ("acc_y", 0.005)):
        s1 = np.std(r1.data(name))
        assert s1 == pytest.approx(rms, rel=0.08), name
        # the same draws scaled by 2: only quantisation (0.3 LSB rms) differs
        lsb = r1.channels[name].scale
        assert np.std(r2.data(name)) == pytest.approx(2 * s1, abs=0.5 * lsb)
        assert np.ptp(r0.raw(name)) == 0  # noise 0: a constant


def test_quantisation_step_and_dtype(make_motion) -> None:
    motion = make_motion(whirl_hz=5.0, rotor_radius_m=0.3e-3, duration_s=0.3)
    rec = measure(motion, RIG, SensorSettings.ideal(adc_bits=12), np.random.default_rng(0))
    raw = rec.raw("prox_x")
    assert raw.dtype == np.int16
    step = 2 * 10.0 / 2**12 / 2.0  # 2 x range / 2^bits / sensitivity, in mm
    assert rec.channels["prox_x"].scale == pytest.approx(step)
    levels = np.unique(rec.data("prox_x"))
    np.testing.assert_allclose(np.diff(levels), step, rtol=1e-9)
    assert len(levels) > 100  # a 0.6 mm swing spans ~120 steps of 4.9 um


def test_gap_voltage_removed_by_offset(make_motion) -> None:
    # 2 V/mm, gap -2 V: stored counts hold -2 V; offset = +1 mm puts the rest position at the
    # calibration's DC offset
    motion = make_motion(rotor_radius_m=0.0, stator_radius_m=0.0, speed_hz=0.0, duration_s=0.2)
    rec = measure(motion, RIG, SensorSettings.ideal(prox_offset_mm=(0.03, -0.01)),
                  np.random.default_rng(0))
    info = rec.channels["prox_x"]
    assert info.offset == pytest.approx(1.0)
    assert rec.raw("prox_x")[0] * adc_lsb(16, 10.0) == pytest.approx(-2.0 + 0.06, abs=2e-4)
    assert np.mean(rec.data("prox_x")) == pytest.approx(0.03, abs=LSB_MM)
    assert np.mean(rec.si("prox_y")) == pytest.approx(-0.01e-3, abs=LSB_MM * 1e-3)


@pytest.mark.parametrize("spin", ["x_to_y", "y_to_x"])
def test_mechanical_runout_is_forward_1x(make_motion, spin: str) -> None:
    # a shaft bow of 10 um at phase 0.7 rad seen on a rotor centre at rest: a forward 1X circle
    # 10 um exp(i (theta + 0.7)) H(f) in the spin frame (mirrored by y_to_x probes)
    motion = make_motion(rotor_radius_m=0.0, speed_hz=12.0, duration_s=1.05)
    rig = RIG.replace(spin=spin)
    s = SensorSettings.ideal(mechanical_runout_mm=(0.010,), mechanical_runout_phase_rad=(0.7,))
    rec = measure(motion, rig, s, np.random.default_rng(0), warmup_s=0.05)
    z = prox_z_mm(rec)
    if spin == "y_to_x":
        z = np.conj(z)
    fwd, bwd, _ = fit_lines(rec.time_s + 0.05, z, [12.0, -12.0])
    h = lowpass_response(12.0, 100.0, 4)[0]
    # 0.15 um quantisation against a 10 um line fitted over 5000 samples: < 1e-3 relative
    assert abs(fwd - 0.010 * np.exp(0.7j) * h) < 2e-3 * 0.010
    assert abs(bwd) < 1e-3 * 0.010


def test_truth_sampled_at_record_rate(clean_record) -> None:
    truth = clean_record.truth()
    assert truth is not None
    for name in ("speed_hz", "whirl_hz", "regime", "in_contact"):
        assert truth.arrays[name].shape == (clean_record.n_samples,)
    assert truth.arrays["regime"].dtype == np.uint8
    assert truth.arrays["whirl_hz"].dtype == np.float32
    assert truth.arrays["in_contact"].dtype == bool
    assert set(truth.regime_names()) == {"backward_rolling"}
    np.testing.assert_allclose(truth.arrays["speed_hz"], 10.0)
    np.testing.assert_allclose(truth.arrays["whirl_hz"], -30.0)
    assert truth.attrs["lowpass_order"] == 4 and truth.attrs["spin"] == "x_to_y"


def test_truth_regime_follows_motion_nearest_sample(make_motion) -> None:
    # a regime switch at 0.3 s in a motion at 10 kHz, record at 5 kHz: the switch lands on
    # the record sample nearest 0.3 s
    m = make_motion(duration_s=0.6)
    regime = m.regime.copy()
    regime[m.time_s >= 0.3] = REGIMES.index("partial_rub")
    import dataclasses

    m = dataclasses.replace(m, regime=regime)
    rec = measure(m, RIG, SensorSettings.ideal(), np.random.default_rng(0),
                  sample_rate_hz=4000.0, truth_detail="full")
    truth = rec.truth()
    names = truth.regime_names()
    k = int(np.argmax(names == "partial_rub"))
    assert rec.time_s[k] == pytest.approx(0.3, abs=0.5 / 4000 + 1e-12)
    assert (names[:k] == "backward_rolling").all() and (names[k:] == "partial_rub").all()
    assert "rotor_x_m" in truth.arrays and "normal_force_n" in truth.arrays
    np.testing.assert_allclose(truth.arrays["rotor_x_m"] + 1j * truth.arrays["rotor_y_m"],
                               0.5e-3 * np.exp(-2j * np.pi * 30 * rec.time_s), atol=1e-9)


def test_record_metadata(make_motion) -> None:
    rec = measure(make_motion(duration_s=0.3), RIG, SensorSettings(),
                  np.random.default_rng(0), nominal_speed_hz=10.0, description="step 3",
                  extra={"sweep_direction": "up", "step_index": 3})
    assert rec.nominal_speed_hz == 10.0 and rec.description == "step 3"
    assert rec.extra == {"sweep_direction": "up", "step_index": 3}
    assert rec.stator_present and set(rec.channels) == {"prox_x", "prox_y", "acc_x", "acc_y",
                                                        "gear"}
    free = measure(make_motion(duration_s=0.3), RIG, SensorSettings(),
                   np.random.default_rng(0), stator_present=False)
    assert not free.stator_present and set(free.channels) == {"prox_x", "prox_y", "gear"}


def test_same_seed_same_record(make_motion) -> None:
    m = make_motion(duration_s=0.3)
    a = measure(m, RIG, SensorSettings(), np.random.default_rng(3))
    b = measure(m, RIG, SensorSettings(), np.random.default_rng(3))
    c = measure(m, RIG, SensorSettings(), np.random.default_rng(4))
    for name in a.channels:
        np.testing.assert_array_equal(a.raw(name), b.raw(name))
    assert not np.array_equal(a.raw("prox_x"), c.raw("prox_x"))


def test_saturation_is_counted(make_motion) -> None:
    # 6 mm at 2 V/mm is 12 V above a -2 V gap: beyond the +10 V rail
    rec = measure(make_motion(rotor_radius_m=6e-3, whirl_hz=5.0, duration_s=0.4), RIG,
                  SensorSettings.ideal(), np.random.default_rng(0))
    attrs = rec.truth().attrs
    assert attrs["adc_clipped_prox_x"] > 0
    assert rec.raw("prox_x").max() == 2**15 - 1


@pytest.mark.parametrize(
    ("changes", "field"),
    [({"noise": -1.0}, "noise"), ({"gear_shape": "saw"}, "gear_shape"),
     ({"prox_offset_mm": (1.0,)}, "prox_offset_mm"), ({"adc_bits": 40}, "adc_bits"),
     ({"mechanical_runout_phase_rad": (1.0, 2.0, 3.0)}, "mechanical_runout_phase_rad"),
     ({"prox_sensitivity_v_per_mm": 0.0}, "prox_sensitivity_v_per_mm"),
     ({"gear_duty": 0.95}, "gear_duty"), ({"lowpass_order": 2.5}, "lowpass_order")],
)
def test_bad_settings_name_the_field(changes: dict, field: str) -> None:
    with pytest.raises(SettingsError) as info:
        SensorSettings(**changes)
    assert info.value.field == field
    assert "SensorSettings" in str(info.value)


def test_too_slow_for_the_gear_is_refused(make_motion) -> None:
    # 20 Hz x 60 teeth = 1200 pulses/s: 2 kHz is < 3 samples per tooth
    with pytest.raises(SettingsError, match="samples per gear tooth"):
        measure(make_motion(speed_hz=20.0, duration_s=0.2), RIG, SensorSettings(),
                np.random.default_rng(0), sample_rate_hz=2000.0)
    with pytest.raises(SettingsError, match="above the motion"):
        measure(make_motion(duration_s=0.2), RIG, SensorSettings(), np.random.default_rng(0),
                sample_rate_hz=20000.0)


def test_lowpass_order_from_settings_over_rig(make_motion) -> None:
    # order 8 at 150 Hz: |H| = 1/sqrt(1 + 1.5^16) = 0.039 against 0.193 for order 4
    m = make_motion(whirl_hz=150.0, rotor_radius_m=0.5e-3, duration_s=0.55)
    rec = measure(m, RIG, SensorSettings.ideal(lowpass_order=8), np.random.default_rng(0),
                  warmup_s=0.05)
    fwd, _, _ = fit_lines(rec.time_s, prox_z_mm(rec), [150.0, -150.0])
    assert abs(fwd) == pytest.approx(0.5 * abs(lowpass_response(150.0, 100.0, 8)[0]), rel=5e-3)
    assert rec.truth().attrs["lowpass_order"] == 8


@pytest.mark.parametrize("hum_hz", [50.0, 60.0])
def test_mains_hum_is_a_line_on_each_vibration_channel(make_motion, hum_hz: float) -> None:
    """The hum (volts on the cable, before the analog low-pass) comes out as a line at the
    mains frequency of ``hum_v`` over the channel's sensitivity, times the low-pass's gain
    there (fitted to 0.5 %: the record is noise-free but for the ADC's half LSB); the gear
    carries none, and without hum the chain is as it was."""
    motion = make_motion(rotor_radius_m=0.0, stator_radius_m=0.0, speed_hz=0.0,
                         duration_s=1.05)
    settings = SensorSettings.ideal(hum_hz=hum_hz, hum_v=0.01)
    rec = measure(motion, RIG, settings, np.random.default_rng(0), warmup_s=0.05)
    t = np.arange(rec.n_samples) / rec.sample_rate_hz
    gain = abs(complex(lowpass_response(np.array([hum_hz]), RIG.lowpass_hz,
                                        settings.resolved_lowpass_order(RIG))[0]))
    for name, sens in (("prox_x", settings.prox_sensitivity_v_per_mm),
                       ("acc_y", settings.acc_sensitivity_v_per_g)):
        x = rec.data(name) - np.mean(rec.data(name))
        a = fit_lines(t, x.astype(complex), [hum_hz, -hum_hz])
        assert 2 * abs(a[0]) == pytest.approx(0.01 / sens * gain, rel=5e-3), name
    quiet = measure(motion, RIG, SensorSettings.ideal(), np.random.default_rng(0),
                    warmup_s=0.05)
    assert np.ptp(quiet.raw("prox_x")) == 0
    with pytest.raises(SettingsError, match="hum_v"):
        SensorSettings(hum_v=-1.0)

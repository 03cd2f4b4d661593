"""Gear speed against a synthetic pulse train with known speed, faults and repair counts."""

import numpy as np
import pytest
from gear_synth import gear_signal, sim_gear  # tests/signal is on sys.path (rootdir-less)

from rubexp._validate import RecordError, RubexpError
from rubexp.rig import load_rig
from rubexp.signal.filters import lowpass_zero_phase
from rubexp.signal.speed import gear_speed, shaft_angle_from_speed, speed_from_orbit
from rubexp.signal.speed_estimate import estimate_speed, line_threshold, orbit_1x_line
from rubexp.sim.sensors import SensorSettings, measure
from rubexp.sim.sensors_gear import tooth_errors_rad

FS = 20000.0
INNER = slice(2000, -2000)  # 0.1 s: beyond half a revolution where the speed is extrapolated


@pytest.mark.parametrize("kw,filled,removed", [
    (dict(), 0, 0),
    (dict(tooth_err=0.05, noise=0.1, offset=3.0), 0, 0),
    (dict(missing=[100]), 1, 0),
    (dict(extra=[300]), 0, 1),
    (dict(missing=[50, 51], extra=[400, 900], noise=0.05, offset=-2.0), 2, 2),
    (dict(ramp=5.0, missing=[777], extra=[1500]), 1, 1),
])
def test_speed_within_0p2_percent_with_repairs_counted(kw, filled, removed):
    t, v, true, _ = gear_signal(**kw)
    g = gear_speed(v, FS)
    assert g.usable and g.reason == ""
    assert (g.n_missing_filled, g.n_spurious_removed) == (filled, removed)
    # the issue's requirement: speed within 0.2 % everywhere inside the record
    assert np.max(np.abs(g.speed_hz[INNER] / true[INNER] - 1)) < 2e-3
    n_true = int(np.floor(60 * (kw.get("f0", 20.0) * 3.0 + 0.5 * kw.get("ramp", 0.0) * 9.0)))
    assert abs(g.n_pulses - n_true) <= 1  # one per tooth passed (record ends cut one)


def test_shaft_angle_tracks_truth_up_to_a_constant():
    t, v, _, theta = gear_signal(tooth_err=0.03, ramp=3.0)
    g = gear_speed(v, FS)
    err = g.shaft_angle_rad - theta
    err -= np.median(err)
    # tooth-geometry compensation: the residual angle error is far below one tooth pitch
    # (2 pi / 60 = 0.105 rad); 0.01 rad allows for the averaged spacing estimate and jitter
    assert np.max(np.abs(err[INNER])) < 0.01
    first = np.searchsorted(np.arange(t.size) / FS, g.pulse_times_s[0])
    assert abs(g.shaft_angle_rad[first]) < 2 * np.pi * 20 / FS * 2  # 0 at the first pulse


def test_flat_signal_reported():
    g = gear_speed(np.full(5000, 2.5), FS)
    assert not g.usable and g.reason.startswith("flat") and np.all(np.isnan(g.speed_hz))


def test_low_passed_gear_reported():
    _, v, _, _ = gear_signal()
    g = gear_speed(lowpass_zero_phase(v, FS, 100.0), FS)
    assert not g.usable and ("low-passed" in g.reason)


def test_aliased_gear_reported():
    # 1200 Hz teeth at 2.86 kHz (2.38 samples per tooth) is below Nyquist: decoded, not aliased
    _, v, true, _ = gear_signal()
    g = gear_speed(v[::7], FS / 7)
    assert g.usable, g.reason
    assert g.mean_speed_hz == pytest.approx(20.0, rel=1e-3)
    g = gear_speed(v[::20], FS / 20, expected_speed_hz=20.0)  # tooth rate above Nyquist
    assert not g.usable and g.reason.startswith("aliased")


def test_too_few_pulses_and_bad_arguments():
    _, v, _, _ = gear_signal(dur=0.003)
    g = gear_speed(v, FS)
    assert not g.usable and g.reason.startswith("too few pulses")
    with pytest.raises(RubexpError, match="teeth"):
        gear_speed(v, FS, teeth=0)


def test_orbit_fallback_and_angle():
    t = np.arange(20000) / 2000.0
    z = 1e-4 * np.exp(2j * np.pi * 17.3 * t) + 3e-5 * np.exp(-2j * np.pi * 8.0 * t)
    # Jacobsen on Hann: exact for a tone; the 8 Hz backward line sits outside the band
    assert speed_from_orbit(z, 2000.0, 5.0, 40.0) == pytest.approx(17.3, rel=1e-6)
    phi = shaft_angle_from_speed(17.3, 2000.0, t.size)
    np.testing.assert_allclose(phi, 2 * np.pi * 17.3 * t, rtol=1e-12, atol=1e-12)


# --- few samples per tooth (the simulator's gear chain) ---------------------------------
def _errors(g, t, true_speed, theta, fs):
    """Per-revolution speed error (max, inner 80 %), angle error rms (rad, constant removed)
    and edge timing error rms (samples: pulse time against the time the true shaft angle
    reaches the pulse's decoded angle, constant removed)."""
    inner = slice(int(0.1 * t.size), int(0.9 * t.size))
    speed_err = float(np.max(np.abs(g.speed_hz[inner] / true_speed[inner] - 1)))
    off = float(np.median(g.shaft_angle_rad - theta))
    angle_err = g.shaft_angle_rad - theta - off
    ap = np.interp(g.pulse_times_s, t, g.shaft_angle_rad) - off
    edge = (g.pulse_times_s - np.interp(ap, theta, t)) * fs
    edge = edge[5:-5] - np.median(edge)
    return speed_err, float(np.sqrt(np.mean(angle_err[inner] ** 2))), float(
        np.sqrt(np.mean(edge**2)))


@pytest.mark.parametrize("shape", ["trapezoid", "sine"])
@pytest.mark.parametrize("spt", [8.0, 4.4, 3.1, 2.5, 2.35])
def test_few_samples_per_tooth_accuracy(shape, spt):
    """Any tooth rate clearly below Nyquist decodes; accuracy against samples per tooth s.

    The simulator's pulses (duty 0.4, edges 0.1 tooth: under half a sample below 5 samples
    per tooth, i.e. step edges), 2 us jitter, 20 mV noise, 0.5 mrad tooth errors, 15 Hz
    rising 0.3 Hz/s (so the sampling phase drifts), random start angle, three seeds. Bounds:
    a step edge sampled and interpolated at the threshold lies uniformly within half a sample
    of the truth, rms 1/sqrt(12) = 0.29 sample; a revolution (two edges, N = 60 pitches of s
    samples) is then timed within one sample, speed error <= 1 / (N s); the angle error rms
    is the edge error over a pitch, <= 2 pi / N x 0.29 / s. Every tooth is counted (+-1 for
    the pulses the record ends cut); pulses are filled only where the sampling lost them (a
    pulse above the threshold for less than a sample interval: at most the expected number
    plus 3 sigma, plus one). Before: 4.4 samples per tooth was "gear unusable", below 2.5
    "aliased".
    """
    for seed in range(3):
        fs, t, v, true, theta, p = sim_gear(spt, shape=shape, ramp=0.3, seed=seed)
        g = gear_speed(v, fs, expected_speed_hz=15.0)
        assert g.usable, g.reason
        assert abs(g.n_pulses - p.n_teeth_passed) <= 1
        assert g.n_spurious_removed == 0
        assert g.n_missing_filled <= g.expected_losses + 3 * np.sqrt(g.expected_losses) + 1
        assert g.samples_per_tooth == pytest.approx(spt, rel=0.05)  # 4 % ramp
        speed_err, angle_rms, edge_rms = _errors(g, t, true, theta, fs)
        assert speed_err <= 1.0 / (60 * spt)
        assert edge_rms <= 1 / np.sqrt(12)
        assert angle_rms <= 2 * np.pi / 60 * (1 / np.sqrt(12)) / spt


@pytest.mark.parametrize("spt", [2.05, 2.1, 2.15, 2.2])
@pytest.mark.parametrize("shape", ["trapezoid", "sine", "square"])
def test_below_the_resolvable_limit_never_a_wrong_speed(shape, spt):
    """Near 2 samples per tooth one sample of edge timing error reaches half a pitch and a
    lost pulse can no longer be told from a late edge: the gear is then refused with the
    reason (between 2.22 and 2 samples per tooth), never decoded with a miscount."""
    for seed in range(3):
        fs, t, v, true, theta, _ = sim_gear(spt, shape=shape, ramp=0.3, seed=seed)
        g = gear_speed(v, fs)
        if g.usable:
            assert _errors(g, t, true, theta, fs)[0] <= 1.0 / (60 * spt)
        else:
            assert g.reason.startswith("implausible pulses")


def test_issue_case_4khz_15hz_through_the_sensor_chain(make_motion):
    """The issue's record: 4 kHz, 15 Hz, 60 teeth (4.4 samples per tooth), the default
    sensor chain: usable, speed within one sample per revolution (1 / (60 x 4.44))."""
    rec = measure(make_motion(speed_hz=15.0, duration_s=2.0, sample_rate_hz=20000.0),
                  load_rig("choi1994-case1"), SensorSettings(), np.random.default_rng(3),
                  sample_rate_hz=4000.0)
    g = gear_speed(rec.si("gear"), 4000.0, 60, expected_speed_hz=15.0)
    assert g.usable, g.reason
    assert np.max(np.abs(g.speed_hz / 15.0 - 1)) < 1 / (60 * 4.44)


# --- missing-tooth wheels and keyphasors --------------------------------------------------
def _phase_offset(g, theta):
    """Mean of (decoded - true) shaft angle, wrapped to (-pi, pi]."""
    return float(np.angle(np.mean(np.exp(1j * (g.shaft_angle_rad - theta)))))


@pytest.mark.parametrize("teeth,missing,spt", [(60, 2, 4.4), (60, 2, 16.0), (36, 1, 8.0),
                                               (12, 1, 30.0), (60, 1, 3.0)])
def test_missing_tooth_wheel_is_geometry_and_a_phase_mark(teeth, missing, spt):
    """A T-M wheel: the gap is geometry (not counted as repairs), the speed is right, and the
    angle is referenced to it: 0 at the centre of tooth 0, the first tooth after the gap.

    The simulator centres tooth ``k`` at shaft angle ``2 pi k / T + e_k`` (``e_k`` its fixed
    spacing error), so decoded - true = ``-e_0`` on every record, whatever its start angle.
    Tolerance: half a sample of edge timing (2 pi / T x 0.5 / s), the bias a sampling pattern
    locked to the teeth (a steady speed at a rational s) can leave; the three records (one
    steady, two ramps of +-10 %, start angles random) must agree to that as well. A record
    with a lost pulse and a glitch reports those repairs (exactly from 8 samples per tooth,
    where the simulator's glitch is resolved; below, a glitch next to a lost pulse can take
    its place: no more repairs than faults). Before, gear_speed had no missing_teeth, and a
    60-2 wheel needed 2 repairs per revolution: "unusable".
    """
    e0 = tooth_errors_rad(teeth, 5e-4, 1)[0]  # sim_gear's gear (hardware seed 1)
    tol = 2 * np.pi / teeth * 0.5 / spt
    offsets = []
    for seed, (faults, ramp) in enumerate([((0, 0), 0.0), ((1, 1), 0.4), ((0, 0), -0.4)]):
        fs, t, v, true, theta, p = sim_gear(spt * 1.1, f0=8.0, ramp=ramp, teeth=teeth,
                                            missing_teeth=missing, missing=faults[0],
                                            extra=faults[1], seed=seed)
        g = gear_speed(v, fs, teeth, missing_teeth=missing)
        assert g.usable, g.reason
        assert g.absolute_phase
        if spt >= 8:
            assert (g.n_missing_filled, g.n_spurious_removed) == faults
        else:
            assert g.n_missing_filled + g.n_spurious_removed <= sum(faults)
        assert abs(g.n_pulses - p.n_teeth_passed) <= 1
        inner = slice(int(0.1 * t.size), int(0.9 * t.size))
        # one sample per revolution of timing error, as for a full wheel
        assert np.max(np.abs(g.speed_hz[inner] / true[inner] - 1)) <= 1 / (teeth * spt)
        offsets.append(_phase_offset(g, theta))
        assert offsets[-1] == pytest.approx(-e0, abs=tol)
    assert np.ptp(offsets) <= tol


def test_keyphasor_speed_per_revolution_and_absolute_angle():
    """teeth = 1: one pulse per revolution, speed per revolution, angle 0 at the pulse's centre
    (shaft angle 0) on every record, to half a sample in 100 per revolution; short records
    (3 revolutions) work; a single lost pulse is filled and allowed."""
    for seed, (dur, missing) in enumerate([(2.0, 0), (0.4, 0), (2.0, 1)]):
        fs, t, v, true, theta, p = sim_gear(100.0, f0=8.0, ramp=1.0, dur=dur, teeth=1,
                                            missing=missing, seed=seed)
        g = gear_speed(v, fs, 1)
        assert g.usable, g.reason
        assert g.absolute_phase and g.n_missing_filled == missing
        mid = slice(int(0.3 * t.size), int(0.7 * t.size))
        # the speed over a revolution at its middle: exact for a linear ramp, up to one
        # sample in 100 per revolution (a filled pulse: a parabola through its neighbours)
        assert np.max(np.abs(g.speed_hz[mid] / true[mid] - 1)) < 0.01
        assert _phase_offset(g, theta) == pytest.approx(0.0, abs=2 * np.pi * 0.5 / 100)


def test_plain_wheel_has_no_absolute_phase():
    fs, t, v, true, theta, _ = sim_gear(10.0)
    g = gear_speed(v, fs)
    assert g.usable and not g.absolute_phase


@pytest.mark.parametrize("wheel,rig,words", [
    ((60, 2), (60, 0), "set [gear] missing_teeth = 2"),
    ((60, 0), (60, 2), "[gear] missing_teeth = 0"),
    ((60, 2), (60, 1), "more missing teeth"),
    ((60, 1), (60, 2), "set [gear] missing_teeth = 1"),
])
def test_wheel_not_matching_the_rig_is_reported(wheel, rig, words):
    """A gap the rig does not describe (or a described gap that is not there) is geometry
    the user must fix, not pulses to repair: unusable with what to set."""
    fs, t, v, *_ = sim_gear(10.0, teeth=wheel[0], missing_teeth=wheel[1])
    g = gear_speed(v, fs, rig[0], missing_teeth=rig[1])
    assert not g.usable and g.reason.startswith("wheel mismatch") and words in g.reason


def test_repair_limits_are_settings():
    """The limits are keywords with the documented defaults; 4 lost pulses in 300 (1.3 %)
    pass at the default 2 %, 10 (3.3 %) do not unless the limit is raised; the scatter and
    tolerance limits act the same way."""
    import inspect

    from rubexp.signal.speed import GEAR_LIMIT_DEFAULTS

    params = inspect.signature(gear_speed).parameters
    for name, value in GEAR_LIMIT_DEFAULTS.items():
        assert params[name].default == value
    for lost, ok in [(4, True), (10, False)]:
        fs, t, v, *_ = sim_gear(20.0, f0=2.5, missing=lost, seed=lost)
        assert gear_speed(v, fs).usable is ok
        assert gear_speed(v, fs, max_repair_fraction=0.05).usable
    # tooth-spacing errors of 8 % of a pitch rms: intervals scatter by a median 7 % of a pitch,
    # above the default 5 % (+ 0.5 / 40 for the sampling)
    fs, t, v, *_ = sim_gear(40.0, f0=2.5, tooth_err_rad=8e-3)
    g = gear_speed(v, fs)
    assert not g.usable and "scatter" in g.reason
    assert gear_speed(v, fs, max_scatter=0.1).usable
    with pytest.raises(RubexpError, match="repair_tolerance"):
        gear_speed(v, fs, repair_tolerance=0.5)


# --- the speed fallback that never guesses ------------------------------------------------
FS_ORBIT = 2000.0
T_ORBIT = np.arange(4000) / FS_ORBIT  # 2 s: 0.5 Hz bins
FLAT = gear_speed(np.full(T_ORBIT.size, 2.5), FS_ORBIT)


def _noise(rng, rms_m, n=T_ORBIT.size):
    return rms_m / np.sqrt(2) * (rng.standard_normal(n) + 1j * rng.standard_normal(n))


def test_gear_first():
    fs, t, v, true, theta, _ = sim_gear(10.0)
    g = gear_speed(v, fs)
    est = estimate_speed(g, None, fs, 15.0)
    assert est.source == "gear" and est.confidence_cap == 1.0
    np.testing.assert_array_equal(est.speed_hz, g.speed_hz)


def test_flat_gear_clean_1x_uses_the_orbit():
    """A 20 um forward 1X in 2 um rms noise: found within 5 % of the nominal (cap 1) and, with
    no nominal, over the whole band (cap 0.5: not confirmed as the 1X); Jacobsen's estimator
    on Hann is exact for a tone, so noise alone sets the error (far below 0.01 bin)."""
    rng = np.random.default_rng(1)
    z = 20e-6 * np.exp(2j * np.pi * 33.1 * T_ORBIT) + 5e-6 * np.exp(-2j * np.pi * 12.0 * T_ORBIT)
    z = z + _noise(rng, 2e-6)
    for nominal, cap in [(33.33, 1.0), (None, 0.5)]:
        est = estimate_speed(FLAT, z, FS_ORBIT, nominal)
        assert est.source == "orbit_1x" and est.confidence_cap == cap
        assert est.mean_speed_hz == pytest.approx(33.1, abs=0.005)
        assert est.speed_hz.shape == T_ORBIT.shape and est.line_to_floor > est.threshold
        assert est.reason.startswith("gear unusable (flat")


def test_noise_and_non_synchronous_lines_fall_back_to_the_nominal():
    """The bearing-test case: flat gear, proximeters with noise and forward lines at 17.1,
    22.5 and 28.9 Hz, stated 33.33 Hz. The old fallback (strongest forward line in 0.5-1.5 x
    nominal) reported one of them; now nothing stands above the noise within 5 % of 33.33
    Hz, so the nominal is used, with its confidence cap."""
    rng = np.random.default_rng(2)
    z = sum(a * np.exp(2j * np.pi * f * T_ORBIT)
            for a, f in [(30e-6, 17.1), (20e-6, 22.5), (25e-6, 28.9)]) + _noise(rng, 2e-6)
    old = speed_from_orbit(z, FS_ORBIT, 0.5 * 33.33, 1.5 * 33.33)
    assert 17.0 < old < 29.0  # what the orbit-1X fallback used to report
    est = estimate_speed(FLAT, z, FS_ORBIT, 33.33)
    assert est.source == "nominal" and est.mean_speed_hz == 33.33
    assert np.all(est.speed_hz == 33.33) and est.confidence_cap == 0.5
    assert est.line_to_floor < est.threshold and "nominal" in est.reason


def test_no_nominal_and_no_1x_fails_with_no_speed():
    rng = np.random.default_rng(3)
    with pytest.raises(RecordError, match=r"^no speed: gear unusable \(flat"):
        estimate_speed(FLAT, _noise(rng, 2e-6), FS_ORBIT, None)
    with pytest.raises(RecordError, match=r"^no speed: "):
        estimate_speed(None, None, FS_ORBIT, None, n_samples=10)


def test_nominal_above_nyquist_is_said_so():
    est = estimate_speed(FLAT, _noise(np.random.default_rng(4), 2e-6), 50.0, 33.33)
    assert est.source == "nominal" and "Nyquist" in est.reason


def test_line_threshold_holds_its_false_alarm_probability():
    """Noise alone: the ordered-statistic threshold is exact for independent exponential bins
    (checked against a direct simulation of the median of 32 cells), and on full spectra of
    white noise the false-alarm rate over a band of 13 bins is at most the one asked for
    (neighbouring Hann bins are correlated, so slightly below): 400 records at 0.05, expect
    <= 20 + 3 sigma (13)."""
    rng = np.random.default_rng(5)
    thr = line_threshold(32, 17, 0.05)
    cells = rng.exponential(size=(20000, 33))
    floor = np.sort(cells[:, 1:], axis=1)[:, 16]
    assert np.mean(cells[:, 0] / floor > thr) == pytest.approx(0.05, abs=3 * np.sqrt(
        0.05 * 0.95 / 20000))
    hits = sum(orbit_1x_line(_noise(rng, 1.0, 2048), FS_ORBIT, 30.0, 36.0,
                             false_alarm=0.05).detected for _ in range(400))
    assert hits <= 20 + 3 * np.sqrt(400 * 0.05 * 0.95)


def test_messages_speak_the_users_terms():
    """The old speed_from_orbit said "f_hi_hz: must be <= 0.0005"; say what was searched and
    why it cannot be."""
    z = np.exp(2j * np.pi * 0.0002 * np.arange(100) / 0.001)
    with pytest.raises(RubexpError) as info:
        speed_from_orbit(z, 0.001, 16.7, 50.0)
    msg = str(info.value)
    assert "f_hi_hz" not in msg and "f_lo_hz" not in msg
    assert "Nyquist" in msg and "1X" in msg


def test_fast_run_up_keeps_every_pulse():
    """3 -> 18 Hz in 4 s at 5 kHz: 27.8 down to 4.6 samples per tooth within one record, so
    pulse widths in samples change sixfold; they are judged in local pitches. No repair, and
    the speed within one sample per revolution at the top speed, 1 / (60 x 4.6)."""
    fs, t, v, true, theta, p = sim_gear(5000.0 / 180.0, f0=3.0, ramp=3.75, dur=4.0, seed=7)
    g = gear_speed(v, fs)
    assert g.usable, g.reason
    assert (g.n_missing_filled, g.n_spurious_removed) == (0, 0)
    assert abs(g.n_pulses - p.n_teeth_passed) <= 1
    inner = (t > g.pulse_times_s[0]) & (t < g.pulse_times_s[-1])
    assert np.max(np.abs(g.speed_hz[inner] / true[inner] - 1)) < 1 / (60 * 4.6)

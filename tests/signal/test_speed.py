"""Gear speed against a synthetic pulse train with known speed, faults and repair counts."""

import numpy as np
import pytest
from gear_synth import gear_signal  # tests/signal is on sys.path (rootdir-less layout)

from rubexp._validate import RubexpError
from rubexp.signal.filters import lowpass_zero_phase
from rubexp.signal.speed import gear_speed, shaft_angle_from_speed, speed_from_orbit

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
    # the requirement: speed within 0.2 % everywhere inside the record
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
    _, v, _, _ = gear_signal()
    g = gear_speed(v[::7], FS / 7)  # 1200 Hz teeth at 2.86 kHz: ~2.4 samples per tooth
    assert not g.usable and g.reason.startswith("aliased")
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

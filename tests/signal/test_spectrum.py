"""Full spectrum against analytic orbits, plus its identities as property tests."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rubexp._validate import RubexpError
from rubexp.signal.spectrum import (
    full_spectrum,
    harmonic_lines,
    order_vectors,
    synchronous_vector,
)

FS = 1000.0
N = 4096
T = np.arange(N) / FS


def circle(r, f, phase=0.0):
    return r * np.exp(1j * (2 * np.pi * f * T + phase))


@pytest.mark.parametrize("f_hz", [-37.3, -11.7, 8.05, 19.5, 123.4])
@pytest.mark.parametrize("window", ["hann", "boxcar", "hamming", "blackman"])
def test_circle_gives_one_line_of_its_radius(f_hz, window):
    z = circle(0.7, f_hz, 0.3) + (0.2 - 0.1j)  # DC offset: the orbit centre
    peak = full_spectrum(z, FS, window=window).dominant()
    # Jacobsen with the window constant: exact for Hann/boxcar, <0.5 % of a bin otherwise;
    # amplitude read from the DTFT at the estimate: < 1e-3 relative.
    assert peak.whirl_hz == pytest.approx(f_hz, abs=0.01 * FS / N)
    assert np.sign(peak.whirl_hz) == np.sign(f_hz)
    assert peak.amplitude == pytest.approx(0.7, rel=1e-3)
    # leakage onto the mirror line -f: tapered windows < 1e-4; boxcar sidelobes fall as
    # 1 / (pi * distance in bins), distance 2|f| / df, and directivity moves by 2B/F
    mirror_bins = 2 * abs(f_hz) / (FS / N)
    tol = 2.0 / (np.pi * mirror_bins) if window == "boxcar" else 1e-3
    assert peak.directivity == pytest.approx(np.sign(f_hz), abs=tol)


def test_line_orbit_splits_half_forward_half_backward():
    z = 0.8 * np.cos(2 * np.pi * 12.3 * T) * np.exp(1j * 0.6)  # tilted straight line
    s = full_spectrum(z, FS)
    assert s.forward(12.3) == pytest.approx(0.4, rel=1e-6)
    assert s.backward(12.3) == pytest.approx(0.4, rel=1e-6)
    major, minor, direction = s.ellipse(12.3)
    assert major == pytest.approx(0.8, rel=1e-6) and minor < 1e-6 and direction == "line"


@pytest.mark.parametrize("a,b,direction", [(0.5, 0.2, "forward"), (0.2, 0.5, "backward")])
def test_ellipse_axes_from_forward_and_backward(a, b, direction):
    f = 9.87
    z = a * np.exp(2j * np.pi * f * T) + b * np.exp(-2j * np.pi * f * T + 1.1j)
    major, minor, d = full_spectrum(z, FS).ellipse(f)
    # |z| over the orbit ranges from |a-b| to a+b: the ellipse semi-axes
    assert major == pytest.approx(np.abs(z).max(), rel=1e-4)
    assert minor == pytest.approx(np.abs(z).min(), rel=1e-3)
    assert d == direction


def test_dominant_with_noise_and_exclusion():
    rng = np.random.default_rng(3)
    z = circle(1.0, 20.0) + circle(0.3, -7.77, 1.0)
    z = z + 0.3 * (rng.standard_normal(N) + 1j * rng.standard_normal(N))
    s = full_spectrum(z, FS)
    assert s.dominant().whirl_hz == pytest.approx(20.0, abs=0.05 * FS / N)
    sub = s.dominant(exclude=[20.0])
    # SNR per bin ~ 0.3 / (0.42 / sqrt(N * 0.375)) ~ 28: within 0.1 bin
    assert sub.whirl_hz == pytest.approx(-7.77, abs=0.1 * FS / N)
    assert sub.amplitude == pytest.approx(0.3, rel=0.05)


def test_harmonic_lines_and_order_tracking():
    speed = 15.0
    z = (circle(1.0, speed, 0.2) + circle(0.1, -speed) + circle(0.3, speed / 2)
         + circle(0.05, 3 * speed, -0.4))
    lines = harmonic_lines(z, FS, speed)
    assert abs(lines[1.0]) == pytest.approx(1.0, rel=1e-3)
    assert abs(lines[-1.0]) == pytest.approx(0.1, rel=1e-2)
    assert abs(lines[0.5]) == pytest.approx(0.3, rel=1e-3)
    assert abs(lines[3.0]) == pytest.approx(0.05, rel=2e-2)
    assert abs(lines[2.0]) < 1e-3
    phi = 2 * np.pi * speed * T
    vec = order_vectors(z, phi, (1.0, -1.0, 0.5, 3.0))
    assert vec[1.0] == pytest.approx(np.exp(0.2j), abs=1e-9)
    assert vec[3.0] == pytest.approx(0.05 * np.exp(-0.4j), abs=1e-9)
    # forward and backward 1X are fitted jointly: exact for a pure 1X ellipse
    ellipse_1x = circle(1.0, speed, 0.2) + circle(0.1, -speed)
    assert synchronous_vector(ellipse_1x, phi) == pytest.approx(np.exp(0.2j), abs=1e-12)


def test_synchronous_vector_follows_a_ramp():
    phi = 2 * np.pi * (5.0 * T + 2.0 * T**2)  # 5 -> ~21 Hz
    z = 2e-4 * np.exp(1j * (phi + 0.9)) + 5e-5 * np.exp(-1j * phi) + 1e-3
    assert synchronous_vector(z, phi) == pytest.approx(2e-4 * np.exp(0.9j), abs=1e-12)


def test_bad_input_raises():
    with pytest.raises(RubexpError, match="window"):
        full_spectrum(np.ones(64), FS, window="kaiserish")
    with pytest.raises(RubexpError, match="nfft"):
        full_spectrum(np.ones(64), FS, nfft=10)
    with pytest.raises(RubexpError, match="NaN"):
        full_spectrum(np.array([1.0, np.nan, 0, 0, 0]), FS)


orbits = st.lists(st.tuples(st.floats(0.0, 2.0), st.integers(-200, 200),
                            st.floats(-np.pi, np.pi)), min_size=1, max_size=5)
windows = st.sampled_from(["boxcar", "hann", "blackman"])


def _orbit(parts, noise_seed=None):
    n = 512
    t = np.arange(n) / FS
    z = np.zeros(n, complex)
    for r, k, ph in parts:
        z += r * np.exp(1j * (2 * np.pi * k * FS / n * t + ph))
    if noise_seed is not None:
        rng = np.random.default_rng(noise_seed)
        z += 0.1 * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    return z


@settings(max_examples=40, deadline=None)
@given(orbits, st.integers(0, 1000), windows)
def test_parseval(parts, seed, window):
    z = _orbit(parts, seed)
    s = full_spectrum(z, FS, window=window, remove_mean=False)
    w = __import__("scipy.signal", fromlist=["get_window"]).get_window(window, len(z))
    expected = np.sum(np.abs(w * z) ** 2) / np.sum(w**2)
    assert s.mean_square() == pytest.approx(expected, rel=1e-9)
    if window == "boxcar":
        # rotary split: power(x) + power(y) = power(F) + power(B) (+ DC)
        assert s.mean_square() == pytest.approx(np.mean(z.real**2) + np.mean(z.imag**2),
                                                rel=1e-9)


@settings(max_examples=40, deadline=None)
@given(orbits, st.floats(-np.pi, np.pi), windows)
def test_probe_rotation_leaves_amplitudes(parts, theta, window):
    z = _orbit(parts, 1)
    a = full_spectrum(z, FS, window=window).amplitude
    b = full_spectrum(z * np.exp(1j * theta), FS, window=window).amplitude
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(orbits, windows)
def test_spin_reversal_flips_forward_and_backward(parts, window):
    z = _orbit(parts, 2)
    s, c = full_spectrum(z, FS, window=window), full_spectrum(np.conj(z), FS, window=window)
    # amplitude at +f of conj(z) equals amplitude at -f of z (bin 0 and the even-N
    # Nyquist bin -fs/2 map to themselves)
    f = s.freq_hz
    inner = np.abs(f) < FS / 2
    np.testing.assert_allclose(np.interp(-f[inner], c.freq_hz, c.amplitude), s.amplitude[inner],
                               rtol=1e-9, atol=1e-12)
    if s.amplitude.max() > 0:
        ps = s.dominant(f_min_hz=0.0, peak_method="none")
        pc = c.dominant(f_min_hz=0.0, peak_method="none")
        assert ps.amplitude == pytest.approx(pc.amplitude, rel=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.floats(0.01, 5.0), st.floats(-np.pi, np.pi), st.integers(5, 200))
def test_real_signal_is_a_line_orbit(r, phase, k):
    f = k * FS / 512
    x = r * np.cos(2 * np.pi * f * np.arange(512) / FS + phase)
    s = full_spectrum(x, FS, window="boxcar")
    assert s.forward(f) == pytest.approx(r / 2, rel=1e-9)
    assert s.backward(f) == pytest.approx(r / 2, rel=1e-9)
    np.testing.assert_allclose(s.amplitude, s.amplitude[::-1][np.r_[len(x) - 1, :len(x) - 1]],
                               rtol=1e-9, atol=1e-12)

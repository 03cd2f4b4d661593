"""Double integration of known accelerations: amplitude, phase, no drift."""

import numpy as np
import pytest

from rubexp._validate import RubexpError
from rubexp.signal.integrate import (
    double_integrate,
    double_integrate_td,
    integration_gain,
    settling_samples,
)

FS = 2000.0
T = np.arange(int(8 * FS)) / FS


def _amp_phase(y, f_hz, sl):
    a = np.column_stack([np.cos(2 * np.pi * f_hz * T[sl]), np.sin(2 * np.pi * f_hz * T[sl])])
    c, *_ = np.linalg.lstsq(a, y[sl], rcond=None)
    return np.hypot(*c), np.arctan2(c[0], c[1])


@pytest.mark.parametrize("f_hz", [9.0, 11.3, 23.03, 60.0])
def test_sinusoid_dc_and_noise(f_hz):
    rng = np.random.default_rng(int(f_hz * 10))
    amp = 1e-4
    acc = (-amp * (2 * np.pi * f_hz) ** 2 * np.sin(2 * np.pi * f_hz * T + 0.3)
           + 0.5 + 0.05 * rng.standard_normal(T.size))  # DC offset 0.5 m/s^2, noise
    hp = 0.4 * 9.0  # 0.4 of the lowest shaft frequency tested
    d = double_integrate(acc, FS, highpass_hz=hp, lowpass_hz=200.0)
    edge = settling_samples(FS, hp)
    sl = slice(edge, -edge)
    a, ph = _amp_phase(d, f_hz, sl)
    assert a == pytest.approx(amp, rel=0.01)  # the 1 %
    assert ph == pytest.approx(0.3, abs=0.01)
    # no drift: the residual after removing the tone is small and flat (noise integrates
    # to ~ 0.05 / (2 pi hp)^2 / sqrt(bandwidth) ~ 1e-5 m at most near hp)
    resid = d[sl] - amp * np.sin(2 * np.pi * f_hz * T[sl] + 0.3)
    halves = np.array_split(resid, 4)
    assert max(abs(h.mean()) for h in halves) < 0.02 * amp
    assert np.std(resid) < 0.1 * amp


def test_complex_orbit_keeps_direction():
    z = 2e-4 * np.exp(-2j * np.pi * 7.0 * T) + 5e-5 * np.exp(2j * np.pi * 21.0 * T)
    acc = -(2 * np.pi * 7.0) ** 2 * 2e-4 * np.exp(-2j * np.pi * 7.0 * T) \
        - (2 * np.pi * 21.0) ** 2 * 5e-5 * np.exp(2j * np.pi * 21.0 * T) + (0.3 - 0.2j)
    d = double_integrate(acc, FS, highpass_hz=3.0)
    edge = settling_samples(FS, 3.0)
    np.testing.assert_allclose(d[edge:-edge], z[edge:-edge], atol=0.01 * 2e-4)


def test_time_domain_cross_check_agrees_in_the_middle():
    f_hz = 15.0
    acc = -(2 * np.pi * f_hz) ** 2 * 1e-4 * np.sin(2 * np.pi * f_hz * T) + 0.2
    d_fd = double_integrate(acc, FS, highpass_hz=5.0)
    d_td = double_integrate_td(acc, FS, highpass_hz=1.5)
    sl = slice(4000, -4000)
    # 3 filtfilt passes of a 2nd-order high-pass at 1.5 Hz attenuate 15 Hz by
    # (1 + (1.5/15)^4)^-3 ~ 3e-4; the two trapezoids' gain error (w dt)^2 / 12 each is
    # ~ 4e-4 together; the frequency-domain path keeps ~4e-4 of edge leakage 2 s in:
    # 1.5e-3 of the amplitude in all. The time-domain path's end transients shift
    # its global mean, so compare the shapes about their means over the middle.
    np.testing.assert_allclose(d_td[sl] - d_td[sl].mean(), d_fd[sl] - d_fd[sl].mean(),
                               atol=1.5e-3 * 1e-4)


def test_gain_shape():
    f = np.array([0.0, 1.0, 1.5, 2.0, 50.0, 100.0, 110.0, 125.0, 200.0])
    g = integration_gain(f, 2.0, 100.0)
    np.testing.assert_allclose(g, [0, 0, 0.5, 1, 1, 1, 0.5 * (1 + np.cos(np.pi * 0.4)), 0, 0])


def test_bad_bands_raise():
    with pytest.raises(RubexpError, match="lowpass_hz"):
        double_integrate(np.zeros(4000), FS, highpass_hz=5.0, lowpass_hz=3.0)
    with pytest.raises(RubexpError, match="shorter"):
        double_integrate(np.zeros(100), FS, highpass_hz=5.0)

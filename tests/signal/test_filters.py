"""Zero-phase filters against the analytic Butterworth response."""

import numpy as np
import pytest

from rubexp._validate import RubexpError
from rubexp.signal.filters import bandpass_zero_phase, highpass_zero_phase, lowpass_zero_phase

FS = 1000.0
T = np.arange(20000) / FS


def _gain(y: np.ndarray, f_hz: float) -> tuple[float, float]:
    """Amplitude and phase of the tone f_hz in y (least squares on the middle half)."""
    sl = slice(len(y) // 4, 3 * len(y) // 4)
    a = np.column_stack([np.cos(2 * np.pi * f_hz * T[sl]), np.sin(2 * np.pi * f_hz * T[sl])])
    c, *_ = np.linalg.lstsq(a, y[sl], rcond=None)
    return float(np.hypot(*c)), float(np.arctan2(-c[1], c[0]))


@pytest.mark.parametrize("f_hz", [2.0, 20.0, 50.0, 80.0, 150.0])
def test_lowpass_gain_is_squared_butterworth_and_phase_zero(f_hz):
    fc, n = 50.0, 4
    y = lowpass_zero_phase(np.cos(2 * np.pi * f_hz * T), FS, fc, n)
    amp, ph = _gain(y, f_hz)
    # filtfilt squares the analog-prototype magnitude 1/sqrt(1+(f/fc)^2n) (the bilinear warp
    # at f <= 150 Hz, fs = 1 kHz shifts it by < 2 %, so compare with 2 % relative + 1e-4).
    fw = np.tan(np.pi * f_hz / FS) / np.tan(np.pi * fc / FS)
    expected = 1.0 / (1.0 + fw ** (2 * n))
    assert amp == pytest.approx(expected, rel=1e-6, abs=1e-6)
    if expected > 1e-3:
        assert abs(ph) < 1e-6  # zero phase up to round-off


def test_highpass_removes_dc_keeps_tone():
    x = 3.0 + np.sin(2 * np.pi * 10 * T)
    y = highpass_zero_phase(x, FS, 1.0)
    amp, ph = _gain(y, 10.0)
    assert amp == pytest.approx(1.0, abs=1e-6)  # 10 Hz is 10x the 1 Hz corner: (1+1e-8)^-1
    assert abs(np.mean(y[5000:-5000])) < 1e-3


def test_complex_input_filters_real_and_imag_separately():
    x = np.exp(2j * np.pi * 5 * T) + 0.5 * np.exp(-2j * np.pi * 200 * T)
    y = lowpass_zero_phase(x, FS, 50.0)
    assert np.iscomplexobj(y)
    np.testing.assert_allclose(y[2000:-2000], np.exp(2j * np.pi * 5 * T[2000:-2000]), atol=1e-5)


def test_bandpass_passes_centre():
    y = bandpass_zero_phase(np.sin(2 * np.pi * 20 * T) + 1.0, FS, 5.0, 80.0)
    assert _gain(y, 20.0)[0] == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("kwargs", [dict(cutoff_hz=500.0), dict(cutoff_hz=-1.0),
                                    dict(cutoff_hz=10.0, order=0)])
def test_bad_arguments_raise(kwargs):
    with pytest.raises(RubexpError):
        lowpass_zero_phase(np.zeros(100), FS, **kwargs)


def test_nan_input_raises():
    x = np.zeros(100)
    x[7] = np.nan
    with pytest.raises(RubexpError, match="NaN"):
        lowpass_zero_phase(x, FS, 10.0)

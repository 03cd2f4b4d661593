"""Full-spectrum cascade against known chirps."""

import numpy as np
import pytest

from rubexp._validate import RubexpError
from rubexp.signal.cascade import full_spectrum_cascade

FS = 500.0
T = np.arange(int(30 * FS)) / FS


@pytest.mark.parametrize("sign", [1, -1])
def test_chirp_whirl_tracked_with_sign(sign):
    rate = 0.5  # Hz/s: 1 Hz across a 2 s window, i.e. two bins of smear at most
    f_inst = 4.0 + rate * T
    z = 3e-4 * np.exp(sign * 2j * np.pi * (4.0 * T + 0.5 * rate * T**2)) + 1e-3
    c = full_spectrum_cascade(z, FS, window_s=2.0, step_s=0.5, speed_hz=f_inst)
    truth = sign * (4.0 + rate * c.times_s)
    # one spectral bin (0.5 Hz) is the tolerance; the symmetric smear keeps the
    # peak centred so 0.1 bin holds
    np.testing.assert_allclose(c.whirl_hz, truth, atol=0.1 / c.window_s)
    assert np.all(np.sign(c.directivity) == sign)
    np.testing.assert_allclose(c.order[np.arange(len(c.times_s)),
                                       np.argmax(c.amplitude, axis=1)], sign, atol=0.1)
    assert c.times_s[0] == pytest.approx(1.0) and c.times_s[-1] <= 29.0 + 1e-9


def test_steady_circle_amplitude_calibrated():
    z = 2.0 * np.exp(-2j * np.pi * 8.0 * T)
    c = full_spectrum_cascade(z, FS, window_s=4.0, step_s=1.0)
    # 8 Hz falls on a bin of a 4 s window: the Hann magnitude scaling gives the radius
    np.testing.assert_allclose(c.whirl_amplitude, 2.0, rtol=1e-9)
    np.testing.assert_allclose(c.whirl_hz, -8.0, atol=1e-9)


def test_window_longer_than_record_raises():
    with pytest.raises(RubexpError, match="window_s"):
        full_spectrum_cascade(np.ones(100), FS, window_s=1.0, step_s=0.1)

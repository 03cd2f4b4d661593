"""The analog part of the measurement chain: probe axes, runout, low-pass, noise, ADC.

Pure array functions used by :func:`rubexp.sim.sensors.measure`; each owns one step of what
happens between the true motion and the stored ADC counts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "to_probe_frame", "probe_angles_rad", "surface_runout", "lowpass_sos",
    "lowpass_response", "butterworth_noise_bandwidth_hz", "shaped_noise", "adc_quantise",
    "adc_lsb",
]


def to_probe_frame(z_spin: np.ndarray, spin: str) -> np.ndarray:
    """Map a complex motion from the spin frame to the probes' ``x + i y``.

    The :class:`~rubexp.sim.motion.Motion` is written in the frame where the rotor spins
    counter-clockwise (x towards y). With ``spin == "x_to_y"`` the probes share that frame and
    ``z_probe = z_spin``. With ``spin == "y_to_x"`` the rotor spins from the y probe towards the
    x probe, so the probes see the mirror image: ``z_probe = conj(z_spin)`` (x probe unchanged,
    y probe sign reversed). The map is its own inverse, so processing undoes it by applying it
    again to ``prox_x + i prox_y``.

    Parameters
    ----------
    z_spin : complex ndarray
        Motion in the counter-clockwise spin frame.
    spin : {"x_to_y", "y_to_x"}
        The rig's spin direction.

    Returns
    -------
    complex ndarray
        The same motion in probe axes.
    """
    if spin == "x_to_y":
        return np.asarray(z_spin)
    if spin == "y_to_x":
        return np.conj(z_spin)
    raise ValueError(f"spin must be 'x_to_y' or 'y_to_x', got {spin!r}")


def probe_angles_rad(spin: str) -> tuple[float, float]:
    """Angular positions of the x and y probes, measured in the spin frame from its x axis.

    Under the map of :func:`to_probe_frame` the x probe looks along the spin frame's x axis
    and the y probe along +y (``x_to_y``) or -y (``y_to_x``).
    """
    return (0.0, math.pi / 2 if spin == "x_to_y" else -math.pi / 2)


def surface_runout(
    shaft_angle_rad: np.ndarray,
    probe_angle_rad: float,
    amplitudes: Sequence[float],
    phases_rad: Sequence[float],
) -> np.ndarray:
    """Runout seen by one probe: a profile fixed on the shaft, read at the probe's angle.

    The probe at angle ``psi`` faces the shaft's material angle ``psi - theta``; the profile is
    ``r(phi) = sum_n A_n cos(n phi - p_n)`` over orders ``n = 1, 2, ...``. The order-1 term
    seen by an x/y pair is a forward circle ``A_1 exp(i (theta + p_1))`` in the spin frame
    (a bow or slow-roll vector), as a real shaft shows.

    Parameters
    ----------
    shaft_angle_rad : ndarray
        Shaft rotation angle at the sample instants.
    probe_angle_rad : float
        The probe's angular position in the spin frame.
    amplitudes, phases_rad : sequences of float
        ``A_n`` and ``p_n`` for orders 1, 2, ... (any unit; the result has the same).

    Returns
    -------
    ndarray
        Runout at each sample.
    """
    phi = probe_angle_rad - np.asarray(shaft_angle_rad, dtype=float)
    out = np.zeros_like(phi)
    for n, (amp, ph) in enumerate(zip(amplitudes, phases_rad, strict=True), start=1):
        if amp:
            out += amp * np.cos(n * phi - ph)
    return out


def lowpass_sos(cutoff_hz: float, order: int, sample_rate_hz: float) -> np.ndarray:
    """A digital twin of the analog Butterworth low-pass, as second-order sections.

    Bilinear transform with the cutoff pre-warped, so the magnitude at ``cutoff_hz`` is exactly
    ``1/sqrt(2)``; at the integrator's rate (>= 50x the cutoff) the response matches the analog
    filter to better than 0.1 % in magnitude and 0.1 deg in phase below the cutoff.
    """
    nyq = sample_rate_hz / 2
    if not cutoff_hz < nyq:
        raise ValueError(f"low-pass cutoff {cutoff_hz} Hz must be below Nyquist {nyq} Hz")
    from scipy import signal as sps  # loaded on first use: importing rubexp.sim stays light

    return sps.butter(order, cutoff_hz, btype="low", output="sos", fs=sample_rate_hz)


def lowpass_response(frequency_hz: np.ndarray | float, cutoff_hz: float,
                     order: int) -> np.ndarray:
    """Complex response ``H(i 2 pi f)`` of the analog Butterworth low-pass (for checks)."""
    from rubexp.signal.filters import analog_lowpass_response

    return analog_lowpass_response(frequency_hz, cutoff_hz, order)


def butterworth_noise_bandwidth_hz(cutoff_hz: float, order: int) -> float:
    """Equivalent noise bandwidth of an order-``n`` Butterworth low-pass.

    ``B = f_c (pi / 2n) / sin(pi / 2n)``: white noise of one-sided density ``S`` comes out with
    variance ``S B``.
    """
    x = math.pi / (2 * order)
    return cutoff_hz * x / math.sin(x)


def shaped_noise(
    rng: np.random.Generator,
    n: int,
    rms_out: float,
    sample_rate_hz: float,
    cutoff_hz: float,
    order: int,
) -> np.ndarray:
    """White noise at ``sample_rate_hz`` scaled to have ``rms_out`` once low-passed.

    The sensor noise is broadband; what a record shows is its part inside the low-pass. The
    input standard deviation is ``rms_out * sqrt(fs / (2 B))`` with ``B`` the filter's noise
    bandwidth, so the level after the filter does not depend on the integrator's rate.
    """
    if rms_out == 0:
        return np.zeros(n)
    sigma = rms_out * math.sqrt(sample_rate_hz / (2 * butterworth_noise_bandwidth_hz(
        cutoff_hz, order)))
    return rng.normal(0.0, sigma, n)


def adc_lsb(bits: int, range_v: float) -> float:
    """Volts per count of a bipolar ADC spanning ``[-range_v, range_v)``."""
    return 2 * range_v / 2**bits


def adc_quantise(volts: np.ndarray, bits: int, range_v: float) -> tuple[np.ndarray, int]:
    """Quantise volts to signed ADC counts (round to nearest, clip at the rails).

    Returns
    -------
    counts : int16 ndarray (int32 above 16 bits)
        ``volts / lsb`` rounded and clipped to ``[-2^(bits-1), 2^(bits-1) - 1]``.
    n_clipped : int
        Samples that hit a rail (saturated inputs).
    """
    lsb = adc_lsb(bits, range_v)
    lo, hi = -(2 ** (bits - 1)), 2 ** (bits - 1) - 1
    c = np.rint(np.asarray(volts, dtype=float) / lsb)
    n_clipped = int(np.count_nonzero((c < lo) | (c > hi)))
    c = np.clip(c, lo, hi)
    return c.astype(np.int16 if bits <= 16 else np.int32), n_clipped

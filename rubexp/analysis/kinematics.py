"""Contact kinematics of a window, with uncertainties from the record itself.

The rub regime is a statement about the contact: is the rotor at the stator's bore (full
annular rub), never there (no rub), or there part of the time (partial rub), and in full
backward rub, does its surface roll without slip? Each test here compares a measured quantity
with its physical value *in units of its own standard uncertainty*, derived from the record:

* **Lines of the relative orbit** (:func:`orbit_lines`): the strongest lines of
  ``z_rel = z_r - z_s`` fitted by least squares (frequencies refined by Gauss-Newton), their
  amplitudes corrected for the acquisition's low-pass (analog, and the matching digital one
  applied at ingestion: both known exactly), and for each line the noise floor of the
  residual spectrum beside it, which is the standard uncertainty of its amplitude (the
  least-squares amplitude error of a line in noise whose window-corrected bins have median
  ``m`` is about ``m``: Hann's noise gain 1.5/N against the fit's 1/N, and a Rayleigh bin's
  rms = 1.2 x its median, cancel).
* **Whirl frequency** uncertainty from the Cramer-Rao bound of a line in noise,
  ``sigma_f = sqrt(6) / (2 pi T) * sigma_A / A``.
* **Slip** (:func:`slip_estimate`): rolling means no slip at the contact, ``|w| r = a Omega``,
  with ``r`` the measured relative radius (the coherent radius ``sqrt(sum |A_k|^2)`` of the
  relative orbit: C plus the contact's compliance, whatever its stiffness). The slip ratio
  ``s = 1 - |w| r / (a Omega)`` is 0 when rolling and positive while slipping; its
  uncertainty combines the frequency and radius uncertainties with the stated tolerance of
  the contact radius ``a`` and of the low-pass corner (a 2 % corner error changes the
  correction at ``x = f / f_c`` by ``n x^2n / (1 + x^2n) * 2 %``).
* **Contact** (:mod:`rubexp.analysis.contact`): per sample, the relative radius ``rho`` against the
  contact threshold ``C (1 - clearance tolerance) - k sigma_rho``, where ``sigma_rho`` is the
  measurement noise of one sample (the white floor of the relative orbit's spectrum above its
  lines, through the acquisition bandwidth), the integration's unsettled residual when the
  window reaches the record's ends, and the proximeters' slow-roll runout when the baseline
  fit knows it. Full contact: the rotor is at the bore 99 % of the time or more; no rub: it
  never gets there; both judged on the 1st and 99th percentiles of ``rho`` in units of
  ``sigma_rho``.

:data:`K_SIGMA` (3) is the number of standard uncertainties a decision needs: a state whose
statistic lies within it is not rejected (false rejection 0.13 % one-sided for a Gaussian).
Confidences are ``Phi(margin / sigma)``: 0.5 at a decision boundary, near 1 far from it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["K_SIGMA", "FULL_CONTACT_FRACTION", "LOWPASS_CORNER_TOLERANCE", "OrbitLines",
           "line_frequency_sigma_hz",
           "orbit_lines", "SlipEstimate", "slip_estimate", "phi", "white_floor",
           "lowband_noise", "corner_tolerance_term", "undo_acquisition",
           "undo_acquisition_over", "DECONVOLUTION_PAD_S",
           "AngularRate", "angular_rate", "block_rates", "noise_path_factor"]

#: Standard uncertainties a statistic must lie beyond its physical value to reject it.
K_SIGMA = 3.0
#: Full annular rub: the rotor at the bore at least this share of the time (the 1st
#: percentile of the relative radius at the contact).
FULL_CONTACT_FRACTION = 0.99
#: Relative tolerance of an analog low-pass corner (component tolerance of a real filter).
LOWPASS_CORNER_TOLERANCE = 0.02
_GUARD_BINS = 3
_FLOOR_BINS = 20

Gain = Callable[[NDArray[np.float64]], NDArray[np.float64]]


def phi(z: float) -> float:
    """The standard normal CDF."""
    if not math.isfinite(z):
        return 1.0 if z > 0 else 0.0 if z < 0 else 0.5
    return 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))


def line_frequency_sigma_hz(amplitude: float, sigma_amplitude: float, duration_s: float
                            ) -> float:
    """Cramer-Rao standard uncertainty (Hz) of a line's frequency fitted over ``duration_s``:
    ``sqrt(6) / (2 pi T) * sigma_A / A`` (amplitudes in one unit); inf without a line."""
    if amplitude == 0 or duration_s <= 0:
        return math.inf
    return math.sqrt(6.0) / (2 * math.pi * duration_s) * sigma_amplitude / amplitude


@dataclass(frozen=True)
class OrbitLines:
    """The strongest lines of an orbit, corrected for the acquisition's low-pass.

    Attributes
    ----------
    freq_hz : ndarray
        Signed frequencies (Hz), strongest first.
    amp_m : ndarray
        Complex amplitudes (0-peak, m), divided by the acquisition gain at each frequency.
    sigma_amp_m : ndarray
        Standard uncertainty of each amplitude (the residual's floor beside the line, also
        gain-corrected).
    gain : ndarray
        The acquisition gain applied (1 in the flat band).
    duration_s : float
        Length of the window fitted.
    residual : ndarray
        The orbit minus its lines (as measured, not gain-corrected).
    """

    freq_hz: NDArray[np.float64]
    amp_m: NDArray[np.complex128]
    sigma_amp_m: NDArray[np.float64]
    gain: NDArray[np.float64]
    duration_s: float
    residual: NDArray[np.complex128]

    def __len__(self) -> int:
        return int(self.freq_hz.size)

    @property
    def coherent_radius_m(self) -> float:
        """``sqrt(sum |A_k|^2)``: the rms radius of the lines' orbit (Parseval)."""
        return float(np.sqrt(np.sum(np.abs(self.amp_m) ** 2)))

    def sigma_freq_hz(self, k: int = 0, sigma_amp_m: float | None = None) -> float:
        """Cramer-Rao standard uncertainty of line ``k``'s frequency (with the amplitude
        uncertainty ``sigma_amp_m`` instead of the fit's, when given)."""
        sig = float(self.sigma_amp_m[k]) if sigma_amp_m is None else float(sigma_amp_m)
        return line_frequency_sigma_hz(abs(complex(self.amp_m[k])), sig, self.duration_s)

    def whirl_index(self) -> int:
        """The strongest line that stands out of its own noise floor (``|A| >= K_SIGMA
        sigma_A``: integrated accelerometer noise near the high-pass comes out of a fit as
        weak "lines" no higher than a few floors), else the strongest."""
        for k in range(len(self)):
            if abs(complex(self.amp_m[k])) >= K_SIGMA * float(self.sigma_amp_m[k]):
                return k
        return 0

    def counter_line(self, k: int = 0) -> tuple[complex, float]:
        """The line at ``-freq_hz[k]`` when one was fitted (amplitude, its uncertainty), else
        zero with the floor of line ``k`` as uncertainty."""
        f = float(self.freq_hz[k])
        tol = 0.5 / self.duration_s if self.duration_s > 0 else 0.0
        for j in range(len(self)):
            if j != k and abs(float(self.freq_hz[j]) + f) <= tol:
                return complex(self.amp_m[j]), float(self.sigma_amp_m[j])
        return 0j, float(self.sigma_amp_m[k])


def white_floor(residual: NDArray[np.complex128], sample_rate_hz: float, f_lo_hz: float,
                f_hi_hz: float) -> float:
    """Per-sample rms of the white part of ``residual``: its spectrum's median bin amplitude
    in ``[f_lo_hz, f_hi_hz]`` (both signs) scaled back to one sample (Hann, amplitude
    corrected: ``median / (0.83 sqrt(1.5 / N))``, 0.83 the median of a unit-rms Rayleigh)."""
    from rubexp.signal.spectrum import full_spectrum

    n = residual.shape[0]
    if n < 16 or f_hi_hz <= f_lo_hz:
        return 0.0
    spec = full_spectrum(residual, sample_rate_hz)
    af = np.abs(spec.freq_hz)
    band = (af >= f_lo_hz) & (af <= f_hi_hz)
    if band.sum() < 8:
        return 0.0
    med = float(np.median(spec.amplitude[band]))
    return med / (0.8326 * math.sqrt(1.5 / n))


def lowband_noise(residual: NDArray[np.complex128], sample_rate_hz: float, highpass_hz: float,
                  lowpass_hz: float, rotor: NDArray[np.complex128] | None = None) -> float:
    """Rms of the integrated accelerometer noise in a stator integration's residual path.

    White acceleration noise integrated twice through the path's gain ``G`` has a
    displacement spectrum ``G(f)^2 / f^4``: most of it within ``[hp / 2, 1.5 hp]``. The
    residual's power in that band, divided by the share of the noise model's power that lies
    there, estimates the noise's rms. Real stator motion in that band (a bounce below the
    shaft speed) moves the rotor too, while the accelerometer's noise does not: with the
    ``rotor`` orbit given, the part of the band that is proportional to the rotor's own band
    is taken out first.
    """
    from rubexp.signal.integrate import integration_gain

    r = np.asarray(residual, dtype=np.complex128)
    n = r.shape[0]
    if n < 16:
        return 0.0
    fs = float(sample_rate_hz)
    af = np.abs(np.fft.fftfreq(n, 1.0 / fs))
    band = (af >= 0.5 * highpass_hz) & (af <= 1.5 * highpass_hz)
    s_b = np.fft.fft(r - r.mean())[band]
    if rotor is not None and rotor.shape[0] == n:
        q_b = np.fft.fft(np.asarray(rotor) - np.mean(rotor))[band]
        qq = float(np.vdot(q_b, q_b).real)
        if qq > 0:
            s_b = s_b - (np.vdot(q_b, s_b) / qq) * q_b
    power = float(np.sum(np.abs(s_b) ** 2)) / n ** 2
    f = np.linspace(0.5 * highpass_hz, 1.25 * lowpass_hz, 4096)
    dens = integration_gain(f, highpass_hz, lowpass_hz) ** 2 / f ** 4
    share = float(np.sum(dens[f <= 1.5 * highpass_hz]) / np.sum(dens))
    return math.sqrt(power / share) if share > 0 else 0.0


def noise_path_factor(sample_rate_hz: float, highpass_hz: float, lowpass_hz: float) -> float:
    """Rms displacement (m) per unit rms of white acceleration noise (m/s^2, per sample)
    through the residual path's gain ``G(f) / (2 pi f)^2``."""
    from rubexp.signal.integrate import integration_gain

    fs = float(sample_rate_hz)
    f = np.linspace(0.5 * highpass_hz, 1.25 * lowpass_hz, 4096)
    df = float(f[1] - f[0])
    dens = integration_gain(f, highpass_hz, lowpass_hz) ** 2 / (2 * np.pi * f) ** 4
    return math.sqrt(2.0 / fs * float(np.sum(dens)) * df)


def undo_acquisition(z: NDArray[np.complex128], sample_rate_hz: float,
                     response: Callable[[NDArray[np.float64]], NDArray[np.complex128]], *,
                     min_gain: float = 0.3) -> NDArray[np.complex128]:
    """The orbit ``z`` with the acquisition's complex response divided out.

    Probes and accelerometers pass the same analog low-pass, so the relative orbit is the true
    one filtered by it; its phase changes with frequency, which bends a constant-radius orbit
    whose whirl rate varies (stick-slip, beats) into one whose radius does not stay at the
    clearance. Dividing the spectrum by the response where ``|H| >= min_gain`` (and dropping
    what lies beyond, which is noise) restores the orbit's shape; ``response(f)`` takes signed
    frequencies.
    """
    n = z.shape[0]
    spec = np.fft.fft(z)
    f = np.fft.fftfreq(n, 1.0 / sample_rate_hz)
    h = np.asarray(response(np.asarray(f, dtype=np.float64)), dtype=np.complex128)
    keep = np.abs(h) >= min_gain
    out = np.zeros_like(spec)
    out[keep] = spec[keep] / h[keep]
    return np.fft.ifft(out)


#: Orbit taken on either side of a stretch while the acquisition's low-pass is undone (s): its
#: inverse, band-limited where ``|H| >= 0.3``, has died out within a few of the low-pass's
#: periods (0.05 s at 100 Hz); twice that, so that the tapers' own spectra stay narrow.
DECONVOLUTION_PAD_S = 0.1


def undo_acquisition_over(z: NDArray[np.complex128], i0: int, i1: int, sample_rate_hz: float,
                          response: Callable[[NDArray[np.float64]], NDArray[np.complex128]]
                          ) -> NDArray[np.complex128]:
    """Samples ``i0:i1`` of ``z`` with the acquisition's response divided out
    (:func:`undo_acquisition`), mean removed.

    The division is done over the stretch with up to :data:`DECONVOLUTION_PAD_S` of ``z`` on
    either side, faded in and out by half-Hann tapers, and the stretch cut back out: divided
    out over the stretch alone, the jump between its two ends (the FFT's period) rang through
    its first and last tenth (relative radius 0.47-1.30 C on a steady rolling record whose
    true radius is constant to 1e-4 C).
    """
    from rubexp.signal.integrate import taper_ramp

    pad = int(math.ceil(DECONVOLUTION_PAD_S * sample_rate_hz))
    a, b = max(0, i0 - pad), min(z.shape[0], i1 + pad)
    seg = z[a:b] - z[i0:i1].mean()
    if i0 > a:
        seg[: i0 - a] *= taper_ramp(i0 - a, centred=True)
    if b > i1:
        seg[i1 - a:] *= taper_ramp(b - i1, centred=True)[::-1]
    out = undo_acquisition(seg, sample_rate_hz, response)[i0 - a: i1 - a]
    return out - out.mean()


def orbit_lines(z: ArrayLike, sample_rate_hz: float, *, f_min_hz: float, f_max_hz: float,
                gain: Gain | None = None, max_lines: int = 8) -> OrbitLines:
    """The strongest lines of the complex orbit ``z`` in ``f_min_hz <= |f| <= f_max_hz``.

    Amplitudes are divided by ``gain(|f|)`` (the acquisition's magnitude response) and each
    gets the floor of the residual spectrum within +-20 bins of it (outside +-3) as its
    standard uncertainty.
    """
    from rubexp.signal.integrate_lines import _design, _matvec, fit_lines
    from rubexp.signal.spectrum import full_spectrum

    zz = np.asarray(z, dtype=np.complex128)
    zz = zz - zz.mean()
    fs = float(sample_rate_hz)
    n = zz.shape[0]
    f_max = min(float(f_max_hz), 0.5 * fs)
    freqs, amps = fit_lines(zz, fs, f_min_hz=f_min_hz, f_max_hz=f_max, max_lines=max_lines)
    t = np.arange(n) / fs
    resid = zz - _matvec(_design(t, freqs), amps) if freqs.size else zz
    g = np.ones(freqs.size) if gain is None else np.asarray(gain(np.abs(freqs)), dtype=float)
    g = np.where(g > 1e-3, g, 1e-3)  # far beyond the corner: the correction is not trusted
    sigma = np.zeros(freqs.size)
    if freqs.size:
        spec = full_spectrum(resid, fs)
        df = spec.bin_hz
        for k, f in enumerate(freqs):
            d = np.abs(spec.freq_hz - f)
            near = (d > _GUARD_BINS * df) & (d <= _FLOOR_BINS * df)
            sigma[k] = float(np.median(spec.amplitude[near])) if near.any() else 0.0
    order = np.argsort(-np.abs(amps / g)) if freqs.size else np.zeros(0, dtype=int)
    return OrbitLines(np.asarray(freqs)[order], (amps / g)[order], (sigma / g)[order],
                      g[order], n / fs, resid)


@dataclass(frozen=True)
class SlipEstimate:
    """The slip ratio at the contact and its standard uncertainty.

    ``slip = 1 - |whirl| r / (a Omega)``: 0 for rolling, > 0 while slipping (< 0 is not
    physical: a measurement error, within ``sigma`` for a rolling rotor).
    """

    slip: float
    sigma: float
    whirl_hz: float
    radius_m: float
    rolling_whirl_hz: float  # -a Omega / r: the rolling whirl at the measured radius

    @property
    def z(self) -> float:
        """``slip / sigma``."""
        return self.slip / self.sigma if self.sigma > 0 else math.copysign(math.inf, self.slip)


def slip_estimate(whirl_hz: float, sigma_whirl_hz: float, radius_m: float,
                  sigma_radius_m: float, speed_hz: float, contact_radius_m: float, *,
                  contact_radius_tolerance: float, corner_term: float = 0.0,
                  sigma_speed_hz: float = 0.0) -> SlipEstimate:
    """Slip ratio of a backward whirl at the measured relative radius (see the module)."""
    if speed_hz <= 0 or radius_m <= 0:
        return SlipEstimate(math.nan, math.nan, whirl_hz, radius_m, math.nan)
    rel = math.sqrt((sigma_whirl_hz / whirl_hz) ** 2 + (sigma_radius_m / radius_m) ** 2
                    + (sigma_speed_hz / speed_hz) ** 2 + contact_radius_tolerance ** 2
                    + corner_term ** 2) if whirl_hz != 0 else math.inf
    ratio = abs(whirl_hz) * radius_m / (contact_radius_m * speed_hz)
    return SlipEstimate(1.0 - ratio, ratio * rel, whirl_hz, radius_m,
                        -contact_radius_m * speed_hz / radius_m)


@dataclass(frozen=True)
class AngularRate:
    """Mean angular rate of an orbit that stays away from its centre (full contact)."""

    whirl_hz: float
    sigma_hz: float
    radius_m: float
    sigma_radius_m: float


def angular_rate(z: ArrayLike, sample_rate_hz: float, bandwidth_hz: float) -> AngularRate:
    """Mean whirl rate and radius of an orbit in full contact, from its unwrapped angle.

    The angle ``theta(t)`` of ``z`` is fitted by a quadratic (a linear chirp of the whirl, as
    in a run-up, is then the curvature), and the mean rate is its slope at the window's
    centre: exactly the mean angular rate whatever the whirl's variation, which is what the
    rolling condition averages. Its uncertainty is the residual angle's scatter over the
    independent samples the bandwidth allows (``2 bandwidth T``); the radius is the median
    of ``|z|`` with the scatter of ``|z|`` over the same count.
    """
    zz = np.asarray(z, dtype=np.complex128)
    n = zz.shape[0]
    fs = float(sample_rate_hz)
    if n < 8:
        return AngularRate(math.nan, math.inf, math.nan, math.inf)
    t = (np.arange(n) - 0.5 * (n - 1)) / fs
    theta = np.unwrap(np.angle(zz))
    coef = np.polyfit(t, theta, 2)
    resid = theta - np.polyval(coef, t)
    duration = n / fs
    n_eff = max(2.0, min(float(n), 2.0 * bandwidth_hz * duration))
    sig_slope = float(np.std(resid)) * math.sqrt(12.0 / n_eff) / duration
    rho = np.abs(zz)
    return AngularRate(float(coef[1]) / (2 * math.pi), sig_slope / (2 * math.pi),
                       float(np.median(rho)), float(np.std(rho)) / math.sqrt(n_eff))


def block_rates(z: ArrayLike, sample_rate_hz: float, block: int) -> NDArray[np.float64]:
    """Angular rate (Hz) of the orbit ``z`` in consecutive blocks of ``block`` samples: the
    slope of its unwrapped angle fitted over each block (a partial rub's contact point turns
    at the whirl while at the bore and does something else between impacts)."""
    zz = np.asarray(z, dtype=np.complex128)
    block = max(int(block), 8)
    m = zz.shape[0] // block
    if m < 1:
        return np.zeros(0)
    theta = np.unwrap(np.angle(zz[:m * block])).reshape(m, block)
    t = (np.arange(block) - 0.5 * (block - 1)) / float(sample_rate_hz)
    slope = (theta - theta.mean(axis=1, keepdims=True)) @ t / float(t @ t)
    return np.asarray(slope / (2 * math.pi), dtype=float)


def corner_tolerance_term(freq_hz: float, lowpass_hz: float, order: int) -> float:
    """Relative error of a gain correction at ``freq_hz`` from the corner's tolerance."""
    x2n = (abs(freq_hz) / lowpass_hz) ** (2 * order)
    return order * x2n / (1.0 + x2n) * LOWPASS_CORNER_TOLERANCE

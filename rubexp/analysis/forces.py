"""Contact forces measured from the stator model, and the friction they show (pure functions).

The stator is a known single-degree-of-freedom system (``rig.toml``: mass, natural frequency,
loss factor), so the force the rotor puts on it is its equation of motion (paper Eq. 1-2)::

    F = M_s a + C_s v + K_s z          i.e.  F(w) = D_s(w) Z(w),  D_s = K_s - M_s w^2 + i C_s w

with the coefficients of :func:`rubexp.theory.stiffness.stiffness_polynomials`, the one
definition the theory uses too (:func:`stator_force` for a line equals
``theory.dynamic_stiffness(rig, f).stator * z``).

Why the measured acceleration and not ``-w^2`` times the integrated displacement: the
double integration (lines fitted and integrated exactly, the residual in the frequency domain
with a cosine high-pass) is exact for the steady lines in the middle of a record, so both
give the same force there; but its residual path settles over ``3 / highpass`` seconds at
each end and it removes content below ``highpass / 2`` and above ``1.25 lowpass_hz``. The
inertial term ``M_s a`` dominates above the stator's natural frequency, where the whirls of
full rub lie, and impacts put broadband content in it: taken from the accelerometer it
carries no integration error at all, and the integration's error enters only through
``K_s z + C_s v``, whose weight falls as ``1 / w^2`` against it.

Then the acquisition's low-pass (the analog filter of ``rig.toml`` and, when ingestion added
it, the matching zero-phase digital one) is undone on the force and on the relative orbit
(:func:`lowpass_correction`): it attenuates a 61 Hz whirl by 3 % (case 1 at 20 Hz), which would
bias ``N`` and the slip velocity by as much.

In the contact frame (``n`` along the relative position ``z_r - z_s``, from the stator centre
towards the rotor's, as in :class:`rubexp.record.Truth`)::

    N + i T = F conj(n),   V_slip = Im(z_rel' conj(n)) + a Omega

``V_slip`` is the sliding speed of the rotor surface over the stator at the contact
(``a Omega + C w`` of the paper for a circular whirl): 0 while rolling, positive while
slipping backward, and there ``T = mu N`` with the kinetic coefficient ``mu``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rubexp._validate import RubexpError, check_number
from rubexp.rig import Rig

__all__ = [
    "ContactForces", "contact_normal", "derivative", "stator_coefficients", "stator_force",
    "lowpass_correction", "undo_lowpass", "contact_forces", "slip_velocity",
    "window_force_columns", "FORCE_COLUMNS", "SLIP_SIGMAS", "MIN_INDEPENDENT",
    "quasi_static_stator",
]

#: Columns :func:`window_force_columns` returns (contract columns first).
FORCE_COLUMNS: tuple[str, ...] = (
    "normal_force_n", "friction_ratio", "friction_ratio_std", "tangential_force_n",
    "normal_force_p5_n",
    "normal_force_p95_n", "slip_ratio", "kinetic_friction_ratio", "slip_fraction",
    "contact_samples", "slip_samples", "slip_velocity_noise_m_s", "full_contact",
    "kinetic_friction_ratio_std",
)
#: A sample slides when its slip speed exceeds this many standard deviations of the slip
#: speed's noise (a normal noise exceeds 4 sigma on 6e-5 of the samples: a few of a window).
SLIP_SIGMAS = 4.0


def derivative(x: ArrayLike, sample_rate_hz: float) -> NDArray:
    """Time derivative by the 4th-order central difference (relative error ``(w dt)^4 / 30``
    on a line: 2e-7 for 61 Hz at 4.8 kHz, where the 2nd-order one is off by 1e-3), the two
    samples at each end by :func:`numpy.gradient`."""
    z = np.asarray(x)
    out = np.gradient(z, 1.0 / sample_rate_hz)
    if z.shape[0] >= 5:
        out[2:-2] = (z[:-4] - 8 * z[1:-3] + 8 * z[3:-1] - z[4:]) * (sample_rate_hz / 12.0)
    return np.asarray(out)


def stator_coefficients(rig: Rig) -> tuple[float, float, float]:
    """``(M_s, C_s, K_s)`` of the stator, read from the theory's dynamic stiffness polynomial
    ``D_s(w) = K_s + i C_s w - M_s w^2`` (one definition for theory and analysis)."""
    from rubexp.theory.stiffness import stiffness_polynomials

    _, ds, _ = stiffness_polynomials(rig)
    return float(-ds[2].real), float(ds[1].imag), float(ds[0].real)


def stator_force(acc_m_s2: ArrayLike, disp_m: ArrayLike, sample_rate_hz: float,
                 rig: Rig) -> NDArray[np.complex128]:
    """Force on the stator (N, complex, the frame of the inputs): ``M_s a + C_s v + K_s z``.

    Parameters
    ----------
    acc_m_s2 : array_like
        Measured stator acceleration (complex ``x + i y``), m/s^2. Its offset gives a
        constant force, which callers remove with the window's mean: a steady force on the
        stator is a static deflection that no accelerometer sees.
    disp_m : array_like
        The stator displacement integrated from it (same samples), m.
    sample_rate_hz : float
    rig : Rig

    Returns
    -------
    complex ndarray
        ``F``; ``v`` is the :func:`derivative` of ``disp_m``.
    """
    fs = check_number(sample_rate_hz, "sample_rate_hz", positive=True)
    a = np.asarray(acc_m_s2, dtype=np.complex128)
    z = np.asarray(disp_m, dtype=np.complex128)
    if a.shape != z.shape or a.ndim != 1 or a.size < 3:
        raise RubexpError(f"shapes {a.shape} and {z.shape}", field="acc_m_s2/disp_m",
                          expected="1-D arrays of the same length (>= 3 samples)")
    m, c, k = stator_coefficients(rig)
    v = derivative(z, fs)
    return np.asarray(m * a + c * v + k * z)


def lowpass_correction(freq_hz: ArrayLike, lowpass_hz: float, order: int, *,
                       digital_sos: NDArray | None = None, sample_rate_hz: float | None = None,
                       max_gain: float = 2.0) -> NDArray[np.complex128]:
    """The gain that undoes the acquisition's low-pass at ``freq_hz`` (signed Hz).

    The chain is the analog Butterworth (``lowpass_hz``, ``order``: magnitude and phase) and,
    when ``digital_sos`` is given, the zero-phase digital filter that ingestion ran with
    ``sosfiltfilt`` (magnitude ``|H_d|^2``, no phase). The phase is undone everywhere, the
    magnitude up to ``max_gain`` (6 dB by default, reached just below ``lowpass_hz``): above
    it lies little but noise, which must not be amplified further.
    """
    from rubexp.signal.filters import analog_lowpass_response

    f = np.asarray(freq_hz, dtype=float)
    h = analog_lowpass_response(f, lowpass_hz, order)
    if digital_sos is not None:
        from scipy.signal import sosfreqz

        if sample_rate_hz is None:
            raise RubexpError("a digital filter needs its sample rate", field="sample_rate_hz")
        _, hd = sosfreqz(digital_sos, worN=np.abs(f), fs=sample_rate_hz)
        h = h * np.abs(hd) ** 2
    mag = np.abs(h)
    with np.errstate(divide="ignore"):
        gain = np.minimum(1.0 / np.where(mag > 0, mag, np.inf), max_gain)
    gain = np.where(mag > 0, gain, max_gain)
    return np.asarray(gain * np.exp(-1j * np.angle(h)), dtype=np.complex128)


def undo_lowpass(x: ArrayLike, sample_rate_hz: float, lowpass_hz: float, order: int, *,
                 digital_sos: NDArray | None = None, max_gain: float = 2.0
                 ) -> NDArray[np.complex128]:
    """``x`` (complex, whole record) with the acquisition's low-pass undone
    (:func:`lowpass_correction`), by FFT over an evenly reflected extension (no wrap-around
    jump at the ends)."""
    z = np.asarray(x, dtype=np.complex128)
    n = z.shape[0]
    pad = min(n - 1, max(16, n // 8))
    ext = np.concatenate([z[1:pad + 1][::-1], z, z[-pad - 1:-1][::-1]])
    from scipy import fft as _fft

    m = _fft.next_fast_len(ext.shape[0])
    sos = None if digital_sos is None else np.asarray(digital_sos, dtype=float).tobytes()
    g = _fft_grid_correction(m, float(sample_rate_hz), float(lowpass_hz), int(order), sos,
                             float(max_gain))
    out = _fft.ifft(_fft.fft(ext, m) * g)[pad:pad + n]
    return np.asarray(out)


@functools.lru_cache(maxsize=8)  # a 60 s segment's grid at 4.8 kHz is 4.6 MB
def _fft_grid_correction(m: int, sample_rate_hz: float, lowpass_hz: float, order: int,
                         sos_bytes: bytes | None, max_gain: float
                         ) -> NDArray[np.complex128]:
    """:func:`lowpass_correction` over an ``m``-point FFT's grid (read-only; records of one
    length share it, and the responses cost more than the FFTs; the digital filter's
    second-order sections as bytes, to be hashable)."""
    sos = None if sos_bytes is None else np.frombuffer(sos_bytes, dtype=float).reshape(-1, 6)
    g = lowpass_correction(np.fft.fftfreq(m, 1.0 / sample_rate_hz), lowpass_hz, order,
                           digital_sos=sos, sample_rate_hz=sample_rate_hz, max_gain=max_gain)
    g.setflags(write=False)
    return g


@dataclass(frozen=True, eq=False)
class ContactForces:
    """Per sample of a window: the contact-frame force and the contact's kinematics.

    Attributes
    ----------
    normal_force_n, tangential_force_n : ndarray
        ``N`` and ``T`` (``F conj(n)``); ``T > 0`` drags the stator along the spin.
    slip_velocity_m_s : ndarray
        Sliding speed of the rotor surface over the stator (> 0: the rotor's surface runs
        ahead, as in backward slipping and forward whirl).
    radius_m, radial_velocity_m_s : ndarray
        ``|z_rel|`` and its rate: in contact the stator holds the radius at ``C`` (plus a
        penetration ``N / k_c`` of micrometres), so over the contact samples their scatter
        is the relative orbit's measurement error.
    in_contact : bool ndarray
        The contact mask the window's statistics use.
    sample_rate_hz : float
    band_hz : float
        Bandwidth of the signals (the acquisition's low-pass): ``fs / (2 band)`` samples make
        one independent value.
    """

    normal_force_n: NDArray[np.float64]
    tangential_force_n: NDArray[np.float64]
    slip_velocity_m_s: NDArray[np.float64]
    radius_m: NDArray[np.float64]
    radial_velocity_m_s: NDArray[np.float64]
    in_contact: NDArray[np.bool_]
    sample_rate_hz: float
    band_hz: float


def contact_normal(z_rel_m: ArrayLike) -> NDArray[np.complex128]:
    """The contact's unit normal per sample, ``n = z_rel / |z_rel|`` (0 where ``z_rel`` is)."""
    z = np.asarray(z_rel_m, dtype=np.complex128)
    r = np.abs(z)
    return np.asarray(z / np.where(r > 0, r, 1.0), dtype=np.complex128)


def slip_velocity(z_rel_m: ArrayLike, speed_hz: ArrayLike, sample_rate_hz: float,
                  contact_radius_m: float) -> NDArray[np.float64]:
    """Sliding speed at the contact, ``Im(z_rel' conj(n)) + a Omega`` (m/s, per sample).

    ``z_rel`` is the relative orbit (spin frame, centred on the stator), ``Omega`` the shaft
    speed per sample: the rotor surface at the contact moves at ``z_r' + i a Omega n``, the
    stator's at ``z_s'``, and the tangential part of the difference is ``r alpha' + a Omega``
    (``a Omega + C w`` of the paper for a circular whirl ``w``).
    """
    z = np.asarray(z_rel_m, dtype=np.complex128)
    n = contact_normal(z)
    dz = derivative(z, sample_rate_hz)
    omega = 2 * math.pi * np.asarray(speed_hz, dtype=float)
    return np.asarray(np.imag(dz * np.conj(n)) + contact_radius_m * omega, dtype=float)


def contact_forces(force_n: ArrayLike, z_rel_m: ArrayLike, speed_hz: ArrayLike,
                   sample_rate_hz: float, contact_radius_m: float, in_contact: ArrayLike,
                   band_hz: float) -> ContactForces:
    """``N``, ``T`` and the contact kinematics of a window (inputs over the same samples).

    Parameters
    ----------
    force_n : array_like
        Force on the stator (complex, spin frame), e.g. from :func:`stator_force`.
    z_rel_m : array_like
        Relative orbit ``z_r - z_s`` (complex, spin frame, centred), m.
    speed_hz : array_like or float
        Shaft speed per sample.
    sample_rate_hz, contact_radius_m : float
    in_contact : array_like of bool
        Which samples are in contact.
    band_hz : float
        The signals' bandwidth (the acquisition's low-pass, Hz).
    """
    fs = check_number(sample_rate_hz, "sample_rate_hz", positive=True)
    f = np.asarray(force_n, dtype=np.complex128)
    z = np.asarray(z_rel_m, dtype=np.complex128)
    mask = np.asarray(in_contact, dtype=bool)
    if not (f.shape == z.shape == mask.shape) or f.ndim != 1 or f.size < 3:
        raise RubexpError(f"shapes {f.shape}, {z.shape}, {mask.shape}",
                          field="force_n/z_rel_m/in_contact",
                          expected="1-D arrays over the same samples (>= 3)")
    r = np.abs(z)
    fn = f * np.conj(contact_normal(z))
    v = slip_velocity(z, speed_hz, fs, contact_radius_m)
    return ContactForces(fn.real.copy(), fn.imag.copy(), v, r, derivative(r, fs), mask,
                         fs, check_number(band_hz, "band_hz", positive=True))


def window_force_columns(cf: ContactForces, speed_hz: float, rig: Rig, *,
                         full_contact: bool | None = None) -> dict[str, Any]:
    """The force columns of one window (:data:`FORCE_COLUMNS`).

    * ``normal_force_n``: mean ``N`` over the samples in contact (0 without contact);
    * ``friction_ratio``: ``|mean T| / mean N`` over them (NaN without contact). The mean of
      ``T`` and not of ``|T|``: the low-frequency noise that integration leaves in the
      stiffness term turns into ``T`` noise of a few tenths of a newton (case 1 at 4.5 Hz:
      0.27 N rms against ``N`` = 1.35 N), which ``|T|`` would rectify into a bias of 0.09,
      while its mean over a window vanishes. With eccentricity ``N`` and ``T`` beat about
      their means (``normal_force_p5_n``, ``normal_force_p95_n``: the 5th and 95th
      percentiles of ``N``), and the means are what Eq. 4-7 predicts;
    * ``slip_ratio``: mean slip speed over ``a Omega`` (0 rolling, ``1 - w / w_roll`` for a
      steady slipping whirl ``w``, ``1 + C / a`` in forward synchronous whirl);
    * ``kinetic_friction_ratio``: ``sum V T / sum |V| N`` over the sliding samples (the
      friction's power over the power of Coulomb friction at unit coefficient): while the
      contact slides ``T = mu N sign(V)`` gives exactly the kinetic ``mu``, and the stick
      phases (eccentricity's beat holds a slipping window still for part of each cycle,
      case 1: 25-80 % of the samples) are left out. A sample slides when ``N > 0`` and
      ``|V|`` exceeds :data:`SLIP_SIGMAS` times ``slip_velocity_noise_m_s``, the rms of the
      radial velocity over the contact samples (measurement error only, and an upper bound
      of the slip speed's own error: 2-3 times it on case 1's rolling windows). Only in
      ``full_contact`` windows (the contact judged full - ``full_contact``, when the caller
      gives the regime's judgement, else every sample in contact - and ``N > 0`` on every
      contact sample): impacts
      are shorter than the acquisition's band resolves, so an intermittent contact's forces
      come out smeared over the flights between them (``N < 0`` shows there) and its
      friction is not identified (+28 % on a box rig's partial rub). NaN as well when fewer
      than :data:`MIN_INDEPENDENT` independent samples slide;
    * ``friction_ratio_std``: the error a misplaced relative orbit gives the ratios, from the
      scatter ``s`` of the contact radius (all of it taken as error: an upper bound):
      ``s / C`` (the contact normal turned by ``s / C``) ``+ K_s s / N`` (the stator force
      off by its stiffness times the displacement error, the integration's error being at
      low frequency). 0.01-0.04 on case 1's sliding windows, 0.17 where the integration's
      high-pass took out a genuine sub-synchronous stator motion (a box rig);
    * ``kinetic_friction_ratio_std``: the kinetic ratio's standard uncertainty, three parts
      added in quadrature: ``friction_ratio_std``; the ratio's own sampling error (the
      kinetic ratio is the mean of the sliding samples' ``sign(V) T / N`` weighted by
      ``|V| N``, with one independent value per ``fs / (2 band)`` samples); and the bound of
      a wrong slip direction, ``2 sum(w |r|) / sum(w)`` over the samples whose ``T`` is
      against the slip measured (``r < 0``): were all of them measured with the wrong
      direction, the ratio would be that much higher. Where the slip is resolved the last two
      are nearly 0 (0.001 on fresh rigs' slipping windows, against 0.02-0.03 of
      ``friction_ratio_std``). Where the slip reverses with the beat and its speed is barely
      resolved, part of the samples kept take the wrong direction and the ratio comes out low
      (a fresh rig: 0.131 against 0.183 with 21 % of the samples against the slip, a bound of
      0.043; another: 0.062 against 0.080 at 18 %, a bound of 0.008), so such a window weighs
      less in the run's coefficient and widens its interval;
    * ``full_contact``, ``tangential_force_n`` (mean, signed), ``contact_samples``,
      ``slip_fraction`` (of the contact samples), ``slip_samples``.
    """
    m = cf.in_contact
    k = int(np.count_nonzero(m))
    out: dict[str, Any] = {c: math.nan for c in FORCE_COLUMNS}
    out.update(contact_samples=k, slip_samples=0, full_contact=False)
    if k == 0:
        out.update(normal_force_n=0.0, tangential_force_n=0.0)
        return out
    n_all, t_all, v_all = cf.normal_force_n, cf.tangential_force_n, cf.slip_velocity_m_s
    n, t = n_all[m], t_all[m]
    n_mean, t_mean = float(np.mean(n)), float(np.mean(t))
    a_omega = rig.contact_radius_m * 2 * math.pi * speed_hz
    scatter = float(np.std(cf.radius_m[m]))
    ratio_std = scatter / rig.clearance_m + (rig.stator_stiffness_n_m * scatter / n_mean
                                             if n_mean > 0 else math.inf)
    sigma = float(np.sqrt(np.mean(cf.radial_velocity_m_s[m] ** 2)))
    in_full = (k == m.size) if full_contact is None else bool(full_contact)
    full = bool(in_full and np.min(n) > 0)
    slide = m & (n_all > 0) & (np.abs(v_all) > SLIP_SIGMAS * sigma)
    s = int(np.count_nonzero(slide))
    per_value = cf.sample_rate_hz / (2 * cf.band_hz)  # samples per independent value
    need = MIN_INDEPENDENT * per_value
    kinetic = kinetic_std = math.nan
    if full and s >= need:
        vs, ns, ts = v_all[slide], n_all[slide], t_all[slide]
        w = np.abs(vs) * ns
        den = float(np.sum(w))
        if den > 0:
            kinetic = float(np.sum(vs * ts)) / den
            per_sample = np.sign(vs) * ts / ns  # N > 0 on every sliding sample
            se = math.sqrt(float(np.sum((w * (per_sample - kinetic)) ** 2)) * per_value) / den
            against = per_sample < 0  # T against the slip measured: direction unresolved
            sign_bound = 2 * float(np.sum(w[against] * -per_sample[against])) / den
            kinetic_std = math.sqrt(ratio_std ** 2 + se ** 2 + sign_bound ** 2)
    out.update(
        normal_force_n=n_mean,
        friction_ratio=abs(t_mean) / n_mean if n_mean > 0 else math.nan,
        tangential_force_n=t_mean,
        normal_force_p5_n=float(np.percentile(n, 5)),
        normal_force_p95_n=float(np.percentile(n, 95)),
        slip_ratio=float(np.mean(v_all[m])) / a_omega if a_omega > 0 else math.nan,
        slip_fraction=s / k, kinetic_friction_ratio=kinetic, slip_samples=s,
        slip_velocity_noise_m_s=sigma, full_contact=full, friction_ratio_std=ratio_std,
        kinetic_friction_ratio_std=kinetic_std)
    return out


#: Fewest independent samples (of the signals' bandwidth) a kinetic ratio is computed from.
MIN_INDEPENDENT = 10


def quasi_static_stator(z_rotor_m: ArrayLike, sample_rate_hz: float, rig: Rig,
                        highpass_hz: float) -> NDArray[np.complex128]:
    """The stator's motion below the integration high-pass, from the rotor's force balance.

    Below ``highpass_hz`` the accelerometers measure nothing (the double integration removes
    it), yet a partial rub's contact force varies slowly (its impacts drift round the bore)
    and a soft stator follows it: on a fresh rig that motion reached 0.13 C, spread the
    measured relative radius to 1.2 C and passed for noise. Where nothing else acts on the
    rotor at those frequencies, the contact force balances the rotor's dynamic stiffness
    (``F = -D_r z_r`` on the stator) and moves the stator by ``z_s = F / D_s``:
    ``z_s = -(D_r / D_s) z_r``. The estimate is used where the integration's band gain
    (:func:`rubexp.signal.integrate.integration_gain` at ``highpass_hz``) leaves the stator
    out, and only in the stator's stiffness-controlled band (up to half its natural
    frequency, a half-cosine to zero at ``f_s / sqrt 2``): there ``|D_s| >= K_s / 2``, so a
    few % error in the rig's stator frequency changes the estimate by a few % (near the
    stator's resonance it would be amplified by one over its loss factor).

    Parameters
    ----------
    z_rotor_m : array_like
        The rotor orbit (complex, spin frame), m.
    sample_rate_hz : float
    rig : Rig
    highpass_hz : float
        The stator integration's high-pass (its lines' path).

    Returns
    -------
    complex ndarray
        The stator's quasi-static motion (same samples, zero-mean before its fades), m;
        zero where the record is shorter than the two fades.
    """
    from scipy import fft as _fft

    from rubexp.signal.integrate import integration_gain, reflect_tapered, taper_ramp
    from rubexp.theory.stiffness import dynamic_stiffness

    fs = check_number(sample_rate_hz, "sample_rate_hz", positive=True)
    z = np.asarray(z_rotor_m, dtype=np.complex128)
    n = z.shape[0]
    if n < 4:
        return np.zeros(n, dtype=np.complex128)
    f_s = rig.stator_natural_frequency_hz
    # extended at both ends by reflections tapered to zero (as the integration is): the
    # FFT's period has no jump; the ends settle over 3 periods of the band's lower edge
    # (the high-pass, or half the stator's natural frequency when that is lower)
    npad = int(min(n - 1, math.ceil(2.0 * fs / min(highpass_hz, 0.5 * f_s))))
    ext = reflect_tapered(z - z.mean(), npad)
    m = _fft.next_fast_len(ext.shape[0])  # zeros after the tapered end: still no jump
    f = _fft.fftfreq(m, 1.0 / fs)
    af = np.abs(f)
    lo, hi = 0.5 * f_s, f_s / math.sqrt(2.0)
    stiff = np.where(af <= lo, 1.0, np.where(af >= hi, 0.0,
                                             0.5 * (1 + np.cos(np.pi * (af - lo) / (hi - lo)))))
    weight = (1.0 - integration_gain(af, highpass_hz, None)) * stiff
    weight[0] = 0.0
    d = dynamic_stiffness(rig, f)
    # only where weighted: D_s is 0 at an undamped stator's resonance, outside the band
    h = np.zeros(m, dtype=np.complex128)
    band = weight > 0
    h[band] = -(d.rotor[band] / d.stator[band]) * weight[band]
    zs = _fft.ifft(h * _fft.fft(ext, m))[npad:npad + n]
    # faded in and out over the ends' settling (3 periods of the band's lower edge): where
    # the estimate has not settled it is left out, smoothly (a step would ring through the
    # low-pass's inverse), so no stretch needs trimming for it
    settle = int(math.ceil(1.5 * npad))
    if 2 * settle >= n:
        return np.zeros(n, dtype=np.complex128)
    fade = np.ones(n)
    up = taper_ramp(settle)
    fade[:settle], fade[n - settle:] = up, up[::-1]
    zs = zs - zs.mean()
    return np.asarray(zs * fade, dtype=np.complex128)

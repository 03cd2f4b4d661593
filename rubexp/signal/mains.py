"""Mains hum on the stator's accelerometers: found, told from motion, and removed.

A lab's cables pick up the mains (50 or 60 Hz, within the grid's +-1 %, and its low
harmonics) as a steady line of constant volts on every channel. On an accelerometer of low
sensitivity (a shock accelerometer of 1 mV/g picking up 3 mV of hum reads 3 g), integrated
twice, that line is a stator "motion" of a sizeable share of the clearance that the stator
never makes; the relative orbit then beats at the whirl plus and minus the mains, and no
contact judgement survives it.

A stator line at the mains is told from motion by the physics of the rig: the stator is
moved only through the contact, whose force acts on both bodies alike, so at any frequency
but the shaft's (where the unbalance drives the rotor) the rotor's and the stator's lines
carry the same force, in opposite directions: ``Z_r(f) X_r(f) = -Z_s(f) X_s(f)`` in each
sense, with ``Z = m (w_n^2 (1 + i eta) - w^2)`` each body's impedance from rig.toml. Two
tests, each with the impedances taken where, within the natural frequencies'
:data:`IMPEDANCE_TOLERANCE`, they favour motion (so that a line near either resonance is
kept):

* the magnitudes: the force the stator's line needs must not exceed the rotor's by more than
  ``1 / SHARED_FRACTION``;
* the balance: the two forces must cancel to within ``SHARED_FRACTION`` of the stator's,
  ``min |Z_r X_r + Z_s X_s| <= SHARED_FRACTION |Z_s X_s|`` (both senses summed), where the
  rotor's line stands :data:`LINE_FACTOR` above its own noise (below, its phase is noise)
  and carries no more than ``1 / SHARED_FRACTION`` of the force (more, and something else
  drives the rotor there too).
  The cables put hum on the proximeters too, at phases of their own: the rotor then shows a
  line at the mains whose size may pass the first test, but whose phase has nothing to do
  with the stator's.

A line within two bins of the shaft speed (over the record's range of speeds, which the
drive's fluctuation widens) is the rotor's own 1X, which the unbalance drives, and stays.
A line that fails either test is hum: its sinusoid (steady over the whole record, as a hum
is) is removed from the acceleration. A line that passes both is motion, or cannot be told from it
(a whirl or a shaft multiple at the mains, a contact force's harmonic on a stator near its
resonance), and stays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from rubexp.rig import Rig

__all__ = ["MAINS_HZ", "MAINS_TOLERANCE", "HumLine", "MainsHum", "remove_mains_hum",
           "HARMONICS", "SHARED_FRACTION", "LINE_FACTOR", "IMPEDANCE_TOLERANCE",
           "impedance_n_m", "imbalance", "hum_columns"]

#: The mains frequencies, and how far the grid's frequency strays from them (EN 50160: +-1 %).
MAINS_HZ = (50.0, 60.0)
MAINS_TOLERANCE = 0.01
#: The harmonics of the mains looked at (the fundamental and its 2nd and 3rd).
HARMONICS = (1, 2, 3)
#: A stator line is motion when the rotor's line carries at least this share of its force:
#: a line the contact drives carries all of it (ratio 1 at the impedances' ends that favour
#: motion, or more), and the factor 2 leaves room for the masses' and the supports' errors
#: (anisotropic supports split the rotor's natural frequency by a few %).
SHARED_FRACTION = 0.5
#: The relative tolerance of the natural frequencies in the impedances.
IMPEDANCE_TOLERANCE = 0.1
#: A line stands this many times above the local median of the windowed spectrum's amplitude:
#: for noise alone (Rayleigh amplitudes) that happens with probability ``2^-(25)`` per bin.
LINE_FACTOR = 5.0


@dataclass(frozen=True)
class HumLine:
    """One line at a mains frequency on the accelerometers.

    Attributes
    ----------
    frequency_hz : float
        Where it was found (refined within the grid's tolerance).
    stator_m : float
        The displacement it would be as stator motion (both senses, m).
    rotor_m : float
        The rotor orbit's line at the same frequency (both senses, m).
    force_ratio : float
        The force the rotor's line carries over the force the stator's line needs.
    imbalance : float
        What is left of the two forces' sum, over the stator's (0 for a line the contact
        drives; the smallest over the impedances' tolerance; 0 where the rotor's line is
        within its noise).
    removed : bool
        Whether it was taken as hum and removed.
    why : str
    """

    frequency_hz: float
    stator_m: float
    rotor_m: float
    force_ratio: float
    imbalance: float
    removed: bool
    why: str


@dataclass(frozen=True)
class MainsHum:
    """The lines found (:class:`HumLine`) and the acceleration without the hum."""

    acc: NDArray[np.complex128]
    lines: tuple[HumLine, ...]

    @property
    def removed(self) -> tuple[HumLine, ...]:
        return tuple(line for line in self.lines if line.removed)


#: Zero-padding of the search's spectrum (a quarter bin per step before interpolation).
PAD = 4


def _impedances(mass_kg: float, natural_frequency_hz: float, loss_factor: float, f_hz: float,
                tolerance: float) -> NDArray[np.complex128]:
    """``Z(f) = m (w_n^2 (1 + i eta) - w^2)`` (N/m) of a body over 41 natural frequencies
    spanning its ``tolerance`` (the one natural frequency when it is 0)."""
    fn = natural_frequency_hz * (np.linspace(1 - tolerance, 1 + tolerance, 41) if tolerance
                                 else np.ones(1))
    return np.asarray(mass_kg * ((2 * math.pi * fn) ** 2 * (1 + 1j * loss_factor)
                                 - (2 * math.pi * f_hz) ** 2), dtype=np.complex128)


def impedance_n_m(mass_kg: float, natural_frequency_hz: float, loss_factor: float,
                  f_hz: float, *, towards: str = "", tolerance: float = IMPEDANCE_TOLERANCE
                  ) -> float:
    """``|Z(f)| = m |w_n^2 (1 + i eta) - w^2|`` (N/m) of a body; ``towards="low"`` / ``"high"``:
    the smallest / largest over its natural frequency's ``tolerance``."""
    vals = np.abs(_impedances(mass_kg, natural_frequency_hz, loss_factor, f_hz,
                              tolerance if towards else 0.0))
    return float(vals.min() if towards == "low" else vals.max())


def imbalance(stator_acc: tuple[complex, complex], rotor_m: tuple[complex, complex],
              f_hz: float, rig: Rig, *, tolerance: float = IMPEDANCE_TOLERANCE) -> float:
    """``min sum_s |Z_r X_r,s + Z_s X_s,s| / sum_s |Z_s X_s,s|`` over both senses ``s`` of a
    line at ``f_hz``: the stator's acceleration amplitudes ``stator_acc`` (m/s^2, at ``+f``
    and ``-f``) and the rotor's displacement ones ``rotor_m``, with the complex impedances of
    :func:`impedance_n_m` minimised over both natural frequencies' ``tolerance`` (a line the
    contact drives gives 0)."""
    w = 2 * math.pi * f_hz
    xs = -np.asarray(stator_acc, dtype=complex) / w ** 2
    xr = np.asarray(rotor_m, dtype=complex)
    z_r = _impedances(rig.rotor_mass_kg, rig.rotor_natural_frequency_hz, rig.rotor_loss_factor,
                      f_hz, tolerance)
    z_s = _impedances(rig.stator_mass_kg, rig.stator_natural_frequency_hz,
                      rig.stator_loss_factor, f_hz, tolerance)
    fs_ = z_s[None, :, None] * xs[None, None, :]  # (rotor grid, stator grid, sense)
    fr_ = z_r[:, None, None] * xr[None, None, :]
    den = np.abs(fs_).sum(axis=2)
    num = np.abs(fr_ + fs_).sum(axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(den > 0, num / den, np.inf)
    return float(np.min(ratio))


def _phasor(t: NDArray[np.float64], w: NDArray[np.float64], f_hz: float
            ) -> NDArray[np.complex128]:
    """``exp(-2 pi i f t)``, Hann-windowed: what :func:`_project` takes a line's amplitudes
    with (one per frequency, for the acceleration and the rotor alike)."""
    return np.exp(-2j * np.pi * f_hz * t) * w


def _project(z: NDArray[np.complex128], e: NDArray[np.complex128], w_sum: float
             ) -> tuple[complex, complex]:
    """The Hann-windowed amplitudes of ``z`` at ``+f_hz`` and ``-f_hz`` (``e``: their
    :func:`_phasor`, ``w_sum``: the window's sum; exact for a steady line at that frequency;
    the window's sidelobes keep other lines out)."""
    return complex(z @ e) / w_sum, complex(z @ np.conj(e)) / w_sum


def _bins(freq: NDArray[np.float64], bands_hz: tuple[tuple[float, float], ...]
          ) -> NDArray[np.intp]:
    """Positions (ascending) in ``freq``, a ``numpy.fft.fftfreq`` grid, of every bin that
    can lie in one of ``bands_hz`` (a few bins more at each end): the candidates a band's
    own test then picks from, instead of testing the whole spectrum."""
    n = freq.size
    step = float(freq[1] - freq[0])
    ks = [np.arange(max(math.floor(lo / step) - 2, -(n // 2)),
                    min(math.ceil(hi / step) + 2, (n - 1) // 2) + 1) for lo, hi in bands_hz]
    signed = np.concatenate(ks) if ks else np.zeros(0, dtype=np.intp)
    return np.unique(np.where(signed >= 0, signed, signed + n))


def _ring(freq: NDArray[np.float64], f_hz: float, bin_hz: float) -> NDArray[np.intp]:
    """Positions in ``freq`` (a ``numpy.fft.fftfreq`` grid) of the bins 5 to 30 of the
    record's bins ``bin_hz`` from ``+-f_hz``, the ring whose median is a line's noise."""
    cand = _bins(freq, ((f_hz - 30 * bin_hz, f_hz - 5 * bin_hz),
                        (f_hz + 5 * bin_hz, f_hz + 30 * bin_hz),
                        (-f_hz - 30 * bin_hz, -f_hz - 5 * bin_hz),
                        (-f_hz + 5 * bin_hz, -f_hz + 30 * bin_hz)))
    near = np.abs(np.abs(freq[cand]) - f_hz)
    return cand[(near >= 5 * bin_hz) & (near <= 30 * bin_hz)]


def _peak(both: NDArray[np.float64], freq: NDArray[np.float64], cand: NDArray[np.intp],
          lo: float, hi: float) -> float | None:
    """The frequency of the highest bin of ``both`` (both senses' power, at positions
    ``cand`` and their neighbours) in ``[lo, hi]``, refined by a parabola through its log
    and its neighbours' (None when the band is empty)."""
    idx = cand[(freq[cand] >= lo) & (freq[cand] <= hi)]
    if idx.size == 0:
        return None
    j = int(np.argmax(both[np.searchsorted(cand, idx)]))
    i = int(idx[j])
    if 0 < i < freq.size - 1:
        at = np.searchsorted(cand, i)
        a, b, c = np.log(np.maximum(both[at - 1:at + 2], 1e-300))
        den = a - 2 * b + c
        d = 0.5 * (a - c) / den if den < 0 else 0.0
        return float(freq[i] + d * (freq[1] - freq[0]))
    return float(freq[i])


def remove_mains_hum(acc: NDArray[np.complex128], rotor: NDArray[np.complex128],
                     sample_rate_hz: float, rig: Rig,
                     shaft_hz: tuple[float, float] | None = None) -> MainsHum:
    """The stator acceleration (``x + iy``, m/s^2) without the mains hum (module notes).

    The search spectrum is looked at only in the bins each test needs (a harmonic's band
    and the ring around it, both senses): the same bins, the same numbers, as testing the
    whole zero-padded spectrum.

    Parameters
    ----------
    acc : ndarray of complex
        The stator acceleration, both axes (m/s^2).
    rotor : ndarray of complex
        The rotor orbit over the same samples (m).
    sample_rate_hz : float
        The record's rate.
    rig : Rig
        The bodies' masses, natural frequencies and loss factors, and the acquisition's
        low-pass (harmonics above it are not looked for).
    shaft_hz : (float, float), optional
        The shaft speed's range over the record: a line within two bins of it is the
        shaft's 1X (the unbalance drives the rotor there, so the forces need not
        balance), and stays.
    """
    n = acc.shape[0]
    fs = float(sample_rate_hz)
    bin_hz = fs / n
    t = np.arange(n) / fs
    w = np.hanning(n)
    w_sum = float(w.sum())
    n_pad = PAD * n
    spec = np.fft.fft((acc - acc.mean()) * w, n_pad)
    freq = np.fft.fftfreq(n_pad, 1.0 / fs).astype(float)
    rotor_spec = np.fft.fft((rotor - rotor.mean()) * w)
    rotor_freq = np.fft.fftfreq(n, 1.0 / fs).astype(float)
    found: list[HumLine] = []
    hum = np.zeros(n, dtype=complex)
    for base in MAINS_HZ:
        for k in HARMONICS:
            f0 = k * base
            if f0 > min(rig.lowpass_hz, 0.45 * fs):
                break
            span = max(MAINS_TOLERANCE * f0, bin_hz)
            # (one bin more each side: the parabola's neighbours)
            step = float(freq[1] - freq[0])
            cand = _bins(freq, ((f0 - span - step, f0 + span + step),))
            # both senses of each frequency: a cable's hum is a real line on each axis
            both = np.abs(spec[cand]) ** 2 + np.abs(spec[(-cand) % n_pad]) ** 2
            f = _peak(both, freq, cand, f0 - span, f0 + span)
            if f is None:
                continue
            ring = _ring(freq, f, bin_hz)
            floor = (float(np.median(np.sqrt(np.abs(spec[ring]) ** 2))) / w_sum
                     if ring.size else 0.0)
            e = _phasor(t, w, f)
            p, m = _project(acc, e, w_sum)
            if max(abs(p), abs(m)) < LINE_FACTOR * floor:
                continue  # no line here
            # the unbalance drives the rotor's 1X, so the forces need not balance there: a
            # mains line at the shaft speed cannot be told from it (only the 1X: a hum that
            # a 2X or 3X meets is still hum, as a 50 Hz hum at the 3X of 16.68 Hz was)
            if shaft_hz is not None and \
                    shaft_hz[0] - 2 * bin_hz <= f <= shaft_hz[1] + 2 * bin_hz:
                found.append(HumLine(f, 0.0, 0.0, math.nan, math.nan, False,
                                     "at the shaft speed: the rotor's own 1X, which the "
                                     "unbalance drives"))
                continue
            w2 = (2 * math.pi * f) ** 2
            rp, rm = _project(rotor, e, w_sum)
            # the rotor line's phase means something where it stands above its own noise
            r_floor = float(np.median(np.abs(rotor_spec[_ring(rotor_freq, f, bin_hz)]))
                            ) / w_sum
            stator_m = (abs(p) + abs(m)) / w2
            rotor_m = abs(rp) + abs(rm)
            z_r = impedance_n_m(rig.rotor_mass_kg, rig.rotor_natural_frequency_hz,
                                rig.rotor_loss_factor, f, towards="high")
            z_s = impedance_n_m(rig.stator_mass_kg, rig.stator_natural_frequency_hz,
                                rig.stator_loss_factor, f, towards="low")
            ratio = rotor_m * z_r / (stator_m * z_s) if stator_m * z_s > 0 else math.inf
            # the balance is tested where the rotor's line is no larger than the contact's force
            # would make it (more: something else drives it too) and stands above its noise
            left = (imbalance((p, m), (rp, rm), f, rig)
                    if ratio <= 1.0 / SHARED_FRACTION
                    and max(abs(rp), abs(rm)) >= LINE_FACTOR * r_floor else 0.0)
            if ratio >= SHARED_FRACTION and left <= SHARED_FRACTION:
                found.append(HumLine(f, stator_m, rotor_m, ratio, left, False,
                                     "the rotor carries its force"))
                continue
            e = np.exp(2j * np.pi * f * t)
            hum += p * e + m * np.conj(e)
            found.append(HumLine(f, stator_m, rotor_m, ratio, left, True,
                                 "the rotor does not carry its force: no contact moves the "
                                 "stator so" if ratio < SHARED_FRACTION else
                                 "the rotor's line does not balance the stator's force: the "
                                 "proximeters' hum, not a contact's"))
    return MainsHum(acc - hum if found and any(x.removed for x in found) else acc,
                    tuple(found))


def hum_columns(hum: MainsHum) -> dict[str, float]:
    """The result columns of a record's removed hum: ``mains_hum_removed_hz`` (the strongest
    line removed, NaN for none) and ``mains_hum_removed_mm`` (what it would have been as
    stator motion, 0-peak mm, 0 for none)."""
    if not hum.removed:
        return {"mains_hum_removed_hz": math.nan, "mains_hum_removed_mm": 0.0}
    top = max(hum.removed, key=lambda line: line.stator_m)
    return {"mains_hum_removed_hz": top.frequency_hz, "mains_hum_removed_mm": top.stator_m * 1e3}

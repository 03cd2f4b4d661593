"""Whether a full contact holds: the normal force it needs, never zero (pure functions).

A rotor at the bore all the time presses on the stator with a normal force that never
vanishes; one that leaves the bore for part of the time presses with none while it is away.
When the gaps are smaller than the relative orbit's noise (lift-offs of 0.2-1 % of C twice a
revolution where anisotropic supports modulate the force at 2X; chatter), the radius cannot
tell a partial rub from a full one, but the force can: it drops to zero in every gap, and the
acquisition's band resolves that (the normal force from the stator's equation of motion,
:func:`rubexp.analysis.forces.contact_forces`, follows the simulated truth's, low-passed to the
band, with a correlation of 1.00 on a lab-box rig lifting off 27 % of the time).

Per independent value of the band (``fs / (2 band)`` samples) the normal force's mean ``N_j``
is held against zero, with a standard uncertainty ``sigma`` of two parts in quadrature:

* the accelerometers' noise: the median of the force's spectrum over ``(highpass, band)``,
  where the lines are few, times the band;
* what the stator's integration does not measure: the force's content below the stator's
  high-pass (its quasi-static estimate and the integration's residue there), taken whole as
  error.

The force decides only where its mean stands clear of that uncertainty (``mean N >=
K_SIGMA sigma``: :attr:`ContactHold.resolved`; elsewhere a force at zero much of the time
leaves the full contact no better than a coin toss). The share of the time the rotor is
away is read from the values below zero: while it is away the force is zero and half its
values fall below (an impact's force, shorter than the band, comes out smeared over the
flights, further below), while a force held ``K_SIGMA`` above zero puts 0.1 % of its values
there. So the share away is ``g = 2 f0``, ``f0`` the share of values below zero. The contact
is full when the rotor is at the bore
:data:`~rubexp.analysis.kinematics.FULL_CONTACT_FRACTION` of the time or more; the
probability that it is (:attr:`ContactHold.probability`) is the larger of

* that of ``f0 <= (1 - FULL) / 2`` given ``k`` of the ``m`` values below zero (the beta
  distribution of Jeffreys' prior, ``Beta(k + 1/2, m - k + 1/2)``: 0.84 with none of 200
  below zero, 0.9999 with none of 1600), and
* that no value's force is at zero, ``prod_j Phi(N_j / sigma)`` (a short window's values,
  all standing clear of zero, say more than their count).

A window that lifts off in a part of its length only is the state most of its blocks show,
sure by the share that agrees: where the force is at zero, the blocks with no value below
zero are at the bore.

On the lab box's windows called full contact (seed 42 and the issue-10 box, simulated at a
converged tolerance) the true partial rubs whose force was resolved showed ``f0`` of
0.02-0.12, the true full contacts 0.000.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rubexp.analysis.kinematics import FULL_CONTACT_FRACTION, K_SIGMA

__all__ = ["ContactHold", "contact_hold", "HOLD_COLUMNS"]

#: At most this many blocks of a window are judged apart, each of at least ``BLOCK_VALUES``
#: independent values.
MAX_BLOCKS = 8
BLOCK_VALUES = 100
#: The result columns of :meth:`ContactHold.columns`.
HOLD_COLUMNS = ("hold_mean_force_n", "hold_lowest_force_n", "hold_force_sigma_n",
                "hold_away_share", "hold_probability", "hold_resolved",
                "hold_lowest_magnitude_n")


@dataclass(frozen=True)
class ContactHold:
    """The normal force of a window against zero.

    Attributes
    ----------
    mean_force_n : float
        Mean normal force over the window (N).
    lowest_force_n : float
        The lowest of its values per independent sample of the band (N).
    sigma_n : float
        The standard uncertainty of one such value (N).
    away_share : float
        ``2 f0``: the share of the time the rotor is away from the bore.
    probability : float
        That the rotor is at the bore ``FULL_CONTACT_FRACTION`` of the time or more (where it
        lifts off, the share of the window's blocks that do not); where the force is not
        :attr:`resolved`, what its values would say were it (the verdict then trusts it no
        further than a coin toss).
    lowest_magnitude_n : float
        The lowest magnitude of the whole contact force (normal and friction) per independent
        value (N): the force vanishes while the rotor is away, whatever direction the orbit
        gives for its normal, so a value at the noise shows a gap that no error of the
        contact's direction makes.
    """

    mean_force_n: float
    lowest_force_n: float
    sigma_n: float
    away_share: float
    probability: float
    lowest_magnitude_n: float = math.nan

    @property
    def resolved(self) -> bool:
        """Whether the mean force stands ``K_SIGMA`` uncertainties clear of zero."""
        return bool(self.sigma_n > 0 and self.mean_force_n >= K_SIGMA * self.sigma_n)

    def columns(self) -> dict[str, float | bool]:
        """The :data:`HOLD_COLUMNS` of this window."""
        return dict(zip(HOLD_COLUMNS, (self.mean_force_n, self.lowest_force_n, self.sigma_n,
                                       self.away_share, self.probability, self.resolved,
                                       self.lowest_magnitude_n),
                        strict=True))

    @classmethod
    def unknown(cls) -> ContactHold:
        """No stator measured, or too short a stretch."""
        return cls(math.nan, math.nan, math.nan, math.nan, math.nan)


def contact_hold(force_n: ArrayLike, z_rel_m: ArrayLike, sample_rate_hz: float,
                 band_hz: float, highpass_hz: float) -> ContactHold:
    """The normal force of a window against zero (module notes).

    Parameters
    ----------
    force_n : array_like of complex
        Force on the stator (N, spin frame) over the window's samples, the acquisition's
        low-pass undone.
    z_rel_m : array_like of complex
        Relative orbit over the same samples (m), the low-pass undone likewise.
    sample_rate_hz, band_hz : float
        The record's rate and the acquisition's low-pass.
    highpass_hz : float
        The stator integration's high-pass: below it the force is an estimate.
    """
    f = np.asarray(force_n, dtype=np.complex128)
    z = np.asarray(z_rel_m, dtype=np.complex128)
    fs = float(sample_rate_hz)
    per = max(int(fs / (2.0 * band_hz)), 1)
    m = f.size // per
    if m < 4 or f.shape != z.shape:
        return ContactHold.unknown()
    from scipy.special import betainc, log_ndtr

    from rubexp.analysis.forces import contact_normal

    f = f - f.mean()
    n = np.real(f * np.conj(contact_normal(z - z.mean())))
    # the noise: the median of the force's one-sided spectrum over (highpass, band)
    win = np.hanning(n.size)
    psd = 2.0 * np.abs(np.fft.rfft((n - n.mean()) * win)) ** 2 / (fs * float(np.sum(win ** 2)))
    freq = np.fft.rfftfreq(n.size, 1.0 / fs)
    inband = (freq > highpass_hz) & (freq < band_hz)
    noise = math.sqrt(float(np.median(psd[inband])) * band_hz) if inband.any() else math.nan
    # what the integration does not measure: the force below the high-pass, whole
    spec = np.fft.fft(f)
    low_band = np.abs(np.fft.fftfreq(f.size, 1.0 / fs)) < highpass_hz
    unmeasured = float(np.sqrt(np.sum(np.abs(spec[low_band]) ** 2))) / f.size
    sigma = math.hypot(noise, unmeasured)
    values = n[:m * per].reshape(m, per).mean(axis=1)
    magnitude = float(np.abs(f[:m * per].reshape(m, per).mean(axis=1)).min())
    negative = values < 0.0
    k = int(np.count_nonzero(negative))
    away = 2.0 * k / m
    # the share below zero, k of m, under Jeffreys' prior: P(f0 <= (1 - FULL) / 2); at least
    # the probability that no value's force is at zero, prod_j Phi(N_j / sigma) (where every
    # value stands clear of zero, the few values of a short window say more than their count)
    held = max(float(betainc(k + 0.5, m - k + 0.5, (1.0 - FULL_CONTACT_FRACTION) / 2.0)),
               math.exp(float(np.sum(log_ndtr(values / sigma)))))
    if held < 0.5:
        # lifting off, but maybe in a part of the window only: its blocks with no value below
        # zero are at the bore; the window is what most blocks show (as judge_contact does
        # with the radius), sure by the share of blocks that agree
        blocks = np.array_split(negative, max(1, min(MAX_BLOCKS, m // BLOCK_VALUES)))
        clean = float(np.mean([not b.any() for b in blocks]))
        held = clean if clean > 0.5 else 1.0 - (1.0 - held) * (1.0 - clean)
    return ContactHold(float(np.mean(n)), float(values.min()), sigma, away, held, magnitude)

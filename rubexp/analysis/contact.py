"""The contact judgement of a window: is the rotor at the stator's bore, never there, or
there part of the time, with how much confidence (see :mod:`rubexp.analysis.kinematics` for
the uncertainties it rests on).

Per sample, the relative radius ``rho`` is compared with the contact threshold
``C (1 - clearance tolerance) - k sigma_rho``; full contact, the rotor at the bore 99 % of
the time or more (:data:`~rubexp.analysis.kinematics.FULL_CONTACT_FRACTION`), and no rub,
never there, are judged on the 1st and 99th percentiles of ``rho`` in units of
``sigma_rho``, over the window's blocks of two shaft revolutions (:func:`radius_stats`,
:func:`judge_contact`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rubexp.analysis.kinematics import FULL_CONTACT_FRACTION, K_SIGMA, phi

__all__ = ["ContactState", "RadiusStats", "radius_stats", "judge_contact", "SPAN_ALLOWANCE",
           "CALIBRATION_TOLERANCE"]

_Z99 = 2.326  # the standard normal's 99th percentile


@dataclass(frozen=True)
class ContactState:
    """Where the relative orbit is against the clearance, and how sure.

    Attributes
    ----------
    fraction : float
        Share of samples at the contact threshold or beyond.
    threshold_m : float
        ``C (1 - tolerance) - K_SIGMA sigma_rho``.
    sigma_rho_m : float
        Standard uncertainty of one sample's relative radius.
    low_m, high_m : float
        1st and 99th percentiles of the relative radius.
    state : {"none", "partial", "full"}
    confidence : float
    mask : ndarray of bool
        Per sample, at the contact.
    consistency : float
        The misfit factor ``Phi(2 K - excess / sigma_model)`` (part of ``confidence``).
    """

    fraction: float
    threshold_m: float
    sigma_rho_m: float
    low_m: float
    high_m: float
    state: str
    confidence: float
    mask: NDArray[np.bool_]
    consistency: float = 1.0


@dataclass(frozen=True)
class RadiusStats:
    """What the contact judgement needs of a window's relative radius (m): its percentiles
    0, 1, ..., 100, and the 1st and 99th percentiles of each block."""

    quantiles_m: NDArray[np.float64]
    block_low_m: NDArray[np.float64]
    block_high_m: NDArray[np.float64]

    @property
    def low_m(self) -> float:
        return float(np.interp(100 * (1 - FULL_CONTACT_FRACTION), np.arange(101),
                               self.quantiles_m))

    @property
    def high_m(self) -> float:
        return float(np.interp(100 * FULL_CONTACT_FRACTION, np.arange(101), self.quantiles_m))

    @property
    def median_m(self) -> float:
        return float(self.quantiles_m[50])

    def fraction_above(self, threshold_m: float) -> float:
        """Share of samples at or above ``threshold_m`` (from the percentiles)."""
        q = self.quantiles_m
        if threshold_m <= q[0]:
            return 1.0
        if threshold_m > q[-1]:
            return 0.0
        return float(1.0 - np.interp(threshold_m, q, np.arange(101)) / 100.0)


def radius_stats(rho_m: ArrayLike, block_samples: int) -> RadiusStats:
    """The percentiles of the relative radius, whole and per block (at most 8 blocks of
    ``block_samples`` or more)."""
    rho = np.asarray(rho_m, dtype=float)
    q = np.percentile(rho, np.arange(101)) if rho.size else np.full(101, math.nan)
    k = int(min(8, max(1, rho.shape[0] // max(int(block_samples), 1))))
    blocks = np.array_split(rho, k) if k > 1 else [rho]
    lo = np.array([np.percentile(b, 100 * (1 - FULL_CONTACT_FRACTION)) for b in blocks])
    hi = np.array([np.percentile(b, 100 * FULL_CONTACT_FRACTION) for b in blocks])
    return RadiusStats(q, lo, hi)


def _judge(low: float, high: float, clearance_m: float, sig: float,
           clearance_tolerance: float) -> tuple[str, float, float]:
    c_lo = clearance_m * (1.0 - clearance_tolerance)
    thr = c_lo - K_SIGMA * sig
    # noise lifts the 99th percentile by z99 sigma above the orbit's true largest radius: an
    # orbit that touches the bore shows high >= c_lo + z99 sigma, one that never does high
    # below its true top + z99 sigma; contact is claimed from c_lo + (z99 - K) sigma up
    thr_top = c_lo + (_Z99 - K_SIGMA) * sig
    if low >= thr:
        return "full", phi((low - thr) / sig), thr
    if high < thr_top:
        return "none", phi((thr_top - high) / sig), thr
    return "partial", min(phi((high - thr_top) / sig), phi((thr - low) / sig)), thr


#: The 1st-to-99th percentile span of n_eff normal samples is ``2 z99 sigma`` within a relative
#: standard error of ``sqrt(2) * 3.73 / (2 z99 sqrt(n_eff))`` (a percentile's standard error,
#: ``sqrt(p (1 - p) / n) / pdf(z_p)``); with ``n_eff >= 100`` (two revolutions at a 100 Hz
#: low-pass or more) ``K_SIGMA`` of it is 34 %: a noise wider than the span by more than this
#: is no noise the data hold.
SPAN_ALLOWANCE = 1.0 + K_SIGMA * math.sqrt(2.0) * 3.73 / (2 * _Z99 * math.sqrt(100.0))


#: The sensors' calibration tolerance: a proximeter system's scale factor is specified to
#: +-5 % (API 670), an accelerometer's calibration to a few percent.
CALIBRATION_TOLERANCE = 0.05


def judge_contact(stats: RadiusStats, clearance_m: float, sigma_rho_m: float, *,
                  clearance_tolerance: float, scale_sigma_m: float = 0.0) -> ContactState:
    """The contact of a window from its radius statistics, judged block by block.

    Each block's contact is judged on its own; the window's state is the one most blocks show,
    and the confidence is the smallest of that state's block confidences times the share of
    blocks that agree: a window that is in contact for part of its length only (a beat
    touching the bore) is reported as the state that prevails, with the confidence it
    deserves. Before that, the noise model meets the data, both ways:

    * nothing physical lifts the relative radius far above its contact level (the compliance
      is a few % of C), so the 99th percentile's excess over ``max(C, median)`` is
      measurement error, and errors are symmetric: when the data spread wider than the model
      says, the data's spread is used, and every margin of the decision is held against that
      wider noise; and the whole decision is trusted less, by how far the excess lies beyond
      the model's own reach (``Phi(2 K - excess / sigma_model)``): the misfit is what tells
      a partial rub lifting off less deep than the clearance's tolerance from a full
      contact, and a scale wrong on one axis (the relative orbit an ellipse) from a rolling
      rotor, and it also costs confidence where the measurement's own errors widen a true
      contact's radius. Those errors include the sensors' calibration (``scale_sigma_m``:
      :data:`CALIBRATION_TOLERANCE` of the stator's motion other than its circle at the whirl,
      which a scale error only shifts the radius by), added to the model's noise for the
      misfit of a full contact only: a set-up mistake (a factor of 1.5 or more) stays far
      beyond it, and a partial or no contact, which claims that the radius leaves the bore on
      that very spread, is held to the noise model alone;
    * a noise cannot be wider than the radius it is part of: a model sigma beyond the
      1st-to-99th percentile span over ``2 z99`` (with :data:`SPAN_ALLOWANCE` for the span's
      own scatter) is no measurement error but motion (a partial rub's impacts raising the
      accelerometers' floor): the noise is at most the span's bound. So no contact decision
      rests on a threshold further below ``C (1 - tolerance)`` than the data allow.
    """
    model = max(float(sigma_rho_m), 1e-12 * clearance_m)
    level = max(clearance_m, stats.median_m)
    excess = stats.high_m - level
    sig = max(model, excess / K_SIGMA)
    span = stats.high_m - stats.low_m
    if math.isfinite(span):  # the widest noise the data hold
        sig = min(sig, max(SPAN_ALLOWANCE * span / (2 * _Z99), 1e-12 * clearance_m))
    state, conf, thr = _judge(stats.low_m, stats.high_m, clearance_m, sig, clearance_tolerance)
    k = stats.block_low_m.size
    if k > 1:
        judged = [_judge(float(lo), float(hi), clearance_m, sig, clearance_tolerance)
                  for lo, hi in zip(stats.block_low_m, stats.block_high_m, strict=True)]
        counts: dict[str, int] = {}
        for st, _, _ in judged:
            counts[st] = counts.get(st, 0) + 1
        order = {"full": 0, "partial": 1, "none": 2}
        state = max(counts, key=lambda s: (counts[s], -order[s]))
        conf = min(c for st, c, _ in judged if st == state) * counts[state] / k
    # a full contact's radius is pinned at the bore: its spread is measurement error, the
    # calibration's included; a partial or no contact claims the radius leaves the bore on
    # the very spread the misfit doubts (one probe's scale halved makes a slipping rotor's
    # orbit an ellipse that seems to leave it), and is held to the noise model alone
    scale = max(scale_sigma_m, 0.0) if state == "full" else 0.0
    consistent = phi(2 * K_SIGMA - excess / math.hypot(model, scale))
    return ContactState(stats.fraction_above(thr), thr, sig, stats.low_m, stats.high_m, state,
                        conf * consistent, np.zeros(0, dtype=bool), consistent)

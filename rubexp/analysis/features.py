"""Features behind the rub-regime decision, from orbits and accelerations (pure functions)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

__all__ = ["RubFeatures", "orbit_runout", "contact_mask", "contact_fraction", "impulsiveness"]


def orbit_runout(z: np.ndarray, *, quantile: float = 0.99) -> tuple[float, float]:
    """0-peak and peak-to-peak runout of an orbit (its mean removed), in the input unit.

    0-peak is the ``quantile`` of the orbit radius ``|z - mean(z)|`` (robust to isolated noise
    spikes; a circle of radius R gives R); peak-to-peak is the largest extent along the
    orbit's major axis, estimated as the sum of the upper and lower quantiles of the
    projection on that axis.
    """
    z = np.asarray(z)
    if z.size == 0:
        return math.nan, math.nan
    zc = z - z.mean()
    r = np.abs(zc)
    zero_peak = float(np.quantile(r, quantile))
    # major axis from the second moment of the complex orbit
    m2 = np.mean(zc * zc)
    axis = np.exp(0.5j * np.angle(m2)) if abs(m2) > 0 else 1.0
    proj = (zc * np.conj(axis)).real
    p2p = float(np.quantile(proj, quantile) - np.quantile(proj, 1 - quantile))
    return zero_peak, p2p


def contact_mask(z_rel: np.ndarray, clearance_m: float, margin: float) -> np.ndarray:
    """Per sample, whether the relative orbit (mean removed) is at the clearance: its radius
    reaches ``(1 - margin) C``."""
    zc = np.asarray(z_rel) - np.mean(z_rel)
    return np.asarray(np.abs(zc) >= (1.0 - margin) * clearance_m)


def contact_fraction(z_rel: np.ndarray, clearance_m: float, margin: float) -> float:
    """Fraction of samples whose relative radius reaches ``(1 - margin) C``."""
    return float(np.mean(contact_mask(z_rel, clearance_m, margin)))


def impulsiveness(acc: np.ndarray) -> float:
    """Kurtosis (non-excess) of the stator acceleration components, pooled over x and y.

    Gaussian noise gives 3, a steady whirl (sinusoid) 1.5; impacts of partial rub give
    much more.
    """
    a = np.asarray(acc)
    parts = [a.real, a.imag] if np.iscomplexobj(a) else [a]
    vals = []
    for p in parts:
        p = p - p.mean()
        p2 = p * p
        var = float(np.mean(p2))
        if var > 0:
            vals.append(float(np.mean(p2 * p2)) / var**2)
    return float(np.mean(vals)) if vals else math.nan


@dataclass(frozen=True)
class RubFeatures:
    """What the classifier looks at, for one window (see :mod:`rubexp.analysis.kinematics`).

    Ratios to the clearance ``C`` are dimensionless; NaN where a quantity does not apply
    (no stator: no contact quantities; no backward whirl: no slip).

    Attributes
    ----------
    speed_hz : float
        Mean rotor speed.
    whirl_hz : float
        The whirl (signed, negative backward): the strongest line of the relative orbit (the
        motion across the clearance) when the stator is measured, else of the rotor orbit.
    whirl_sigma_hz : float
        Its standard uncertainty.
    whirl_ratio : float
        ``whirl_hz / speed_hz`` (+1 for synchronous forward whirl).
    rate_whirl_hz, rate_whirl_sigma_hz : float
        The relative orbit's mean angular rate and its uncertainty (the whirl of a full
        contact, whatever its variation within the window; NaN when it turns the other way
        than the whirl line).
    directivity : float
        ``(F - B) / (F + B)`` of the whirl line: +1 circular forward, -1 circular backward.
    direction_z : float
        ``|F - B|`` in standard uncertainties: how clearly the whirl turns one way.
    relative_radius_ratio : float
        Coherent relative radius ``r / C`` (C plus the contact's compliance in full rub).
    contact_fraction : float
        Share of samples at the contact threshold.
    contact_threshold_ratio, contact_low_ratio, contact_high_ratio : float
        The threshold and the 1st / 99th percentiles of the relative radius, over C.
    noise_ratio : float
        Standard uncertainty of one sample's relative radius, over C.
    contact_state : {"none", "partial", "full", ""}
        The contact judged from those.
    contact_confidence : float
    slip : float
        ``1 - |whirl| r / (a Omega)`` of a backward whirl: 0 rolling, > 0 slipping.
    slip_sigma : float
        Its standard uncertainty.
    rolling_ratio : float
        ``|whirl| r / (a Omega) = 1 - slip``.
    stator_impulsiveness : float
        Kurtosis of the stator acceleration (NaN without a stator).
    stator_to_rotor : float
        Stator runout over rotor runout.
    contact_consistency : float
        How far the relative radius's spread is one the noise model allows
        (:func:`rubexp.analysis.contact.judge_contact`'s misfit factor, part of
        ``contact_confidence``): what any decision from the relative orbit can be trusted.
    """

    speed_hz: float
    whirl_hz: float
    whirl_sigma_hz: float
    whirl_ratio: float
    rate_whirl_hz: float
    rate_whirl_sigma_hz: float
    directivity: float
    direction_z: float
    relative_radius_ratio: float
    contact_fraction: float
    contact_threshold_ratio: float
    contact_low_ratio: float
    contact_high_ratio: float
    noise_ratio: float
    contact_state: str
    contact_confidence: float
    slip: float
    slip_sigma: float
    rolling_ratio: float
    stator_impulsiveness: float
    stator_to_rotor: float
    contact_consistency: float = math.nan

    def to_dict(self) -> dict[str, float | str]:
        return asdict(self)

    def columns(self) -> dict[str, float | str]:
        """The ``feature_*`` columns of a results row (``speed_hz`` and ``whirl_hz`` are
        columns of their own)."""
        return {f"feature_{k}": v for k, v in asdict(self).items()
                if k not in ("speed_hz", "whirl_hz")}

    @classmethod
    def from_row(cls, row: Mapping[str, Any]) -> RubFeatures:
        """The features back from a results row's columns (:meth:`columns`)."""
        vals: dict[str, Any] = {}
        for f in fields(cls):
            v = row.get(f.name if f.name in ("speed_hz", "whirl_hz") else f"feature_{f.name}")
            if f.name == "contact_state":
                vals[f.name] = v if isinstance(v, str) else ""
            else:
                vals[f.name] = math.nan if v is None else float(v)
        return cls(**vals)

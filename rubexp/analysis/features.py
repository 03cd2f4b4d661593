"""Features behind the rub-regime decision, from orbits and accelerations (pure functions)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["RubFeatures", "orbit_runout", "contact_mask", "contact_fraction", "impulsiveness",
           "rub_features"]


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
    """What the classifier looks at, for one record or window.

    Attributes
    ----------
    speed_hz : float
        Mean rotor speed.
    whirl_hz : float
        Dominant whirl of the rotor orbit, signed (negative is backward).
    whirl_ratio : float
        ``whirl_hz / speed_hz`` (+1 for synchronous forward whirl).
    rolling_ratio : float
        ``whirl_hz / (-a speed / C)``: 1 for backward rolling, below 1 while slipping.
    directivity : float
        (F - B) / (F + B) of the dominant line.
    relative_radius_ratio : float
        0-peak relative runout over C.
    contact_fraction : float
        Fraction of samples with the relative radius at the clearance.
    stator_impulsiveness : float
        Kurtosis of the stator acceleration (NaN without a stator).
    stator_to_rotor : float
        Stator runout over rotor runout (0 when the stator does not move).
    """

    speed_hz: float
    whirl_hz: float
    whirl_ratio: float
    rolling_ratio: float
    directivity: float
    relative_radius_ratio: float
    contact_fraction: float
    stator_impulsiveness: float
    stator_to_rotor: float

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def rub_features(
    *,
    speed_hz: float,
    whirl_hz: float,
    directivity: float,
    rotor_runout_m: float,
    stator_runout_m: float,
    relative_runout_m: float,
    contact_frac: float,
    stator_impulsiveness: float,
    clearance_m: float,
    contact_radius_m: float,
) -> RubFeatures:
    """Assemble :class:`RubFeatures` from the measured quantities."""
    rolling_whirl = -contact_radius_m * speed_hz / clearance_m
    return RubFeatures(
        speed_hz=float(speed_hz),
        whirl_hz=float(whirl_hz),
        whirl_ratio=float(whirl_hz / speed_hz) if speed_hz > 0 else math.nan,
        rolling_ratio=float(whirl_hz / rolling_whirl) if rolling_whirl != 0 else math.nan,
        directivity=float(directivity),
        relative_radius_ratio=float(relative_runout_m / clearance_m),
        contact_fraction=float(contact_frac),
        stator_impulsiveness=float(stator_impulsiveness),
        stator_to_rotor=(float(stator_runout_m / rotor_runout_m)
                         if rotor_runout_m > 0 else math.nan),
    )

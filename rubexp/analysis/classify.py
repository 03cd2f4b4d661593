"""Rub regime from features, with the reasons and a confidence (rule based, transparent).

The rules follow the physics of the paper:

1. **no_rub**: the relative orbit stays inside the clearance (contact fraction below
   ``no_contact_fraction``).
2. **Full annular rub** (contact fraction above ``full_contact_fraction``):
   * whirl forward and near +1X: **forward_whirl**;
   * whirl backward at the rolling whirl ``-a Omega / C`` (``rolling_ratio`` above
     ``rolling_min_ratio`` = 0.99; contact compliance makes a rolling whirl up to ~0.5 %
     slower, while the slip of a slipping rotor is a few % of ``a Omega`` or more):
     **backward_rolling**;
   * whirl backward but slower than rolling (locked near the coupled natural frequency):
     **backward_slipping**.
3. Anything in between (intermittent contact, impacts): **partial_rub**.

The confidence is the smallest margin of the decisive features to their thresholds, mapped to
(0.5, 1] by a logistic: a feature right at a threshold gives 0.5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rubexp.analysis.features import RubFeatures

__all__ = ["ClassifierThresholds", "RegimeDecision", "classify_regime"]


@dataclass(frozen=True)
class ClassifierThresholds:
    """Decision thresholds (dimensionless), with the scale of each margin for the confidence."""

    no_contact_fraction: float = 0.02
    full_contact_fraction: float = 0.9
    rolling_min_ratio: float = 0.99
    forward_sync_tolerance: float = 0.15
    margin_scale: float = 0.05
    rolling_margin_scale: float = 0.005


@dataclass(frozen=True)
class RegimeDecision:
    """The regime of one record or window, why, and how sure."""

    regime: str
    confidence: float
    reasons: tuple[str, ...] = field(default_factory=tuple)


def _conf(*margins: float, scale: float) -> float:
    m = min(margins) if margins else 0.0
    if not math.isfinite(m):
        return 0.5
    return float(1.0 / (1.0 + math.exp(-abs(m) / scale)))


def classify_regime(f: RubFeatures, th: ClassifierThresholds | None = None) -> RegimeDecision:
    """Decide the regime from :class:`RubFeatures` (see the module docstring for the rules)."""
    th = th or ClassifierThresholds()
    s = th.margin_scale
    cf = f.contact_fraction
    if not math.isfinite(cf):
        return RegimeDecision("no_rub", 0.5, ("contact fraction unknown (no stator)",))
    if cf < th.no_contact_fraction:
        return RegimeDecision(
            "no_rub", _conf(th.no_contact_fraction - cf, scale=s / 5),
            (f"contact fraction {cf:.3f} < {th.no_contact_fraction}",
             f"relative radius {f.relative_radius_ratio:.3f} C"))
    if cf < th.full_contact_fraction:
        return RegimeDecision(
            "partial_rub",
            _conf(cf - th.no_contact_fraction, th.full_contact_fraction - cf, scale=s),
            (f"intermittent contact: fraction {cf:.3f}",
             f"stator kurtosis {f.stator_impulsiveness:.2f}"))
    full = cf - th.full_contact_fraction
    if f.whirl_hz > 0:
        sync = th.forward_sync_tolerance - abs(f.whirl_ratio - 1.0)
        if sync >= 0:
            return RegimeDecision(
                "forward_whirl", _conf(full, sync, scale=s),
                (f"full contact ({cf:.3f})", f"forward whirl at {f.whirl_ratio:.3f} X"))
        return RegimeDecision(
            "partial_rub", _conf(-sync, scale=s),
            (f"contact ({cf:.3f}) but forward whirl at {f.whirl_ratio:.3f} X, not synchronous",))
    roll = f.rolling_ratio - th.rolling_min_ratio
    if roll >= 0:
        return RegimeDecision(
            "backward_rolling",
            min(_conf(full, scale=s), _conf(roll, scale=th.rolling_margin_scale)),
            (f"full contact ({cf:.3f})",
             f"backward whirl at {f.rolling_ratio:.3f} of -a Omega / C"))
    return RegimeDecision(
        "backward_slipping",
        min(_conf(full, scale=s), _conf(-roll, scale=th.rolling_margin_scale)),
        (f"full contact ({cf:.3f})",
         f"backward whirl at {f.rolling_ratio:.3f} of -a Omega / C: slipping"))

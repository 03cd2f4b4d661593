"""Rub regime from the contact kinematics, with the reasons and a confidence that means something.

The rules are the paper's definitions, each tested against the window's own uncertainty
(:mod:`rubexp.analysis.kinematics`), with no constant tuned on any data:

1. **no_rub**: the relative orbit never reaches the clearance (99th percentile of the
   relative radius below the contact threshold);
2. **partial_rub**: it reaches it, but not all the time (1st percentile below the threshold);
3. **full annular rub** (at the contact 99 % of the time or more):

   * whirl forward: **forward_whirl** (normally synchronous; a non-synchronous forward full
     rub is said so in the reasons);
   * whirl backward with no slip at the contact, ``|w| r = a Omega`` within ``K_SIGMA``
     standard uncertainties, ``r`` the measured relative radius: **backward_rolling**;
   * backward and slower than rolling by more than that: **backward_slipping**.

The confidence is the smallest of the decisive tests' confidences, each
``Phi(margin / sigma)``: 0.5 when a statistic sits on its decision boundary, above 0.99 when
it lies more than 2.3 standard uncertainties away. A window without a measured stator (no
accelerometers) cannot show the contact: it is reported ``no_rub`` at confidence 0.5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rubexp.analysis.features import RubFeatures
from rubexp.analysis.kinematics import K_SIGMA, phi

__all__ = ["KinematicTest", "RegimeDecision", "classify_regime"]


@dataclass(frozen=True)
class KinematicTest:
    """One decisive test of the decision: its statistic against its threshold (in the
    statistic's units), and the confidence it gives (``Phi`` of their distance)."""

    name: str
    statistic: float
    threshold: float
    confidence: float


@dataclass(frozen=True)
class RegimeDecision:
    """The regime of one window, why, and how sure: the confidence is the smallest of the
    decisive tests' (``tests``)."""

    regime: str
    confidence: float
    reasons: tuple[str, ...] = field(default_factory=tuple)
    tests: tuple[KinematicTest, ...] = field(default_factory=tuple)


def _decision(regime: str, reasons: tuple[str, ...], *tests: KinematicTest) -> RegimeDecision:
    return RegimeDecision(regime, min(t.confidence for t in tests), reasons, tests)


def _contact_test(f: RubFeatures) -> KinematicTest:
    """The contact's test: the 1st (full contact) or 99th (otherwise) percentile of the
    relative radius against the contact threshold, over C."""
    stat = f.contact_low_ratio if f.contact_state == "full" else f.contact_high_ratio
    return KinematicTest(f"contact_{f.contact_state}", stat, f.contact_threshold_ratio,
                         f.contact_confidence)


def classify_regime(f: RubFeatures) -> RegimeDecision:
    """Decide the regime from :class:`RubFeatures` (see the module docstring for the rules)."""
    if not f.contact_state:
        return _decision("no_rub", ("no stator measured: the contact is unknown",),
                         KinematicTest("stator_measured", 0.0, 1.0, 0.5))
    contact = (f"relative radius {f.contact_low_ratio:.3f}-{f.contact_high_ratio:.3f} C "
               f"(1-99 %), contact from {f.contact_threshold_ratio:.3f} C "
               f"(sample noise {f.noise_ratio:.3f} C)")
    touch = _contact_test(f)
    if f.contact_state == "none":
        return _decision("no_rub", ("never at the clearance", contact), touch)
    if f.contact_state == "partial":
        return _decision("partial_rub",
                         (f"at the clearance {100 * f.contact_fraction:.1f} % of the time",
                          contact), touch)
    dir_conf = phi(f.direction_z) if math.isfinite(f.direction_z) else 0.5
    sense = KinematicTest("whirl_sense", f.direction_z, 0.0, dir_conf)
    full = f"full contact ({100 * f.contact_fraction:.1f} %)"
    # in full contact the whirl is the orbit's mean angular rate (exact for a varying whirl)
    whirl, sigma_w = ((f.rate_whirl_hz, f.rate_whirl_sigma_hz) if math.isfinite(f.rate_whirl_hz)
                      else (f.whirl_hz, f.whirl_sigma_hz))
    turn = "forward" if whirl > 0 else "backward"
    direction = (f"{turn} whirl at {whirl:.4g} Hz, directivity {f.directivity:+.3f} "
                 f"({f.direction_z:.1f} sigma)")
    if whirl > 0:
        sync = abs(whirl - f.speed_hz)
        sigma = max(sigma_w, 1e-9)
        note = ("synchronous" if sync <= K_SIGMA * sigma + 1e-9 * f.speed_hz else
                f"not synchronous ({whirl / f.speed_hz:.3f} X)")
        return _decision("forward_whirl", (full, direction, note, contact), touch, sense)
    z = f.slip / f.slip_sigma if f.slip_sigma > 0 else math.nan
    slip = (f"slip {100 * f.slip:+.2f} % of a Omega +- {100 * f.slip_sigma:.2f} % "
            f"(r = {f.relative_radius_ratio:.4f} C)")
    if not math.isfinite(z):
        return _decision("backward_slipping", (full, direction, "slip unknown"),
                         KinematicTest("slip_known", 0.0, 1.0, 0.5))
    if z <= K_SIGMA:
        reasons = [full, direction, slip, "no slip at the contact"]
        if z < -K_SIGMA:
            reasons.append("whirl faster than rolling at the measured radius: check the "
                           "contact radius, the clearance and the low-pass in rig.toml")
        return _decision("backward_rolling", tuple(reasons), touch, sense,
                         KinematicTest("slip_z", z, K_SIGMA, phi(K_SIGMA - abs(z))))
    return _decision("backward_slipping", (full, direction, slip, "slipping"), touch, sense,
                     KinematicTest("slip_z", z, K_SIGMA, phi(z - K_SIGMA)))

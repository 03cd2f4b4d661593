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

__all__ = ["RegimeDecision", "classify_regime"]


@dataclass(frozen=True)
class RegimeDecision:
    """The regime of one window, why, and how sure."""

    regime: str
    confidence: float
    reasons: tuple[str, ...] = field(default_factory=tuple)


def classify_regime(f: RubFeatures) -> RegimeDecision:
    """Decide the regime from :class:`RubFeatures` (see the module docstring for the rules)."""
    if not f.contact_state:
        return RegimeDecision("no_rub", 0.5, ("no stator measured: the contact is unknown",))
    contact = (f"relative radius {f.contact_low_ratio:.3f}-{f.contact_high_ratio:.3f} C "
               f"(1-99 %), contact from {f.contact_threshold_ratio:.3f} C "
               f"(sample noise {f.noise_ratio:.3f} C)")
    if f.contact_state == "none":
        return RegimeDecision("no_rub", f.contact_confidence, ("never at the clearance", contact))
    if f.contact_state == "partial":
        return RegimeDecision("partial_rub", f.contact_confidence,
                              (f"at the clearance {100 * f.contact_fraction:.1f} % of the time",
                               contact))
    dir_conf = phi(f.direction_z) if math.isfinite(f.direction_z) else 0.5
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
        return RegimeDecision("forward_whirl", min(f.contact_confidence, dir_conf),
                              (full, direction, note, contact))
    z = f.slip / f.slip_sigma if f.slip_sigma > 0 else math.nan
    slip = (f"slip {100 * f.slip:+.2f} % of a Omega +- {100 * f.slip_sigma:.2f} % "
            f"(r = {f.relative_radius_ratio:.4f} C)")
    if not math.isfinite(z):
        return RegimeDecision("backward_slipping", 0.5, (full, direction, "slip unknown"))
    if z <= K_SIGMA:
        reasons = [full, direction, slip, "no slip at the contact"]
        if z < -K_SIGMA:
            reasons.append("whirl faster than rolling at the measured radius: check the "
                           "contact radius, the clearance and the low-pass in rig.toml")
        conf = phi(K_SIGMA - abs(z))
        return RegimeDecision("backward_rolling", min(f.contact_confidence, dir_conf, conf),
                              tuple(reasons))
    return RegimeDecision("backward_slipping",
                          min(f.contact_confidence, dir_conf, phi(z - K_SIGMA)),
                          (full, direction, slip, "slipping"))

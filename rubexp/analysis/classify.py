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
from rubexp.vocabulary import FULL_REGIMES

_Z99 = 2.326  # the standard normal's 99th percentile

__all__ = ["KinematicTest", "RegimeDecision", "classify_regime", "corroborate_contact",
           "stator_force_z", "weigh_lift_off", "FULL_REGIMES"]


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


def _contact_text(f: RubFeatures) -> str:
    return (f"relative radius {f.contact_low_ratio:.3f}-{f.contact_high_ratio:.3f} C "
            f"(1-99 %), contact from {f.contact_threshold_ratio:.3f} C "
            f"(sample noise {f.noise_ratio:.3f} C)")


def classify_regime(f: RubFeatures) -> RegimeDecision:
    """Decide the regime from :class:`RubFeatures` (see the module docstring for the rules)."""
    if not f.contact_state:
        return _decision("no_rub", ("no stator measured: the contact is unknown",),
                         KinematicTest("stator_measured", 0.0, 1.0, 0.5))
    contact = _contact_text(f)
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
        # slipping is the slower whirl: a whirl faster than rolling says the contact radius
        # or the clearance is off (said in the reasons), and it is no slip all the more
        return _decision("backward_rolling", tuple(reasons), touch, sense,
                         KinematicTest("slip_z", z, K_SIGMA, phi(K_SIGMA - z)))
    return _decision("backward_slipping", (full, direction, slip, "slipping"), touch, sense,
                     KinematicTest("slip_z", z, K_SIGMA, phi(z - K_SIGMA)))


#: The normal quantile of the stator noise floor's bound (``stator_noise_floor_mm`` is the
#: runout the accelerometers' noise stays below in 95 % of windows).
_Z95 = 1.645


def stator_force_z(same_mm: float, other_mm: float, sigma_mm: float, runout_mm: float,
                   floor_mm: float, floor_factor: float, *, line_hz: float = math.nan,
                   speed_hz: float = math.nan, bin_hz: float = 0.0) -> float:
    """How far the stator moves beyond its noise, in standard uncertainties: the larger of its
    line at the rotor orbit's strongest line ``line_hz`` (either sense: impacts push along a
    line as much as round the bore) over its line noise, unless that line is the 1X (within
    ``bin_hz`` of ``speed_hz``: the unbalance moves a stator through the base without any
    contact), and its runout over the runout its noise alone
    gives (``floor_mm / floor_factor``, whose scatter the floor's 95 % bound gives:
    ``(floor_factor - 1) / 1.645`` of it; impacts ring the stator at its own frequency, not at
    the rotor's). NaN when neither is measured."""
    z = []
    on_1x = abs(abs(line_hz) - abs(speed_hz)) <= bin_hz if math.isfinite(line_hz) and \
        math.isfinite(speed_hz) else False
    if math.isfinite(same_mm) and math.isfinite(other_mm) and sigma_mm > 0 and not on_1x:
        z.append(max(same_mm, other_mm) / sigma_mm)
    if math.isfinite(runout_mm) and floor_mm > 0 and floor_factor > 1:
        z.append((runout_mm * floor_factor / floor_mm - 1.0) / ((floor_factor - 1.0) / _Z95))
    return max(z) if z else math.nan


def corroborate_contact(d: RegimeDecision, f: RubFeatures, stator_z: float) -> RegimeDecision:
    """The contact decision ``d`` weighed with the force it needs.

    A rotor at the bore pushes the stator, which then moves beyond its noise (``stator_z``,
    :func:`stator_force_z`, at least ``K_SIGMA``: on the bundled samples every contact
    window's line stands 194 sigma or more, every window out of contact's 0.7 or less). Where
    it does not, the contact rests on the radius alone, and the radius cannot say whether an
    orbit that reaches the clearance within its tolerance touches: the probability that it
    does is the probability that the bore lies within the orbit's top, ``Phi((R - C) /
    (tol C))``, with ``R`` the 99th percentile of the relative radius less its noise
    (``z99 sigma``) and ``tol`` the clearance's relative standard uncertainty (the threshold's
    ``C (1 - tol)`` read back from the features): the decision's confidence is at most that,
    and at most one half where it is below one half (a grazing contact, whose force the stator
    cannot show, and a free orbit just short of the bore look alike: on the issue-10 box a
    synchronous rub at 0.993 C with its stator within its noise, beside the lab box's near
    misses at 0.997 C). Windows judged out of contact, or without the stator's lines, are
    returned as they are.
    """
    if d.regime == "no_rub" or not f.contact_state or not math.isfinite(stator_z) \
            or stator_z >= K_SIGMA:
        return d
    tol = 1.0 - (f.contact_threshold_ratio + K_SIGMA * f.noise_ratio)  # c_lo = C (1 - tol)
    top = f.contact_high_ratio - _Z99 * f.noise_ratio
    if not (math.isfinite(tol) and tol > 0 and math.isfinite(top)):
        return d
    p = phi((top - 1.0) / tol)
    why = (f"no force on the stator: it moves {stator_z:.2g} sigma beyond its noise (a "
           f"contact pushes it beyond {K_SIGMA:g}), so the contact rests on the "
           f"radius: the orbit's top {top:.3f} C reaches the bore with probability {p:.2f} "
           f"(clearance +- {100 * tol:.3g} %)")
    force = KinematicTest("stator_force", stator_z, K_SIGMA, 1.0)
    bound = max(p, 0.5)
    return RegimeDecision(d.regime, min(d.confidence, bound), (*d.reasons, why),
                          (*d.tests, force, KinematicTest("bore_reached", top, 1.0, bound)))


def _contact_confidence(d: RegimeDecision) -> float:
    """The confidence of ``d``'s contact test (1 without one)."""
    return next((t.confidence for t in d.tests if t.name.startswith("contact_")), 1.0)


def _force_decides(d: RegimeDecision, p: float, why: str) -> RegimeDecision:
    """``d`` with its contact test's confidence raised to ``p`` (the force's) and the reason
    ``why``."""
    tests = tuple(KinematicTest(t.name, t.statistic, t.threshold, max(t.confidence, p))
                  if t.name.startswith("contact_") else t for t in d.tests)
    return RegimeDecision(d.regime, min(t.confidence for t in tests), (*d.reasons, why), tests)


def weigh_lift_off(d: RegimeDecision, mean_n: float, lowest_n: float, sigma_n: float,
                   away: float, held: float, consistency: float = 1.0,
                   resolved: bool = True, magnitude_n: float = math.nan) -> RegimeDecision:
    """A contact weighed with its normal force (:mod:`rubexp.analysis.contact_hold`).

    ``held`` is the probability that the rotor is at the bore ``FULL_CONTACT_FRACTION`` of
    the time or more, read from the share ``away`` of the time its force is zero (NaN without
    a stator force: then ``d`` is returned as it is; so are decisions of no contact). A full
    contact whose force vanishes for longer is a partial rub whose gaps the radius does not
    resolve: with ``held >= 0.5`` the decision stands at a confidence of at most ``held``;
    below, the regime is ``partial_rub`` at ``1 - held``, and at most the relative orbit's
    ``consistency`` (the force is projected on the orbit's direction: an orbit the noise model
    does not explain, a sensor's scale wrong, gives no force to trust either). Where the force
    is not ``resolved`` (its mean within ``K_SIGMA`` of its uncertainty) it cannot decide: a
    force at zero much of the time (``held < 0.5``) then leaves the full contact at most a
    coin toss, 0.5.

    The force and the relative radius judge the same thing, whether the rotor stays at the
    bore, and the force does it directly: it is zero wherever the rotor is not there, whatever
    direction it is projected on. A full contact whose force stands ``K_SIGMA`` of its
    uncertainty clear of zero at every independent value (``lowest_n``) is at the bore
    throughout with probability ``held``, however weakly its radius shows it (a margin the
    measurement's errors blur, a spread beyond the noise model: ``consistency``): its
    contact test is at least ``held``. A partial contact is at least ``1 - held`` where the
    resolved force is at zero part of the time (``held < 0.5``) and the whole contact force,
    normal and friction, vanishes too: its lowest magnitude (``magnitude_n``) within one
    ``sigma_n`` of zero, where a gap of ten independent values or more puts one with
    probability ``1 - exp(-5)`` (the noise's magnitude is Rayleigh). The projection alone does
    not do: a sensor's scale wrong turns its direction enough for it to reach zero while the
    rotor stays at the bore (both proximeters' scale halved on the case-1 sample: two rolling
    windows then read as partial rubs whose normal force is at zero part of the time; with
    the x proximeter's halved, a slipping window's whole force came down to 1.75 sigma, and
    never below).
    """
    if not math.isfinite(held):
        return d
    if d.regime == "partial_rub":
        gap = resolved and held < 0.5 and magnitude_n <= sigma_n
        contact = _contact_confidence(d)
        if not (gap and contact < 1.0 - held):
            return d
        why = (f"normal force {mean_n:.3g} N +- {sigma_n:.2g} N, at zero {100 * away:.1f} % "
               f"of the time, the whole contact force down to {magnitude_n:.2g} N: the rotor "
               f"leaves the bore with probability {1.0 - held:.2f}, however weakly the radius "
               f"shows it (contact test {contact:.2g}, orbit consistency {consistency:.2g})")
        return _force_decides(d, 1.0 - held, why)
    if d.regime not in FULL_REGIMES:
        return d
    if not resolved:
        if held >= 0.5:
            return d
        why = (f"normal force {mean_n:.3g} N +- {sigma_n:.2g} N, not resolved, at zero "
               f"{100 * away:.1f} % of the time: a gap may be there, no better than a coin toss")
        return RegimeDecision(d.regime, min(d.confidence, 0.5), (*d.reasons, why),
                              (*d.tests, KinematicTest("force_held", away, 0.01, 0.5)))
    test = KinematicTest("force_held", away, 0.01, held if held >= 0.5 else 1.0 - held)
    force = (f"normal force {mean_n:.3g} N +- {sigma_n:.2g} N, at zero {100 * away:.1f} % of "
             f"the time (its lowest {lowest_n:.3g} N): at the bore throughout with "
             f"probability {held:.2f}")
    if held >= 0.5:
        kept = RegimeDecision(d.regime, min(d.confidence, held), (*d.reasons, force),
                              (*d.tests, test))
        contact = _contact_confidence(d)
        if not (lowest_n >= K_SIGMA * sigma_n and contact < held):
            return kept
        why = (f"its lowest {lowest_n / sigma_n:.1f} sigma clear of zero: the rotor presses on "
               f"the bore throughout, however weakly the radius shows it (contact test "
               f"{contact:.2g}, orbit consistency {consistency:.2g})")
        return _force_decides(kept, held, why)
    why = (f"{force}, so the rotor leaves the bore in gaps the radius does not resolve: a "
           "partial rub")
    radius = tuple(r for r in d.reasons if r.startswith("relative radius"))
    trust = consistency if math.isfinite(consistency) else 1.0
    return RegimeDecision("partial_rub", min(1.0 - held, trust), (why, *radius),
                          (test, KinematicTest("orbit_consistent", trust, 1.0, trust)))

"""The verdict: how a window's regime and its confidence are decided, in one place.

A window's evidence (its features with their uncertainties, its flags, the run's checks) goes
through one ordered list of checks of one shape, :data:`CHECKS`: each names its scope (a
window or the whole run), the columns it reads, its statistic and threshold, and its effect
(a cap on the confidence, keeping the window out of the run's fits, failing the run).
:data:`FLAG_CAPS` and :data:`KEPT_OUT_OF_FITS` are derived from that list.

What each check found is one :class:`Entry` of the window's **decision log**, appended in
the order the checks run: the kinematic decision (the regime, and each decisive test of
:func:`rubexp.analysis.classify.classify_regime` with its statistic, threshold and the
confidence it allows), then the caps. :func:`rebuild` reads the regime, the confidence and
the reasons back from the log alone: the regime is the last one decided, the confidence the
smallest bound of any entry (so each cap counts once, wherever it was found), and the reasons
are the entries' texts in order, with ``confidence capped at <cap>: <why>`` where a cap
lowered it. :meth:`Ledger.render` writes them, with the flag columns, into the results row:
the ``reasons`` string and the ``flag_*`` columns are generated from the log, never set
beside it. The logs are stored in ``run.json["decision_log"]`` and ``results.h5``, and read
back through :attr:`rubexp.results.RunResults.decision_log`.

Adding a check is one :class:`Check` in :data:`CHECKS` and its judge (the function that
appends its entry: see :mod:`rubexp.pipeline.window_checks` for the window checks' judges).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, MutableMapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

from rubexp._validate import as_float
from rubexp.analysis.classify import (
    RegimeDecision,
    classify_regime,
    corroborate_contact,
    stator_force_z,
    weigh_lift_off,
)
from rubexp.analysis.features import RubFeatures

__all__ = ["Check", "CHECKS", "CHECK", "FLAG_CAPS", "KEPT_OUT_OF_FITS", "LOW_CONFIDENCE",
           "Entry", "Verdict", "rebuild", "Ledger", "window_key", "kinematic_entries",
           "record_entries", "kinematic_decision"]

#: Below this a window is ``flag_low_confidence``.
LOW_CONFIDENCE = 0.7

Scope = Literal["window", "run"]
Outcome = Literal["decide", "test", "pass", "flag", "cap"]


@dataclass(frozen=True)
class Check:
    """One check of the verdict.

    Attributes
    ----------
    name : str
        Its name in the decision log.
    scope : {"window", "run"}
        Whether it judges each window alone, or the run (and then every window it covers).
    reads : tuple of str
        The columns (or run-level results) it reads.
    statistic, threshold : str
        What it measures, and what the measure is held against.
    flag : str or None
        The result column it sets (True where it found something).
    cap : float or None
        The confidence it allows a window it flags (None: its bound is its own, per window).
    why : str
        The reason of the cap.
    keep_out : bool
        Whether the run's fits (friction, transitions) leave its flagged windows out.
    fails_run : bool
        Whether a finding fails the run (exit 1).
    """

    name: str
    scope: Scope
    reads: tuple[str, ...]
    statistic: str
    threshold: str
    flag: str | None = None
    cap: float | None = None
    why: str = ""
    keep_out: bool = False
    fails_run: bool = False

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (what ``run.json`` reads back)."""
        d = asdict(self)
        d["reads"] = list(self.reads)
        return d


_MISJUDGED = "the contact may be misjudged"

#: The checks, in the order they run.
CHECKS: tuple[Check, ...] = (
    Check("kinematics", "window", ("feature_*",),
          "the contact's radius percentiles, the whirl's sense and the slip, each in its "
          "standard uncertainties", "the decision boundaries of rubexp.analysis.classify"),
    Check("speed_source", "window", ("speed_source", "speed_confidence_cap"),
          "what the speed rests on", "a measured speed (else the source's cap)"),
    Check("clipped", "window", ("quality",), "channels at their ADC's limits", "none",
          "flag_clipped", 0.5,
          "a clipped channel understates runouts and distorts the spectrum"),
    Check("dead_channel", "window", ("quality",), "an accelerometer's ac rms",
          "1e-9 m (or 1e-3 of its partner)", "flag_dead_channel", 0.5,
          "a dead accelerometer: the stator's motion on that axis is unknown"),
    Check("one_accelerometer", "window", ("quality",), "the accelerometers the record has",
          "both axes", "flag_one_accelerometer", 0.5,
          "one accelerometer: the stator's other axis is rebuilt from the rotor's orbit, "
          "exact only for circular whirls"),
    Check("implausible_runout", "window", ("rotor_runout_mm", "stator_runout_mm"),
          "the runouts", "3 C or 0.1 m", "flag_implausible_runout", 0.0,
          "runouts beyond what the rig allows", keep_out=True),
    Check("slip_vs_run", "run", ("feature_slip", "feature_slip_sigma"),
          "a full backward window's slip against the run's rolling windows",
          "K_SIGMA measured uncertainties"),
    Check("contact_radius", "run", ("feature_slip", "feature_slip_sigma", "speed_hz"),
          "the run's rolling slip against rig.toml's contact radius",
          "K_SIGMA x contact_radius_tolerance", "flag_contact_radius_off", 0.5,
          "the run's rolling contradicts rig.toml's contact radius: the rolling test is off",
          keep_out=True),
    Check("spin", "run", ("x1_forward_mm", "x1_backward_mm", "x1_sigma_mm"),
          "the run's 1X mirror-minus-own line in sigma, summed over sqrt(n)", "3",
          "flag_spin_reversed", 0.0,
          "the run's 1X whirls backward: the spin in rig.toml or the probes are the wrong way "
          "round, every direction mirrored", keep_out=True, fails_run=True),
    Check("stator_sense", "run", ("stator_same_sense_mm", "stator_other_sense_mm"),
          "the run's stator mirror-minus-own line in sigma, summed over sqrt(n)", "3",
          "flag_stator_mirrored", 0.0,
          "the run's stator whirls against its rotor: the accelerometers are mirrored, the "
          "relative orbit is wrong", keep_out=True, fails_run=True),
    Check("free_whirl", "window", ("rotor_free_line_hz",),
          "a no_rub rotor's whirl line off its natural frequency",
          "the free band about f_n, or a multiple of the speed", "flag_unexplained_whirl", 0.5,
          f"out of contact, a whirl no free rotor makes: {_MISJUDGED}", keep_out=True),
    Check("driven_stator", "window", ("stator_noise_floor_mm", "stator_sense_hz"),
          "a no_rub stator's line at the rotor's whirl, in the rotor's sense",
          "its noise floor, off the 1X and f_s", "flag_stator_driven", 0.5,
          f"out of contact, a stator moving with its rotor: {_MISJUDGED}", keep_out=True),
    Check("rolling_off_clearance", "window", ("whirl_hz", "regime"),
          "a partial_rub whirl against the rolling whirl -(a/C) Omega",
          "K_SIGMA of the tolerances on a and C", "flag_rolling_off_clearance", 0.5,
          "in partial contact, a whirl at the rolling ratio: the relative orbit's scales may "
          "differ by axis", keep_out=True),
    Check("sensor_scale", "run", ("whirl_hz", "feature_relative_radius_ratio",
                                  "stator_same_sense_mm"),
          "a sensor pair's scale as the rolling windows (or the baseline fit) measure it",
          "a factor of 2 (rubexp.analysis.sensor_scale)", "flag_sensor_scale_off", 0.0,
          "a sensor pair reads a multiple of its motion (a unit or a sensitivity missing in "
          "rig.toml): every contact is misjudged", keep_out=True),
    Check("free_orbit", "window", ("speed_hz", "regime"),
          "the baseline fit's free 1X at a no_rub window's speed, less K_SIGMA sigma",
          "C (1 + clearance_tolerance)", "flag_free_orbit_beyond_clearance", 0.5,
          "out of contact where a free rotor's 1X exceeds the clearance: the contact is "
          "misjudged", keep_out=True),
)

#: The checks by name.
CHECK: dict[str, Check] = {c.name: c for c in CHECKS}

#: The cap each flag puts on the confidence, and why (from :data:`CHECKS`).
FLAG_CAPS: dict[str, tuple[float, str]] = {
    c.flag: (c.cap, c.why) for c in CHECKS if c.flag is not None and c.cap is not None}

#: Flags whose windows the run's fits (friction, transitions) leave out (from :data:`CHECKS`).
KEPT_OUT_OF_FITS: tuple[str, ...] = tuple(
    c.flag for c in CHECKS if c.keep_out and c.flag is not None)


def _num(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


@dataclass(frozen=True)
class Entry:
    """One line of a window's decision log.

    Attributes
    ----------
    check : str
        The :class:`Check`'s name.
    outcome : {"decide", "test", "pass", "flag", "cap"}
        ``decide``: the regime is ``regime``; ``test``: one decisive test of that decision
        (its confidence is ``bound``); ``pass``: the check found nothing; ``flag``: it found
        what its flag says (its cap is ``bound``); ``cap``: it bounds the confidence without
        a flag (the speed's source, the run's rolling reference).
    statistic, threshold : float or None
        What the check measured and held it against (None where it has no number).
    bound : float
        The confidence this entry allows (1 for none).
    regime : str or None
        The regime decided (``decide`` entries).
    reason : str
        Its text in the ``reasons`` column ("" for none).
    cap_reason : str
        Where its bound lowers the confidence: ``confidence capped at <bound>: <cap_reason>``
        follows in ``reasons``.
    test : str
        The decisive test's name (``test`` entries: ``contact_full``, ``whirl_sense``,
        ``slip_z``, ``stator_force``, ``bore_reached``, ...).
    """

    check: str
    outcome: Outcome
    statistic: float | None = None
    threshold: float | None = None
    bound: float = 1.0
    regime: str | None = None
    reason: str = ""
    cap_reason: str = ""
    test: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready, without the fields at their defaults (:meth:`from_dict` restores
        them)."""
        d = asdict(self)
        d["statistic"], d["threshold"] = _num(self.statistic), _num(self.threshold)
        return {k: v for k, v in d.items()
                if k in ("check", "outcome") or v != _DEFAULTS[k]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Entry:
        return cls(str(d["check"]), d["outcome"], d.get("statistic"), d.get("threshold"),
                   float(d.get("bound", 1.0)), d.get("regime"), str(d.get("reason", "")),
                   str(d.get("cap_reason", "")), str(d.get("test", "")))


_DEFAULTS: dict[str, Any] = {"statistic": None, "threshold": None, "bound": 1.0,
                             "regime": None, "reason": "", "cap_reason": "", "test": ""}


@dataclass(frozen=True)
class Verdict:
    """What a decision log says: the regime (None when none was decided), the confidence, the
    reasons and the flags."""

    regime: str | None
    confidence: float
    reasons: tuple[str, ...]
    flags: dict[str, bool] = field(default_factory=dict)


def rebuild(entries: Iterable[Entry | Mapping[str, Any]]) -> Verdict:
    """The regime, confidence, reasons and flags from a decision log alone (see the module)."""
    regime: str | None = None
    conf = 1.0
    reasons: list[str] = []
    flags: dict[str, bool] = {}
    for raw in entries:
        e = raw if isinstance(raw, Entry) else Entry.from_dict(raw)
        if e.outcome == "decide":
            regime = e.regime
        if e.reason:
            reasons.append(e.reason)
        if e.bound < conf:
            conf = e.bound
            if e.cap_reason:
                text = f"confidence capped at {e.bound:g}: {e.cap_reason}"
                if text not in reasons:
                    reasons.append(text)
        flag = CHECK[e.check].flag
        if flag is not None and e.outcome in ("pass", "flag"):
            flags[flag] = e.outcome == "flag"
    return Verdict(regime, conf, tuple(reasons), flags)


def window_key(row: Mapping[str, Any]) -> str:
    """``<record>/window_<k>``: a window's key in the results set."""
    return f"{row['record']}/window_{row['window']}"


def kinematic_entries(d: RegimeDecision) -> list[Entry]:
    """The kinematic decision as log entries: the regime and its reasons, then each decisive
    test with the confidence it allows."""
    out = [Entry("kinematics", "decide", regime=d.regime, reason="; ".join(d.reasons))]
    out.extend(Entry("kinematics", "test", t.statistic, t.threshold, t.confidence,
                     test=t.name) for t in d.tests)
    return out


def kinematic_decision(f: RubFeatures, row: Mapping[str, Any]) -> RegimeDecision:
    """The kinematic decision of a window from its features, weighed with the force its
    contact needs (:func:`rubexp.analysis.classify.corroborate_contact`, from the row's
    stator lines) and with its normal force against zero
    (:func:`rubexp.analysis.classify.weigh_lift_off`, from the row's ``hold_*`` columns)."""
    duration = as_float(row.get("t_end_s")) - as_float(row.get("t_start_s"))
    z = stator_force_z(*(as_float(row.get(c)) for c in (
        "stator_same_sense_mm", "stator_other_sense_mm", "stator_sense_sigma_mm",
        "stator_runout_mm", "stator_noise_floor_mm", "stator_noise_floor_factor")),
        line_hz=as_float(row.get("stator_sense_hz")), speed_hz=as_float(row.get("speed_hz")),
        bin_hz=1.0 / duration if duration > 0 else 0.0)
    d = corroborate_contact(classify_regime(f), f, z)
    mean_n, lowest_n, sigma_n, away, held = (as_float(row.get(c)) for c in (
        "hold_mean_force_n", "hold_lowest_force_n", "hold_force_sigma_n", "hold_away_share",
        "hold_probability"))
    resolved = row.get("hold_resolved")
    return weigh_lift_off(d, mean_n, lowest_n, sigma_n, away, held,
                          consistency=f.contact_consistency,
                          resolved=bool(resolved) if resolved is not None else True,
                          magnitude_n=as_float(row.get("hold_lowest_magnitude_n")))


def _flag_entry(row: Mapping[str, Any], name: str) -> Entry:
    c = CHECK[name]
    assert c.flag is not None and c.cap is not None
    if row.get(c.flag):
        return Entry(name, "flag", 1.0, 0.0, c.cap, cap_reason=c.why)
    return Entry(name, "pass", 0.0, 0.0)


def record_entries(row: Mapping[str, Any], decision: RegimeDecision | None = None
                   ) -> list[Entry]:
    """A window's log from what its record alone shows: the kinematic decision (``decision``,
    else :func:`classify_regime` of the row's features) when the row has a regime, the
    speed's source, then the quality flags of :func:`rubexp.pipeline.caps.mark_quality`."""
    out: list[Entry] = []
    if "regime" in row:
        d = decision if decision is not None else kinematic_decision(
            RubFeatures.from_row(row), row)
        out.extend(kinematic_entries(d))
        cap = float(row.get("speed_confidence_cap", 1.0))
        out.append(Entry("speed_source", "cap", cap, 1.0, cap,
                         cap_reason=f"speed from {row.get('speed_source')}"))
    for name in ("clipped", "dead_channel", "one_accelerometer", "implausible_runout"):
        if CHECK[name].flag in row:
            out.append(_flag_entry(row, name))
    return out


class Ledger:
    """The decision logs of a run's windows (a window's log starts from
    :func:`record_entries` of its row the first time it is asked for)."""

    def __init__(self) -> None:
        self.logs: dict[str, list[Entry]] = {}

    def log(self, row: Mapping[str, Any]) -> list[Entry]:
        """The log of ``row``'s window."""
        key = window_key(row)
        if key not in self.logs:
            self.logs[key] = record_entries(row)
        return self.logs[key]

    def decide(self, row: MutableMapping[str, Any], d: RegimeDecision) -> None:
        """Replace the window's kinematic decision with ``d`` (the run's pass judged its
        contact again), keeping the rest of its log, and render it."""
        rest = [e for e in self.log(row) if e.check != "kinematics"]
        self.logs[window_key(row)] = [*kinematic_entries(d), *rest]
        self.render(row)

    def add(self, row: MutableMapping[str, Any], entry: Entry) -> None:
        """Append ``entry`` to the window's log and render it."""
        self.log(row).append(entry)
        self.render(row)

    def flag(self, row: MutableMapping[str, Any], name: str, found: bool, reason: str = "",
             statistic: float | None = None, threshold: float | None = None) -> None:
        """Check ``name``'s finding on a window: ``found`` (with its ``reason``, "" for none
        but the cap's) or not (it passed)."""
        c = CHECK[name]
        assert c.cap is not None and c.flag is not None
        if not found:  # a pass changes nothing but its flag
            self.log(row).append(Entry(name, "pass", statistic, threshold))
            row[c.flag] = False
        else:
            self.add(row, Entry(name, "flag", statistic, threshold, c.cap, reason=reason,
                                cap_reason=c.why))

    def render(self, row: MutableMapping[str, Any]) -> None:
        """Write the window's verdict into ``row``: its flags, and where it has a regime the
        ``regime``, ``confidence``, ``reasons`` and ``flag_low_confidence``."""
        v = rebuild(self.log(row))
        if v.regime is not None:
            row.update({"regime": v.regime, "confidence": v.confidence,
                        "reasons": "; ".join(v.reasons)})
        row.update(v.flags)
        if v.regime is not None:
            row["flag_low_confidence"] = bool(v.confidence < LOW_CONFIDENCE)

    def to_dict(self, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        """The logs of ``rows`` (in their order) and the checks, as JSON."""
        return {"checks": [c.to_dict() for c in CHECKS],
                "windows": {window_key(r): [e.to_dict() for e in self.log(r)] for r in rows}}

"""Quasi-static continuation of the simulator's steady states along a speed sweep.

A branch is a steady regime (backward rolling, backward slipping, no rub, forward whirl)
followed in small speed steps, each step started from the previous step's final state (the
speed ramps to the new value over the first fifth of the settling time, as the sample
sweeps do), so the motion stays on the branch as long as that state exists and is stable.
Where a step leaves the branch, the edge is bisected: each trial starts from the last state
on the branch and steps straight to the trial speed, and the bracket is halved until it is
narrower than ``tolerance_hz``.

What a step sees: after ``settle_s`` the motion is labelled over ``judge_s``
(:mod:`rubexp.sim.labels`); it is on the branch when at least :data:`HOLD_FRACTION` of the
judged samples carry the branch's regime. ``settle_s`` is ``settle_time_constants`` times
the slowest free decay time of the rig, ``2 / (eta w_n)`` of the rotor or the stator (out of
contact nothing decays faster; in contact the contact's damping and friction only shorten
it). Near an edge the state's decay rate falls to zero, and near some edges the motion is
intermittent (a slip that lifts off now and then as the unbalance beats against the whirl),
so a verdict there depends on how long one waits: each edge is bisected twice from the same
coarse bracket, with the settling once and twice as long (:data:`SETTLE_FACTORS`), and the
edge is the middle of the span of both final brackets, its error half that span. Where the
two disagree by more than ``tolerance_hz`` (``settling_limited``: an intermittent edge),
the span reaches inward to the nearest speed that holds with four times the settling
(:func:`_inner_bound`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rubexp._validate import SettingsError, check_number
from rubexp.record import REGIMES
from rubexp.rig import Rig
from rubexp.sim.dynamics import simulate_motion
from rubexp.sim.penetration import PenetrationWarning
from rubexp.sim.profiles import SpeedProfile
from rubexp.sim.state import SimState, Trigger

__all__ = ["ContinuationSettings", "Step", "Edge", "settle_time_s", "step_to",
           "follow_branch", "whirl_range_hz", "HOLD_FRACTION", "Branch"]

#: Share of the judged samples that must carry the branch's regime for the step to hold.
HOLD_FRACTION = 0.9
#: Part of the settling time over which the speed ramps to the step's speed.
RAMP_FRACTION = 0.2


@dataclass(frozen=True)
class ContinuationSettings:
    """Numerics of the continuation (defaults: about 10 s of CPU for a sample's rig).

    Attributes
    ----------
    step_hz : float
        Continuation step along a branch.
    tolerance_hz : float
        Bisection stops once the bracket is narrower than this.
    settle_time_constants : float
        Settling per step, in units of the rig's slowest free decay time ``2 / (eta w_n)``.
    judge_s : float
        Length of motion labelled after settling (at least 4 label windows of 0.25 s).
    output_rate_hz : float
        Sample rate of the judged motion (the fastest whirl followed, rolling at the top
        speed, stays below a tenth of it).
    top_ratio : float
        The sweeps reach ``top_ratio`` times the higher natural frequency (rotor or stator).
    """

    step_hz: float = 0.5
    tolerance_hz: float = 0.05
    settle_time_constants: float = 3.0
    judge_s: float = 1.0
    output_rate_hz: float = 2000.0
    top_ratio: float = 1.2

    def __post_init__(self) -> None:
        for name in ("step_hz", "tolerance_hz", "settle_time_constants", "judge_s",
                     "output_rate_hz", "top_ratio"):
            check_number(getattr(self, name), f"ContinuationSettings.{name}",
                         error=SettingsError, positive=True)
        if self.tolerance_hz >= self.step_hz:
            raise SettingsError(f"tolerance_hz {self.tolerance_hz} >= step_hz {self.step_hz}",
                                field="ContinuationSettings.tolerance_hz",
                                expected="a tolerance below the continuation step")


def settle_time_s(rig: Rig, settings: ContinuationSettings) -> float:
    """``settle_time_constants`` times the slowest free decay time ``2 / (eta w_n)``."""
    tau = max(2.0 / (max(rig.rotor_loss_factor, 1e-3) * rig.rotor_omega_rad_s),
              2.0 / (max(rig.stator_loss_factor, 1e-3) * rig.stator_omega_rad_s))
    return settings.settle_time_constants * tau


@dataclass(frozen=True)
class Step:
    """One settled step: its speed, majority regime, share of each regime and median whirl."""

    speed_hz: float
    regime: str
    shares: tuple[float, ...]
    whirl_hz: float
    state: SimState

    def share(self, regime: str) -> float:
        """Share of the judged samples labelled ``regime``."""
        return self.shares[REGIMES.index(regime)]


def step_to(rig: Rig, speed_hz: float, state: SimState | None, settings: ContinuationSettings,
            *, from_hz: float | None = None, tap: bool = False, settle_factor: float = 1.0
            ) -> Step:
    """Settle at ``speed_hz`` from ``state`` (ramping from ``from_hz``; ``tap``: kicked into
    backward whirl once the speed is reached) and label the judged motion."""
    settle = settle_factor * settle_time_s(rig, settings)
    ramp_end = -settle + RAMP_FRACTION * settle
    if from_hz is None or from_hz == speed_hz:
        profile = SpeedProfile.steady(speed_hz)
    else:
        profile = SpeedProfile.piecewise([-settle, ramp_end], [from_hz, speed_hz])
    triggers = (Trigger(ramp_end, backward_whirl=True),) if tap else ()
    with warnings.catch_warnings():
        # a soft contact's penetration shifts the rolling whirl by as much; the branches are
        # the model's as simulated, and the hundreds of steps would repeat the warning
        warnings.simplefilter("ignore", PenetrationWarning)
        motion, end = simulate_motion(rig, profile, settings.judge_s, settle_s=settle,
                                      initial_state=state, triggers=triggers,
                                      output_rate_hz=settings.output_rate_hz)
    shares = np.bincount(motion.regime, minlength=len(REGIMES)) / motion.regime.size
    return Step(float(speed_hz), REGIMES[int(shares.argmax())],
                tuple(float(s) for s in shares), float(np.median(motion.whirl_hz)), end)


#: A branch: a regime name (on it where :data:`HOLD_FRACTION` of the judged samples carry
#: it) or a predicate of the settled step.
Branch = str | Callable[[Step], bool]


def _holds(step: Step, branch: Branch) -> bool:
    if callable(branch):
        return branch(step)
    return step.share(branch) >= HOLD_FRACTION


def _became(step: Step, branch: Branch) -> str:
    """The most common regime of ``step`` other than the branch's own."""
    own = None if callable(branch) else REGIMES.index(branch)
    order = sorted(range(len(REGIMES)), key=lambda k: -step.shares[k])
    for k in order:
        if k != own and step.shares[k] > 0:
            return REGIMES[k]
    return step.regime


@dataclass(frozen=True)
class Edge:
    """Where a branch ends: between ``good_hz`` (on it) and ``bad_hz`` (left it).

    Attributes
    ----------
    good_hz, bad_hz : float
        The final bracket; the edge is its middle (``value_hz``).
    error_hz : float
        Half the bracket (the span of the bisections with both settling times).
    became : str
        The regime the motion took beyond the edge.
    steps : tuple of Step
        The steps on the branch, in sweep order (for the whirl along it).
    settling_limited : bool
    after : Step
        The nearest step beyond the edge with the first settling (its state continues the
        next branch).
    """

    good_hz: float
    bad_hz: float
    error_hz: float
    became: str
    steps: tuple[Step, ...]
    settling_limited: bool
    after: Step

    @property
    def value_hz(self) -> float:
        """The edge's speed: the middle of its bracket."""
        return 0.5 * (self.good_hz + self.bad_hz)


def follow_branch(rig: Rig, start: Step, regime: Branch, direction: int, limit_hz: float,
                  settings: ContinuationSettings,
                  progress: Callable[[Step], None] | None = None) -> Edge | None:
    """Follow the branch ``regime`` from ``start`` (on it) in ``direction`` (+1 up, -1 down)
    until it is lost or ``limit_hz`` is passed (then None); the lost edge bisected to
    ``tolerance_hz``.
    """
    if direction not in (1, -1):
        raise SettingsError(f"direction {direction}", field="direction", expected="+1 or -1")
    good = start
    steps = [start]
    while True:
        nxt = good.speed_hz + direction * settings.step_hz
        if direction * (nxt - limit_hz) > 1e-9 or nxt <= 0:
            return None
        trial = step_to(rig, nxt, good.state, settings, from_hz=good.speed_hz)
        if progress is not None:
            progress(trial)
        if _holds(trial, regime):
            good = trial
            steps.append(trial)
            continue
        return _bisect(rig, good, trial, regime, steps, settings, progress)


#: Settling factors of the independent bisections of each edge (their spread is the
#: settling's part of the error).
SETTLE_FACTORS: tuple[float, ...] = (1.0, 2.0)


def _bisect_once(rig: Rig, good: Step, bad: Step, branch: Branch, steps: list[Step],
                 settings: ContinuationSettings, factor: float,
                 progress: Callable[[Step], None] | None) -> tuple[Step, Step]:
    while abs(bad.speed_hz - good.speed_hz) > settings.tolerance_hz:
        mid = 0.5 * (good.speed_hz + bad.speed_hz)
        trial = step_to(rig, mid, good.state, settings, from_hz=good.speed_hz,
                        settle_factor=factor)
        if progress is not None:
            progress(trial)
        if _holds(trial, branch):
            good = trial
            steps.append(trial)
        else:
            bad = trial
    return good, bad


def _bisect(rig: Rig, good: Step, bad: Step, regime: Branch, steps: list[Step],
            settings: ContinuationSettings, progress: Callable[[Step], None] | None) -> Edge:
    """Bisect the coarse bracket ``(good, bad)`` once per settling factor; the edge is the
    middle of the outermost final brackets, its error half their span."""
    ends = []
    for factor in SETTLE_FACTORS:
        ends.append(_bisect_once(rig, good, bad, regime, steps, settings, factor, progress))
    speeds = [s.speed_hz for pair in ends for s in pair]
    direction = 1.0 if bad.speed_hz > good.speed_hz else -1.0
    first = ends[0]
    limited = any(abs(g.speed_hz - first[0].speed_hz) > settings.tolerance_hz
                  for g, _ in ends[1:])
    if limited:
        speeds.append(_inner_bound(rig, good, ends, regime, steps, settings, direction))
    lo, hi = min(speeds), max(speeds)
    good_end, bad_end = (lo, hi) if direction > 0 else (hi, lo)
    return Edge(good_end, bad_end, 0.5 * (hi - lo), _became(first[1], regime), tuple(steps),
                limited, first[1])


def _inner_bound(rig: Rig, coarse_good: Step, ends: list[tuple[Step, Step]], branch: Branch,
                 steps: list[Step], settings: ContinuationSettings, direction: float) -> float:
    """Where an edge whose bisections disagree (an intermittent motion) holds for certain:
    from the inner good end, away from the edge by 2, 4, 8 ... tolerances, the first speed
    whose state, settled :data:`PROBE_FACTOR` times as long, stays on the branch (the coarse
    good step when none does nearer)."""
    inner = min((g for g, _ in ends), key=lambda g: direction * g.speed_hz)
    d = 2 * settings.tolerance_hz
    while d < abs(inner.speed_hz - coarse_good.speed_hz):
        f = inner.speed_hz - direction * d
        # the nearest branch state further inside than f
        inside = [st for st in steps if direction * (st.speed_hz - f) <= 0]
        src = max(inside, key=lambda st: direction * st.speed_hz) if inside else coarse_good
        probe = step_to(rig, f, src.state, settings, from_hz=src.speed_hz,
                        settle_factor=PROBE_FACTOR)
        if _holds(probe, branch):
            return f
        d *= 2
    return coarse_good.speed_hz


#: Settling of the probes that bound an intermittent edge from inside.
PROBE_FACTOR = 4.0


def whirl_range_hz(steps: tuple[Step, ...] | list[Step]) -> tuple[float, float]:
    """Median whirl of the steps and half its range along them (NaN without steps)."""
    w = np.array([s.whirl_hz for s in steps])
    if w.size == 0:
        return math.nan, math.nan
    return float(np.median(w)), float(0.5 * (w.max() - w.min()))

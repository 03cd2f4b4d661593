"""The plan of a simulated run: speed grids, triggers, baseline speeds, the records in order.

Pure: nothing is simulated here (:mod:`rubexp.sim.sweeps` does that).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, overload

import numpy as np

from rubexp._validate import SettingsError, check_number, check_option
from rubexp.rig import Rig

__all__ = [
    "SWEEPS", "COAST_DOWN_FROM", "FILTER_WARMUP_S", "StepPlan", "SpeedGrid", "speed_range",
    "speed_bounds_hz", "record_duration_s", "paper_triggers", "default_baseline_speeds",
    "plan_run",
]

#: Sweep directions of :func:`~rubexp.sim.sweeps.simulate_run`.
SWEEPS: tuple[str, ...] = ("up", "down", "both")
#: How the coast-down starts: from the run-up's last state, or tapped into backward whirl.
COAST_DOWN_FROM: tuple[str, ...] = ("continue", "backward_whirl")
#: Motion fed to the analog low-pass before each record starts (its transient decays to
#: ~1e-5 for a 100 Hz Butterworth of order up to 8).
FILTER_WARMUP_S = 0.1
#: Baseline speeds as fractions of the rotor natural frequency.
_BASELINE_FRACTIONS = (0.3, 0.45, 0.6, 0.7, 0.8, 0.87, 1.15, 1.2, 1.3, 1.45, 1.6)


@dataclass(frozen=True)
class StepPlan:
    """One record of a run, before it is simulated.

    Attributes
    ----------
    folder : {"records", "baseline"}
    filename_stem : str
        File name without extension (acquisition order first).
    direction : {"up", "down", "ramp"}
        Stored as the record's ``sweep_direction``.
    step_index : int
        Position within its sweep direction (its ``step_index``).
    start_hz, stop_hz : float
        Speed at the start and the end of the recorded window (equal for a steady step).
    previous_hz : float or None
        Speed the settling starts from (None: the first step, started at rest at
        ``start_hz``).
    tap : bool
        Tap the rotor into backward whirl (during settling, or on a ramp where it crosses
        ``tap_hz``).
    tap_hz : float or None
        Speed of the tap on a ramp.
    stator_present : bool
    continues : bool
        Start from the previous step's final state (False: at rest).
    """

    folder: str
    filename_stem: str
    direction: str
    step_index: int
    start_hz: float
    stop_hz: float
    previous_hz: float | None
    tap: bool = False
    tap_hz: float | None = None
    stator_present: bool = True
    continues: bool = True

    @property
    def nominal_speed_hz(self) -> float | None:
        """The steady speed of a step; None for a ramp."""
        return self.start_hz if self.direction != "ramp" else None


class SpeedGrid(Sequence[float]):
    """Speeds ``start + k step`` for ``k < n_speeds``, computed on demand (``START:STOP:STEP``).

    A sequence of floats that holds three numbers whatever its length, so a run's size can be
    judged (:mod:`rubexp.sim.budget`) before anything is allocated; equal to any sequence of
    the same values (a tuple, a list).
    """

    __slots__ = ("start_hz", "step_hz", "n_speeds")

    def __init__(self, start_hz: float, step_hz: float, n_speeds: int) -> None:
        self.start_hz = float(start_hz)
        self.step_hz = float(step_hz)
        self.n_speeds = int(n_speeds)

    def __len__(self) -> int:
        return self.n_speeds

    @overload
    def __getitem__(self, index: int) -> float: ...

    @overload
    def __getitem__(self, index: slice) -> tuple[float, ...]: ...

    def __getitem__(self, index: int | slice) -> float | tuple[float, ...]:
        if isinstance(index, slice):
            return tuple(self[k] for k in range(*index.indices(self.n_speeds)))
        k = operator.index(index)
        if k < 0:
            k += self.n_speeds
        if not 0 <= k < self.n_speeds:
            raise IndexError("speed grid index out of range")
        return round(self.start_hz + k * self.step_hz, 10)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, SpeedGrid):
            mine = (self.start_hz, self.step_hz, self.n_speeds)
            return mine == (other.start_hz, other.step_hz, other.n_speeds)
        if isinstance(other, Sequence) and not isinstance(other, (str, bytes)):
            return len(other) == self.n_speeds and all(
                a == b for a, b in zip(self, other, strict=True))
        return NotImplemented

    def __hash__(self) -> int:
        return hash((self.start_hz, self.step_hz, self.n_speeds))

    def __repr__(self) -> str:
        return f"SpeedGrid(start_hz={self.start_hz!r}, step_hz={self.step_hz!r}, " \
               f"n_speeds={self.n_speeds})"

    @property
    def min_hz(self) -> float:
        """The lowest speed (the first)."""
        return self[0]

    @property
    def max_hz(self) -> float:
        """The highest speed (the last)."""
        return self[-1]


def speed_range(start_hz: float, stop_hz: float, step_hz: float) -> SpeedGrid:
    """Speeds ``start, start + step, ...`` up to ``stop`` inclusive (``START:STOP:STEP``).

    ``stop`` is included when it lies on the grid to 1e-9 of a step; ``start > stop`` with a
    positive step is refused (use ``sweep="down"`` for a coast-down). The result is a lazy
    :class:`SpeedGrid` (equal to the tuple of its values): a grid of 10^8 speeds costs
    nothing until :func:`simulate_run` has judged it (and refused it).
    """
    a = check_number(start_hz, "speeds start", error=SettingsError, positive=True)
    b = check_number(stop_hz, "speeds stop", error=SettingsError, positive=True)
    s = check_number(step_hz, "speeds step", error=SettingsError, positive=True)
    if b < a:
        raise SettingsError(f"stop {b} Hz below start {a} Hz", field="speeds",
                            expected="START <= STOP (the sweep direction is --sweep)")
    n = int(math.floor((b - a) / s + 1e-9)) + 1
    return SpeedGrid(a, s, n)


def speed_bounds_hz(speeds_hz: Sequence[float]) -> tuple[float, float]:
    """Lowest and highest speed (O(1) for a :class:`SpeedGrid`)."""
    if isinstance(speeds_hz, SpeedGrid):
        return speeds_hz.min_hz, speeds_hz.max_hz
    arr = np.asarray(speeds_hz, dtype=float)
    return float(arr.min()), float(arr.max())


def record_duration_s(plan: StepPlan, duration_s: float, min_revolutions: float) -> float:
    """Recorded length of a planned record: ``duration_s``, steady records lengthened to hold
    ``min_revolutions`` (in steps of 0.1 s)."""
    if plan.direction != "ramp" and min_revolutions > 0:
        return max(duration_s, math.ceil(min_revolutions / plan.start_hz * 10) / 10)
    return duration_s


def paper_triggers(rig: Rig) -> dict[str, Any]:
    """Where Choi (1994) saw backward whirl start, as :func:`simulate_run` keywords.

    Case 1: backward whirl from 4.1 Hz on the run-up, and the coast-down from backward rolling
    at the top speed. Case 2: backward whirling from 7 Hz. Other rigs: no triggers.
    """
    if rig.name == "choi1994-case1":
        return {"backward_trigger_hz": 4.1, "coast_down_from": "backward_whirl"}
    if rig.name == "choi1994-case2":
        return {"backward_trigger_hz": 7.0, "coast_down_from": "continue"}
    return {"backward_trigger_hz": None, "coast_down_from": "continue"}


def default_baseline_speeds(rig: Rig, max_speed_hz: float) -> tuple[float, ...]:
    """Stator-free speeds around the rotor natural frequency ``f_n``: 0.3-1.6 ``f_n``.

    Points on both sides of the resonance (not closer than 13 %, where runout would grow beyond
    a few eccentricities), capped at ``max_speed_hz`` (:func:`simulate_run` passes the speed
    that leaves 4 samples per gear tooth at the record rate).
    """
    fn = rig.rotor_natural_frequency_hz
    speeds = tuple(round(fn * r, 2) for r in _BASELINE_FRACTIONS if fn * r <= max_speed_hz)
    if len(speeds) < 4:
        raise SettingsError(f"only {len(speeds)} baseline speeds up to {max_speed_hz:.3g} Hz "
                            f"around f_n = {fn} Hz", field="baseline_speeds_hz",
                            expected="a record rate high enough for 1.15 f_n, or explicit "
                                     "baseline speeds")
    return speeds


def _stem(seq: int, label: str, speed_hz: float) -> str:
    return f"{seq:03d}_{label}_{speed_hz:05.2f}hz"


def plan_run(
    rig: Rig,
    *,
    speeds_hz: Sequence[float],
    sweep: str = "both",
    ramp: bool = False,
    backward_trigger_hz: float | None = None,
    coast_down_from: str = "continue",
    baseline: bool = True,
    baseline_speeds_hz: Sequence[float] | None = None,
    max_speed_hz: float = math.inf,
) -> tuple[StepPlan, ...]:
    """The records of a run, in acquisition order (pure: no simulation).

    Parameters are those of :func:`simulate_run`; ``max_speed_hz`` caps the default baseline
    speeds.

    Returns
    -------
    tuple of StepPlan
        Stator records first (up, then down), then the baseline.
    """
    check_option(sweep, SWEEPS, "sweep", error=SettingsError)
    check_option(coast_down_from, COAST_DOWN_FROM, "coast_down_from", error=SettingsError)
    speeds = sorted(check_number(f, f"speeds_hz[{i}]", error=SettingsError, positive=True)
                    for i, f in enumerate(speeds_hz))
    if not speeds:
        raise SettingsError("no speeds", field="speeds_hz", expected="at least one speed")
    if ramp and len(speeds) < 2:
        raise SettingsError("a ramp needs two speeds", field="speeds_hz",
                            expected="start and stop speeds")
    trig = None if backward_trigger_hz is None else check_number(
        backward_trigger_hz, "backward_trigger_hz", error=SettingsError, positive=True)
    plans: list[StepPlan] = []
    prev: float | None = None
    lo, hi = speeds[0], speeds[-1]
    if ramp:
        if sweep in ("up", "both"):
            tap = trig is not None and lo <= trig <= hi
            plans.append(StepPlan("records", _stem(len(plans), "ramp_up", lo), "ramp", 0,
                                  lo, hi, None, tap=tap, tap_hz=trig if tap else None))
            prev = hi
        if sweep in ("down", "both"):
            tap = coast_down_from == "backward_whirl"
            plans.append(StepPlan("records", _stem(len(plans), "ramp_down", hi), "ramp",
                                  len(plans), hi, lo, prev, tap=tap,
                                  tap_hz=hi if tap else None))
    else:
        if sweep in ("up", "both"):
            tapped = False
            for i, f in enumerate(speeds):
                tap = trig is not None and not tapped and f >= trig
                tapped = tapped or tap
                plans.append(StepPlan("records", _stem(len(plans), "up", f), "up", i, f, f,
                                      prev, tap=tap))
                prev = f
        if sweep in ("down", "both"):
            for i, f in enumerate(reversed(speeds)):
                tap = i == 0 and coast_down_from == "backward_whirl"
                plans.append(StepPlan("records", _stem(len(plans), "down", f), "down", i, f,
                                      f, prev, tap=tap))
                prev = f
    if baseline:
        bl = (default_baseline_speeds(rig, max_speed_hz) if baseline_speeds_hz is None
              else sorted(check_number(f, f"baseline_speeds_hz[{i}]", error=SettingsError,
                                       positive=True) for i, f in enumerate(baseline_speeds_hz)))
        prev = None
        for i, f in enumerate(bl):
            plans.append(StepPlan("baseline", _stem(i, "baseline", f), "up", i, f, f, prev,
                                  stator_present=False, continues=i > 0))
            prev = f
    return tuple(plans)

"""The model's own transitions: the simulator's steady branches followed along the speed.

The paper's criteria (:func:`rubexp.theory.transitions`) approximate the full model - rotor,
flexible stator, penalty contact, Coulomb friction, unbalance - by its steady full rub
without eccentricity (receptance crossing, the eccentricity bound for ``Omega_slip``). Here
the same model is integrated (:mod:`rubexp.sim.continuation`) along three chains of
branches, as an experiment sweeps:

- **run-up rolling**: tapped into backward whirl at the lowest speed of a scan (steps of
  ``step_hz`` from ``0.75 C f_r / a``) where the tap settles into rolling; rolling followed
  down (``backward_rolling_from_hz``: below it rolling no longer exists or is unstable) and
  up (``backward_rolling_to_hz``); where it leaves rolling for slipping
  (``backward_slipping_from_hz``), slipping followed up to where it is lost
  (``omega_slip_hz`` = ``backward_slipping_to_hz``), its median whirl
  ``backward_slipping_whirl_hz`` (``w_rs_plus_hz`` its size, the measured whirl-lock key);
- **coast-down rolling**: tapped at the top speed (``top_ratio`` times the higher natural
  frequency; lower in steps until a tap rolls), rolling followed down to where it is lost
  (``rolling_down_to_hz``);
- **free orbit**: started on the free rotor's steady unbalance orbit (the Jeffcott 1X,
  exact out of contact) below and above the speeds where it reaches the clearance, followed
  towards them (``free_contact_band_hz``: where the free and the contacting orbits touch);
  where the free orbit gives way to forward whirl, that branch followed both ways
  (``forward_whirl_bands_hz``).

Each value carries ``error_hz``: half its final bisection bracket, or the continuation step
when twice the settling changed the verdict (:class:`rubexp.sim.continuation.Edge`); a
whirl, half its range along the branch. Keys as :meth:`rubexp.theory.Transitions.to_dict`;
a quantity the model does not have is None.
"""

from __future__ import annotations

import cmath
import math
import multiprocessing
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from typing import Any

from rubexp.rig import Rig
from rubexp.sim.continuation import (
    HOLD_FRACTION,
    ContinuationSettings,
    Edge,
    Step,
    follow_branch,
    step_to,
    whirl_range_hz,
)
from rubexp.sim.state import SimState
from rubexp.theory.model import ModelEdge, ModelTransitions

__all__ = ["model_transitions", "CHAINS", "on_rolling_line"]

#: The chains of branches, each integrated on its own (in parallel with ``jobs`` > 1).
CHAINS: tuple[str, ...] = ("run_up", "coast_down", "free")


def _rolling_speed_hz(rig: Rig, whirl_hz: float) -> float:
    return rig.clearance_m * abs(whirl_hz) / rig.contact_radius_m


def _tap_scan(rig: Rig, speeds: list[float], s: ContinuationSettings) -> Step | None:
    """The first speed of ``speeds`` where a tap settles into backward rolling."""
    for f in speeds:
        st = step_to(rig, f, None, s, tap=True)
        if st.share("backward_rolling") >= HOLD_FRACTION:
            return st
    return None


def _grid(lo: float, hi: float, step: float) -> list[float]:
    n = int(math.floor((hi - lo) / step + 1e-9))
    return [lo + k * step for k in range(n + 1)]


def _run_up(rig: Rig, s: ContinuationSettings, top: float) -> dict[str, Any]:
    out: dict[str, Any] = {}
    start = 0.75 * _rolling_speed_hz(rig, rig.rotor_natural_frequency_hz)
    seed = _tap_scan(rig, _grid(max(start, s.step_hz), top, s.step_hz), s)
    if seed is None:
        return out
    down = follow_branch(rig, seed, "backward_rolling", -1, s.step_hz, s)
    up = follow_branch(rig, seed, "backward_rolling", +1, top, s)
    out["roll_down"], out["roll_up"] = down, up
    if up is not None and up.became == "backward_slipping":
        out["slip_up"] = follow_branch(rig, up.after, "backward_slipping", +1, top, s)
    return out


def on_rolling_line(rig: Rig) -> Callable[[Step], bool]:
    """The coast-down's rolling branch: in full backward contact (rolling or slipping) with a
    whirl of at least :data:`~rubexp.analysis.transitions.ROLLING_LINE_RATIO` of the rolling
    whirl ``a Omega / C`` - the measured ``rolling_down_to_hz``'s rule (a slip of a few % is
    not the jump off the rolling line)."""
    from rubexp.analysis.transitions import ROLLING_LINE_RATIO

    def holds(step: Step) -> bool:
        full = step.share("backward_rolling") + step.share("backward_slipping")
        rolling_w = step.speed_hz * rig.contact_radius_m / rig.clearance_m
        return full >= HOLD_FRACTION and -step.whirl_hz >= ROLLING_LINE_RATIO * rolling_w

    return holds


def _coast_down(rig: Rig, s: ContinuationSettings, top: float) -> dict[str, Any]:
    lo = 0.75 * _rolling_speed_hz(rig, rig.rotor_natural_frequency_hz)
    seed = _tap_scan(rig, _grid(lo, top, s.step_hz)[::-1], s)
    if seed is None:
        return {}
    return {"top_seed": seed,
            "roll_down_top": follow_branch(rig, seed, on_rolling_line(rig), -1, s.step_hz, s)}


def _free_state(rig: Rig, speed_hz: float) -> SimState:
    """The free rotor on its steady unbalance orbit at shaft angle 0 (stator at rest)."""
    from rubexp.theory.jeffcott import jeffcott_response

    w = 2 * math.pi * speed_hz
    # the simulator's unbalance force M e w^2 exp(i(phi - beta)), beta = 0 here
    z = complex(jeffcott_response(rig, speed_hz, rig.eccentricity_m or 0.0))
    return SimState(z, 1j * w * z, 0j, 0j) if cmath.isfinite(z) else SimState()


def _find_forward(rig: Rig, after: Step, s: ContinuationSettings, top: float) -> Step | None:
    """Continue upward from where the free orbit was lost until a step whirls forward in
    full contact (None when none does below ``top``)."""
    st = after
    while st.share("forward_whirl") < HOLD_FRACTION:
        nxt = st.speed_hz + s.step_hz
        if nxt > top:
            return None
        st = step_to(rig, nxt, st.state, s, from_hz=st.speed_hz)
    return st


def _free(rig: Rig, s: ContinuationSettings, top: float) -> dict[str, Any]:
    from rubexp.theory.jeffcott import free_contact_band_hz

    out: dict[str, Any] = {}
    if not rig.eccentricity_m:
        return out
    band = free_contact_band_hz(rig)
    if band is None:
        return out
    lo, hi = band
    if lo > s.step_hz:
        f0 = max(s.step_hz, lo - 2 * s.step_hz)
        start = step_to(rig, f0, _free_state(rig, f0), s)
        if start.share("no_rub") >= HOLD_FRACTION:
            edge = follow_branch(rig, start, "no_rub", +1, top, s)
            out["free_up"] = edge
            fw = None if edge is None else _find_forward(rig, edge.after, s, top)
            if fw is not None:
                out["fwd_up"] = follow_branch(rig, fw, "forward_whirl", +1, top, s)
                out["fwd_down"] = follow_branch(rig, fw, "forward_whirl", -1, s.step_hz, s)
    if hi is not None and hi + 2 * s.step_hz <= top:
        f0 = hi + 2 * s.step_hz
        start = step_to(rig, f0, _free_state(rig, f0), s)
        if start.share("no_rub") >= HOLD_FRACTION:
            out["free_down"] = follow_branch(rig, start, "no_rub", -1, s.step_hz, s)
    return out


_CHAIN_FN: dict[str, Callable[[Rig, ContinuationSettings, float], dict[str, Any]]] = {
    "run_up": _run_up, "coast_down": _coast_down, "free": _free}


def _run_chain(args: tuple[str, Rig, ContinuationSettings, float]
               ) -> tuple[dict[str, Any], float]:
    name, rig, s, top = args
    t0 = time.process_time()
    return _CHAIN_FN[name](rig, s, top), time.process_time() - t0


def _value(edges: dict[str, ModelEdge], errors: dict[str, Any], key: str,
           edge: Edge | None) -> float | None:
    if edge is None:
        return None
    lo, hi = sorted((edge.good_hz, edge.bad_hz))
    edges[key] = ModelEdge(edge.value_hz, edge.error_hz, (lo, hi), edge.became,
                           edge.settling_limited)
    errors[key] = edge.error_hz
    return edge.value_hz


def model_transitions(rig: Rig, settings: ContinuationSettings | None = None, *,
                      jobs: int = 1) -> ModelTransitions:
    """The model's transitions of ``rig`` (see the module notes).

    Parameters
    ----------
    rig : Rig
        Needs a friction coefficient; without an eccentricity the free-orbit chain is empty.
    settings : ContinuationSettings, optional
    jobs : int
        Worker processes for the three chains (1: here, one after the other; a daemonic
        process, such as a pool worker, always computes here).

    Returns
    -------
    ModelTransitions
    """
    s = settings or ContinuationSettings()
    top = s.top_ratio * max(rig.rotor_natural_frequency_hz, rig.stator_natural_frequency_hz)
    jobs_ = max(1, min(int(jobs), len(CHAINS)))
    if multiprocessing.current_process().daemon:
        jobs_ = 1
    args = [(name, rig, s, top) for name in CHAINS]
    t0 = time.process_time()
    if jobs_ == 1:
        done = [_run_chain(a) for a in args]
    else:
        with ProcessPoolExecutor(jobs_, mp_context=multiprocessing.get_context("spawn")) as ex:
            done = list(ex.map(_run_chain, args))
    cpu = time.process_time() - t0 + (sum(c for _, c in done) if jobs_ > 1 else 0.0)
    got: dict[str, Any] = {}
    for part, _ in done:
        got.update(part)
    return _assemble(rig, s, top, got, cpu)


def _assemble(rig: Rig, s: ContinuationSettings, top: float, got: dict[str, Any],
              cpu: float) -> ModelTransitions:
    from rubexp.sim.continuation import settle_time_s

    edges: dict[str, ModelEdge] = {}
    err: dict[str, Any] = {}
    v: dict[str, Any] = {}
    v["backward_rolling_from_hz"] = _value(edges, err, "backward_rolling_from_hz",
                                           got.get("roll_down"))
    v["backward_rolling_to_hz"] = _value(edges, err, "backward_rolling_to_hz",
                                         got.get("roll_up"))
    up: Edge | None = got.get("roll_up")
    if up is not None and up.became == "backward_slipping":
        v["backward_slipping_from_hz"] = v["backward_rolling_to_hz"]
        err["backward_slipping_from_hz"] = err["backward_rolling_to_hz"]
    slip: Edge | None = got.get("slip_up")
    if slip is not None:
        v["omega_slip_hz"] = _value(edges, err, "omega_slip_hz", slip)
        err["backward_slipping_to_hz"] = err["omega_slip_hz"]
        w, spread = whirl_range_hz(slip.steps)
        v["backward_slipping_whirl_hz"] = w
        err["backward_slipping_whirl_hz"] = err["w_rs_plus_hz"] = spread
    v["rolling_down_to_hz"] = _value(edges, err, "rolling_down_to_hz", got.get("roll_down_top"))
    rolling_bands: list[tuple[float, float | None]] = []
    down, top_edge = got.get("roll_down"), got.get("roll_down_top")
    if down is not None and up is not None:
        rolling_bands.append((abs(down.steps[-1].whirl_hz), abs(up.steps[-1].whirl_hz)))
    if top_edge is not None:
        rolling_bands.append((abs(top_edge.steps[-1].whirl_hz), None))
    free_up, free_down = got.get("free_up"), got.get("free_down")
    if free_up is not None:
        lo = _value(edges, err, "free_contact_band_hz.low", free_up)
        hi = _value(edges, err, "free_contact_band_hz.high", free_down)
        v["free_contact_band_hz"] = (lo, hi)
        err["free_contact_band_hz"] = [err.pop("free_contact_band_hz.low"),
                                       err.pop("free_contact_band_hz.high", None)]
    fwd_lo, fwd_hi = got.get("fwd_down"), got.get("fwd_up")
    if fwd_lo is not None or fwd_hi is not None:
        lo = _value(edges, err, "forward_whirl_bands_hz.low", fwd_lo)
        hi = _value(edges, err, "forward_whirl_bands_hz.high", fwd_hi)
        v["forward_whirl_bands_hz"] = ((lo if lo is not None else 0.0, hi),)
        err["forward_whirl_bands_hz"] = [err.pop("forward_whirl_bands_hz.low", None),
                                         err.pop("forward_whirl_bands_hz.high", None)]
    return ModelTransitions(rig_name=rig.name, rolling_whirl_bands_hz=tuple(rolling_bands),
                            error_hz=err, edges=edges, settings=asdict(s),
                            settle_s=settle_time_s(rig, s), top_hz=top, cpu_s=cpu, **v)

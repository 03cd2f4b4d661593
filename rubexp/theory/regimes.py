"""Which whirl regimes the theory allows at each rotor speed, on run-up and on coast-down.

Two criteria for "rolling holds / slip occurs" at the rolling whirl ``|w| = a Omega / C``:

- ``"receptance"`` (the paper's, Sec. 4): rolling where ``N > 0`` and ``|D_r| < |D_s|`` (the
  rotor's receptance exceeds the stator's, contact assured); slip where ``|D_r| > |D_s|``.
- ``"friction"`` (Black 1968): rolling where ``N > 0`` and ``|T / N| <= mu`` (Coulomb).

Run-up: rolling from the low edge of the first rolling band; at its top, when it is a slip
edge, the whirl jumps to backward slipping locked at ``-w_rs+`` (receptance criterion) or at
the friction-limited slipping whirl ``T / N = mu`` (friction criterion,
:func:`~rubexp.theory.slipping_whirl_friction_hz`), until eccentricity breaks the contact at
``Omega_slip``. Coast-down (the paper's hysteresis): rolling from high speed holds down to the
low edge of the top (unbounded) rolling band (``C w_rs- / a``), then slips.
"""

from __future__ import annotations

import copy
import functools
import math
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np

from rubexp._validate import RubexpError, check_option
from rubexp.rig import Rig
from rubexp.theory._poly import Band, positive_bands
from rubexp.theory.eccentric import omega_slip_hz
from rubexp.theory.jeffcott import free_contact_band_hz
from rubexp.theory.runout import slipping_runout_json
from rubexp.theory.steady import (
    force_polynomial,
    friction_limit_polynomial,
    full_rub,
    normal_force_bands_hz,
    slipping_whirl_friction_hz,
)
from rubexp.theory.stiffness import (
    TWO_PI,
    crossing_frequencies,
    receptance_difference_polynomial,
)
from rubexp.theory.synchronous import synchronous_full_rub
from rubexp.vocabulary import REGIMES

__all__ = ["Transitions", "transitions", "regimes_at", "rolling_bands_hz", "REGIME_NAMES",
           "CRITERIA"]

Criterion = Literal["receptance", "friction"]
CRITERIA: tuple[str, ...] = ("receptance", "friction")
#: The regime names (one source: :data:`rubexp.vocabulary.REGIMES`).
REGIME_NAMES: tuple[str, ...] = REGIMES


def _to_hz(bands: list[Band], factor: float) -> list[Band]:
    return [(lo * factor, None if hi is None else hi * factor) for lo, hi in bands]


def _drop_slivers(rig: Rig, bands: list[Band]) -> list[Band]:
    """Drop bands narrower than the half-power width ``eta w / 2`` of the lighter damped mode.

    Damping moves the edges of the ``N > 0`` bands and of the receptance crossings by a few
    tenths of a percent, so an intersection of the two can leave a band a fraction of a
    half-power width wide (e.g. between the damped crossing and the damped ``N = 0`` edge near
    ``w_rs+``); no steady regime is resolvable there, and the undamped model has none.
    """
    eta = max(rig.rotor_loss_factor, rig.stator_loss_factor)
    return [(lo, hi) for lo, hi in bands if hi is None or hi - lo > 0.5 * eta * hi]


def rolling_bands_hz(rig: Rig, criterion: Criterion = "receptance",
                     friction_coefficient: float | None = None) -> list[Band]:
    """Bands of ``|w|`` (Hz) where steady backward rolling holds under ``criterion``."""
    check_option(criterion, CRITERIA, "criterion")
    n_pos = -force_polynomial(rig).real
    if criterion == "receptance":
        other = receptance_difference_polynomial(rig)
    else:
        from rubexp.theory.steady import resolve_friction

        other = friction_limit_polynomial(rig, resolve_friction(rig, friction_coefficient))
    return _drop_slivers(rig, _to_hz(positive_bands([n_pos, other]), 1 / TWO_PI))


def _band_json(b: Band | None) -> list[float | None] | None:
    return None if b is None else [b[0], b[1]]


@dataclass(frozen=True)
class Transitions:
    """Predicted transition speeds (Hz) of one rig; None where a quantity does not exist.

    ``to_dict()`` is the JSON object of ``rubexp theory --json``.

    ``omega_slip_hz`` is :func:`~rubexp.theory.omega_slip_hz` at the slipping whirl when the
    criterion predicts one (else None); when it is at or below the speed where slipping would
    begin, eccentricity breaks slipping at once and ``backward_slipping_from_hz`` and
    ``backward_slipping_to_hz`` are None (this is where vanishing damping leads: ``Omega_slip``
    falls to ``C w_rs+ / a``). ``slipping_whirl_friction_hz`` is the friction-limited slipping
    whirl
    (:func:`~rubexp.theory.slipping_whirl_friction_hz`, signed, negative = backward) beside the
    paper's ``-w_rs+``; None when it has no root or there is no friction coefficient.
    ``slipping_runout_*_mm`` (rotor, stator, relative) and ``slipping_contact_force_*_n``
    (normal, tangential) are Eq. 4-7 at that whirl and at ``-w_rs+``
    (:func:`~rubexp.theory.slipping_runout_json`).
    """

    rig_name: str
    criterion: str
    w_rs_plus_hz: float
    w_rs_minus_hz: float | None
    positive_normal_force_whirl_bands_hz: list[Band]
    rolling_whirl_bands_hz: list[Band]
    backward_rolling_from_hz: float | None
    backward_rolling_to_hz: float | None
    backward_slipping_from_hz: float | None
    backward_slipping_whirl_hz: float | None
    omega_slip_hz: float | None
    backward_slipping_to_hz: float | None
    rolling_down_to_hz: float | None
    forward_whirl_bands_hz: list[Band]
    free_contact_band_hz: Band | None
    slipping_whirl_friction_hz: float | None
    friction_backward_slipping_from_hz: float | None
    friction_rolling_down_to_hz: float | None
    criteria_disagree: list[str] = field(default_factory=list)
    slipping_runout_friction_mm: dict[str, float | None] | None = None
    slipping_contact_force_friction_n: dict[str, float | None] | None = None
    slipping_runout_w_rs_plus_mm: dict[str, float | None] | None = None
    slipping_contact_force_w_rs_plus_n: dict[str, float | None] | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict (bands as ``[low, high]`` lists, ``high`` None if unbounded)."""
        d = asdict(self)
        for k in ("positive_normal_force_whirl_bands_hz", "rolling_whirl_bands_hz",
                  "forward_whirl_bands_hz"):
            d[k] = [_band_json(b) for b in getattr(self, k)]
        d["free_contact_band_hz"] = _band_json(self.free_contact_band_hz)
        d["dry_whip_whirl_hz"] = self.slipping_whirl_friction_hz  # former key, same value
        return d

    @property
    def dry_whip_whirl_hz(self) -> float | None:
        """Former name of :attr:`slipping_whirl_friction_hz`."""
        return self.slipping_whirl_friction_hz


def _is_slip_edge(rig: Rig, whirl_hz: float) -> bool:
    """Whether rolling ends at ``whirl_hz`` because slip sets in (N still > 0 there).

    Without damping the band of ``N > 0`` below ``w_rs+`` ends at ``w_rs+`` itself, where
    ``N`` is 0/0 (``D_rs = 0``) and tends to ``+inf`` from below: taken as a slip edge with
    ``N > 0`` (the paper's undamped picture: slipping locks at the top of that band). With
    damping, ``N`` at ``w_rs+`` is ``C A (C_s - C_r) / (C_r + C_s)`` (``A = M_r w_rs+^2 -
    K_r``), which only the ratio of the dampings decides, so the undamped value is a choice;
    this one keeps the paper's case 1 (``C_s > C_r``) continuous.
    """
    if float(full_rub(rig, whirl_hz).normal_force_n) > 0:
        return True
    plus = crossing_frequencies(rig)[0]
    if _undamped(rig) and abs(abs(whirl_hz) - plus) <= 1e-9 * plus:
        return bool(full_rub(rig, plus * (1 - 1e-6)).normal_force_n > 0)
    return False


def _undamped(rig: Rig) -> bool:
    return rig.rotor_damping_ns_m + rig.stator_damping_ns_m == 0


def _forward_bands(rig: Rig, criterion: Criterion, mu: float | None) -> list[Band]:
    """Rotor-speed bands where forward synchronous full rub can exist."""
    if criterion == "receptance":
        # N > 0 at w = Omega and the stator's receptance the larger (slip possible)
        bands = positive_bands([-force_polynomial(rig).real,
                                -receptance_difference_polynomial(rig)])
        return _drop_slivers(rig, _to_hz(bands, 1 / TWO_PI))
    if rig.eccentricity_m is None:
        return []
    # friction criterion: a stable synchronous solution with T = mu N (grid, 0.1 % of top)
    top = 4 * max(rig.rotor_natural_frequency_hz, rig.stator_natural_frequency_hz)
    grid = np.linspace(top / 1000, top, 1000)
    ok = synchronous_full_rub(rig, grid, mu).any_stable
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
    return [(float(grid[a]), None if b == grid.size else float(grid[b - 1]))
            for a, b in zip(edges[::2], edges[1::2], strict=True)]


def transitions(rig: Rig, criterion: Criterion = "receptance",
                friction_coefficient: float | None = None) -> Transitions:
    """Predicted whirl frequencies and transition rotor speeds of ``rig``.

    Parameters
    ----------
    rig : Rig
    criterion : {"receptance", "friction"}
        The slip criterion for the main keys; the other criterion's speeds are reported too
        (``friction_*`` keys need a friction coefficient; None without one).
    friction_coefficient : float, optional
        Defaults to ``rig.friction_coefficient``.

    Returns
    -------
    Transitions

    Examples
    --------
    >>> import rubexp
    >>> t = rubexp.theory.transitions(rubexp.load_rig("choi1994-case1")).to_dict()
    >>> round(t["w_rs_plus_hz"], 2), round(t["backward_rolling_from_hz"], 2)   # paper: 19.5, 3.86
    (19.5, 3.78)
    >>> round(t["slipping_whirl_friction_hz"], 2)      # T/N = mu = 0.3, backward
    -18.23
    """
    check_option(criterion, CRITERIA, "criterion")
    mu = friction_coefficient if friction_coefficient is not None else rig.friction_coefficient
    if criterion == "friction" and mu is None:
        raise RubexpError("the friction criterion needs a friction coefficient",
                          source=rig.source, field="friction_coefficient")
    # a copy: the result holds lists, and the figures ask for one rig's transitions a dozen
    # times (each direction of each theory line) at 25 ms each
    return copy.deepcopy(_transitions(rig, criterion, mu))


@functools.lru_cache(maxsize=64)
def _transitions(rig: Rig, criterion: Criterion, mu: float | None) -> Transitions:
    plus, minus = crossing_frequencies(rig)
    to_speed = rig.clearance_m / rig.contact_radius_m  # Omega = C |w| / a

    def scheme(crit: Criterion) -> dict[str, Any]:
        roll = rolling_bands_hz(rig, crit, mu)
        out: dict[str, Any] = {"roll": roll, "from": None, "to": None, "slip_from": None,
                               "slip_whirl": None, "down_to": None}
        if not roll:
            return out
        lo0, hi0 = roll[0]
        out["from"] = lo0 * to_speed
        out["to"] = None if hi0 is None else hi0 * to_speed
        if hi0 is not None and _is_slip_edge(rig, hi0):
            if crit == "receptance":
                # locked at -w_rs+: admissible where N > 0 there (without damping, at the top
                # of the N > 0 band, as in the paper's undamped picture)
                slip_w = -plus if _is_slip_edge(rig, plus) else None
            else:  # N > 0 at the friction-limited whirl by construction (or in its limit)
                slip_w = slipping_whirl_friction_hz(rig, mu)
            if slip_w is not None:
                out["slip_from"] = hi0 * to_speed
                out["slip_whirl"] = slip_w
        top_lo, top_hi = roll[-1]
        if top_hi is None:
            out["down_to"] = top_lo * to_speed
        return out

    main = scheme(criterion)
    fr_scheme = scheme("friction") if mu is not None else None
    o_slip = None
    slip_to = None
    if rig.eccentricity_m is not None and main["slip_whirl"] is not None:
        o_slip = omega_slip_hz(rig, whirl_hz=main["slip_whirl"])
        slip_to = o_slip
        # omega_slip_hz returns the kinematic start C |w| / a (this same expression) when
        # eccentricity breaks slipping where it would begin: then there is no slipping
        start = rig.clearance_m * abs(main["slip_whirl"]) / rig.contact_radius_m
        if o_slip is not None and o_slip <= max(main["slip_from"], start):
            main["slip_from"], slip_to = None, None
    notes: list[str] = []
    if fr_scheme is not None and criterion == "receptance":
        for key, label in (("slip_from", "backward slipping starts"),
                           ("down_to", "coast-down rolling ends")):
            a, b = main[key], fr_scheme[key]
            if (a is None) != (b is None) or (a is not None and abs(a - b) > 0.03 * a):
                fa = "none" if a is None else f"{a:.2f} Hz"
                fb = "none" if b is None else f"{b:.2f} Hz"
                notes.append(f"{label}: receptance {fa}, friction limit {fb}")
    free = free_contact_band_hz(rig) if rig.eccentricity_m is not None else None
    return Transitions(
        rig_name=rig.name,
        criterion=criterion,
        w_rs_plus_hz=plus,
        w_rs_minus_hz=minus,
        positive_normal_force_whirl_bands_hz=normal_force_bands_hz(rig),
        rolling_whirl_bands_hz=main["roll"],
        backward_rolling_from_hz=main["from"],
        backward_rolling_to_hz=main["to"],
        backward_slipping_from_hz=main["slip_from"],
        backward_slipping_whirl_hz=main["slip_whirl"] if main["slip_from"] else None,
        omega_slip_hz=o_slip,
        backward_slipping_to_hz=slip_to,
        rolling_down_to_hz=main["down_to"],
        forward_whirl_bands_hz=_forward_bands(rig, criterion, mu),
        free_contact_band_hz=free,
        slipping_whirl_friction_hz=None if mu is None else slipping_whirl_friction_hz(rig, mu),
        friction_backward_slipping_from_hz=None if fr_scheme is None else fr_scheme["slip_from"],
        friction_rolling_down_to_hz=None if fr_scheme is None else fr_scheme["down_to"],
        criteria_disagree=notes,
        **slipping_runout_json(rig, mu),
    )


def _in(speed: np.ndarray, lo: float | None, hi: float | None) -> np.ndarray:
    if lo is None:
        return np.zeros(speed.shape, dtype=bool)
    return (speed >= lo) & (speed <= (math.inf if hi is None else hi))


def regimes_at(rig: Rig, speed_hz: np.ndarray | float, direction: str = "up",
               criterion: Criterion = "receptance",
               friction_coefficient: float | None = None) -> dict[str, np.ndarray]:
    """Whether each regime can exist at each rotor speed, per the theory.

    Parameters
    ----------
    rig : Rig
    speed_hz : array_like
        Rotor speeds in Hz.
    direction : {"up", "down"}
        Run-up or coast-down (backward rolling and slipping show the paper's hysteresis).
    criterion : {"receptance", "friction"}
    friction_coefficient : float, optional

    Returns
    -------
    dict
        ``{name: bool ndarray}`` for ``no_rub``, ``partial_rub``, ``forward_whirl``,
        ``backward_rolling``, ``backward_slipping``; several can be True at one speed
        (coexisting states).
    """
    check_option(direction, ("up", "down"), "direction")
    speed = np.asarray(speed_hz, dtype=float)
    t = transitions(rig, criterion, friction_coefficient)
    to_speed = rig.clearance_m / rig.contact_radius_m
    bands = [(lo * to_speed, None if hi is None else hi * to_speed)
             for lo, hi in t.rolling_whirl_bands_hz]
    if direction == "up":
        rolling = _in(speed, *bands[0]) if bands else np.zeros(speed.shape, dtype=bool)
        slipping = _in(speed, t.backward_slipping_from_hz, t.backward_slipping_to_hz)
    else:
        rolling = np.zeros(speed.shape, dtype=bool)
        for b in bands:
            rolling |= _in(speed, *b)
        slip_lo = t.backward_slipping_from_hz
        slip_hi = t.rolling_down_to_hz
        slipping = (_in(speed, slip_lo, slip_hi) if slip_lo is not None and slip_hi is not None
                    and slip_hi > slip_lo else np.zeros(speed.shape, dtype=bool))
    forward = np.zeros(speed.shape, dtype=bool)
    for b in t.forward_whirl_bands_hz:
        forward |= _in(speed, *b)
    if t.free_contact_band_hz is None:
        touches = np.zeros(speed.shape, dtype=bool)
    else:
        touches = _in(speed, *t.free_contact_band_hz)
    return {
        "no_rub": ~touches,
        "partial_rub": touches & ~forward,
        "forward_whirl": forward,
        "backward_rolling": rolling,
        "backward_slipping": slipping,
    }

"""The model's own transitions of a rig, as data: what :mod:`rubexp.sim.model_transitions`
finds by following the simulator's steady branches along the speed.

The paper's criteria (:func:`rubexp.theory.transitions`) approximate the full model - rotor,
flexible stator, contact, Coulomb friction, unbalance - by its steady full rub without
eccentricity; the model's own transitions are the full model's, located numerically, each
with its numerical error. This module holds only the result type (theory imports nothing
but the rig); the numbers come from the simulator.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["ModelEdge", "ModelTransitions", "MODEL_CRITERION"]

#: The ``criterion`` of the model's transitions in :meth:`ModelTransitions.to_dict`.
MODEL_CRITERION = "model"


@dataclass(frozen=True)
class ModelEdge:
    """One located transition: ``value_hz`` within ``error_hz``, its final bracket, what the
    motion became beyond it, and whether the settling limited it."""

    value_hz: float
    error_hz: float
    bracket_hz: tuple[float, float]
    became: str
    settling_limited: bool


@dataclass(frozen=True)
class ModelTransitions:
    """The model's transitions of one rig (Hz; None where the model has none).

    ``to_dict()`` has the keys of :meth:`rubexp.theory.Transitions.to_dict` (the paper's
    criteria-only ones None), plus ``error_hz`` (per key: a number, or ``[low, high]`` for a
    band), ``edges`` (each located edge: bracket, what followed, settling-limited),
    ``settings``, ``settle_s`` and ``cpu_s``.
    """

    rig_name: str
    backward_rolling_from_hz: float | None = None
    backward_rolling_to_hz: float | None = None
    backward_slipping_from_hz: float | None = None
    backward_slipping_whirl_hz: float | None = None
    omega_slip_hz: float | None = None
    rolling_down_to_hz: float | None = None
    free_contact_band_hz: tuple[float, float | None] | None = None
    forward_whirl_bands_hz: tuple[tuple[float, float | None], ...] = ()
    rolling_whirl_bands_hz: tuple[tuple[float, float | None], ...] = ()
    error_hz: dict[str, Any] = field(default_factory=dict)
    edges: dict[str, ModelEdge] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    settle_s: float = math.nan
    top_hz: float = math.nan
    cpu_s: float = math.nan

    @property
    def w_rs_plus_hz(self) -> float | None:
        """Size of the slipping whirl (the key the measured whirl lock is compared under)."""
        w = self.backward_slipping_whirl_hz
        return None if w is None else abs(w)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict with the theory's transition keys (see the class notes)."""
        def band(b: tuple[float, float | None] | None) -> list[float | None] | None:
            return None if b is None else [b[0], b[1]]

        from dataclasses import fields

        from rubexp.theory.regimes import Transitions

        # every key of the paper's transitions (None where the model has no such quantity)
        out: dict[str, Any] = {f.name: None for f in fields(Transitions)}
        out["dry_whip_whirl_hz"] = None
        out.update({
            "rig_name": self.rig_name, "criterion": MODEL_CRITERION,
            "w_rs_plus_hz": self.w_rs_plus_hz, "w_rs_minus_hz": None,
            "positive_normal_force_whirl_bands_hz": None,
            "rolling_whirl_bands_hz": [band(b) for b in self.rolling_whirl_bands_hz],
            "backward_rolling_from_hz": self.backward_rolling_from_hz,
            "backward_rolling_to_hz": self.backward_rolling_to_hz,
            "backward_slipping_from_hz": self.backward_slipping_from_hz,
            "backward_slipping_whirl_hz": self.backward_slipping_whirl_hz,
            "omega_slip_hz": self.omega_slip_hz,
            "backward_slipping_to_hz": self.omega_slip_hz,
            "rolling_down_to_hz": self.rolling_down_to_hz,
            "forward_whirl_bands_hz": [band(b) for b in self.forward_whirl_bands_hz],
            "free_contact_band_hz": band(self.free_contact_band_hz),
            "slipping_whirl_friction_hz": None, "friction_backward_slipping_from_hz": None,
            "friction_rolling_down_to_hz": None, "criteria_disagree": [],
            "dry_whip_whirl_hz": None,
            "error_hz": dict(self.error_hz),
            "edges": {k: {**asdict(e), "bracket_hz": list(e.bracket_hz)}
                      for k, e in self.edges.items()},
            "settings": dict(self.settings), "settle_s": self.settle_s,
            "top_hz": self.top_hz, "cpu_s": self.cpu_s,
        })
        return out

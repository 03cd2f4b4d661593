"""The theory of Choi (1994): steady full annular rub, regimes against speed, eccentricity.

Vectorised over numpy arrays of signed whirl speed and rotor speed (Hz); SI units inside.
Imports nothing else of rubexp except :mod:`rubexp.rig` and :mod:`rubexp._validate`.

Modules: :mod:`~rubexp.theory.stiffness` (dynamic stiffness, receptance, crossings),
:mod:`~rubexp.theory.steady` (Eq. 4-7), :mod:`~rubexp.theory.eccentric` (Eq. 11-12),
:mod:`~rubexp.theory.synchronous` (forward synchronous whirl with eccentricity),
:mod:`~rubexp.theory.stability`, :mod:`~rubexp.theory.jeffcott` (free rotor),
:mod:`~rubexp.theory.regimes` (transition speeds, regimes against speed),
the type of the model's own transitions, which :mod:`rubexp.sim.model_transitions`
computes (:mod:`~rubexp.theory.model`),
:mod:`~rubexp.theory.runout` (runouts and force of full rub at a given whirl, slipping).
"""

from rubexp.theory.eccentric import (
    EccentricBand,
    EccentricRub,
    eccentric_band,
    eccentric_rub,
    normal_force_band,
    omega_slip_hz,
    runout_band,
)
from rubexp.theory.jeffcott import free_contact_band_hz, jeffcott_response
from rubexp.theory.model import ModelEdge, ModelTransitions
from rubexp.theory.regimes import (
    CRITERIA,
    REGIME_NAMES,
    Transitions,
    regimes_at,
    rolling_bands_hz,
    transitions,
)
from rubexp.theory.runout import (
    RubRunout,
    contact_1x_m,
    friction_limited_slipping,
    paper_slipping,
    runouts_at_whirl,
    slipping_runout_json,
)
from rubexp.theory.stability import (
    Stability,
    full_rub_stability,
    rolling_stability,
    sliding_stability,
)
from rubexp.theory.steady import (
    FullRub,
    dry_whip_whirl_hz,
    full_rub,
    normal_force_bands_hz,
    rolling_whirl_hz,
    slipping_whirl_friction_hz,
)
from rubexp.theory.stiffness import (
    DynamicStiffness,
    crossing_frequencies,
    dynamic_stiffness,
    receptance,
    receptance_crossings_hz,
)
from rubexp.theory.synchronous import SynchronousRub, synchronous_full_rub

__all__ = [
    "CRITERIA",
    "REGIME_NAMES",
    "DynamicStiffness",
    "EccentricBand",
    "EccentricRub",
    "FullRub",
    "ModelEdge",
    "ModelTransitions",
    "RubRunout",
    "Stability",
    "SynchronousRub",
    "Transitions",
    "contact_1x_m",
    "crossing_frequencies",
    "dry_whip_whirl_hz",
    "dynamic_stiffness",
    "eccentric_band",
    "eccentric_rub",
    "free_contact_band_hz",
    "friction_limited_slipping",
    "full_rub",
    "full_rub_stability",
    "jeffcott_response",
    "normal_force_band",
    "normal_force_bands_hz",
    "omega_slip_hz",
    "paper_slipping",
    "receptance",
    "receptance_crossings_hz",
    "regimes_at",
    "rolling_bands_hz",
    "rolling_stability",
    "rolling_whirl_hz",
    "runout_band",
    "runouts_at_whirl",
    "sliding_stability",
    "slipping_runout_json",
    "slipping_whirl_friction_hz",
    "synchronous_full_rub",
    "transitions",
]

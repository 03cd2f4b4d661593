"""The simulator's true motion: what the dynamics produce and the sensor chain measures."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["Motion"]


@dataclass(frozen=True, eq=False)
class Motion:
    """True motion of rotor and stator, sampled uniformly at ``sample_rate_hz``.

    Displacements are complex, ``z = x + i y`` from the bearing centre O, in the frame where the
    rotor spins counter-clockwise (x towards y), SI units. The sensor chain maps this frame to
    the probes with the rig's ``spin``.

    Attributes
    ----------
    sample_rate_hz : float
        Output sample rate of the integrator (uniform samples; ``time_s[k] = t0 + k / fs``).
    time_s : ndarray, shape (n,)
    rotor_m, stator_m : complex ndarray, shape (n,)
        Rotor and stator centre positions.
    rotor_velocity_m_s, stator_velocity_m_s, stator_acceleration_m_s2 : complex ndarray
    shaft_angle_rad : ndarray
        Shaft rotation angle (integral of the spin speed), unwrapped.
    speed_hz : ndarray
        Rotor spin speed.
    normal_force_n, tangential_force_n : ndarray
        Contact forces (normal >= 0; tangential signed, positive in the spin direction on the
        stator, i.e. ``F_stator = (N + i T) n`` with ``n`` the unit vector from stator to rotor).
    slip_velocity_m_s : ndarray
        ``a Omega + `` tangential relative velocity of the centres (0 while rolling).
    in_contact : bool ndarray
    regime : int8 ndarray
        True regime per sample, codes into :data:`rubexp.record.REGIMES`.
    whirl_hz : ndarray
        True local whirl frequency of the relative orbit, signed (negative backward).
    attrs : dict
        Scalars: ``eccentricity_m``, ``eccentricity_phase_rad``, ``friction_coefficient``,
        ``contact_stiffness_n_m`` and whatever else the model used.
    """

    sample_rate_hz: float
    time_s: np.ndarray
    rotor_m: np.ndarray
    stator_m: np.ndarray
    rotor_velocity_m_s: np.ndarray
    stator_velocity_m_s: np.ndarray
    stator_acceleration_m_s2: np.ndarray
    shaft_angle_rad: np.ndarray
    speed_hz: np.ndarray
    normal_force_n: np.ndarray
    tangential_force_n: np.ndarray
    slip_velocity_m_s: np.ndarray
    in_contact: np.ndarray
    regime: np.ndarray
    whirl_hz: np.ndarray
    attrs: dict[str, Any] = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        return int(self.time_s.shape[0])

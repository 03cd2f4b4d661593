"""Simulation state (to chain runs, as stepped sweeps do) and triggers (taps on the rotor)."""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from rubexp._validate import SettingsError, check_number, validate_type
from rubexp.rig import Rig

__all__ = ["SimState", "Trigger", "full_rub_state"]


def _dyn(k: float, m: float, c: float, w: float) -> complex:
    return complex(k - m * w * w, c * w)


def full_rub_state(rig: Rig, whirl_rad_s: float, *, stator_present: bool = True
                   ) -> tuple[complex, complex, complex, complex, float]:
    """Steady full annular rub without eccentricity at whirl ``whirl_rad_s`` (contact on +x).

    Returns ``(z_r, v_r, z_s, v_s, N)``: the paper's Eq. 4-6, ``F = -C D_r D_s / D_rs``,
    ``Z_s = F / D_s``, ``Z_r = Z_s + C``, velocities ``i w Z``; ``N = Re F`` (force on the
    stator at the contact).
    """
    w = whirl_rad_s
    d_r = _dyn(rig.rotor_stiffness_n_m, rig.rotor_mass_kg, rig.rotor_damping_ns_m, w)
    if stator_present:
        d_s = _dyn(rig.stator_stiffness_n_m, rig.stator_mass_kg, rig.stator_damping_ns_m, w)
        f = -rig.clearance_m * d_r * d_s / (d_r + d_s)
        z_s = f / d_s
    else:
        f = -rig.clearance_m * d_r
        z_s = 0j
    z_r = z_s + rig.clearance_m
    return z_r, 1j * w * z_r, z_s, 1j * w * z_s, f.real


def _fallback_whirl_rad_s(rig: Rig, stator_present: bool, mu: float | None) -> float:
    if not stator_present:
        return -2 * rig.rotor_omega_rad_s
    if mu is not None:
        from rubexp.theory import dry_whip_whirl_hz

        whip = dry_whip_whirl_hz(rig, mu)
        if whip is not None and math.isfinite(whip):
            return 2 * math.pi * whip
    return -math.sqrt((rig.rotor_stiffness_n_m + rig.stator_stiffness_n_m)
                      / (rig.rotor_mass_kg + rig.stator_mass_kg))


@dataclass(frozen=True)
class SimState:
    """The end state of one simulation, used to start the next.

    Attributes
    ----------
    rotor_m, rotor_velocity_m_s, stator_m, stator_velocity_m_s : complex
        Centre positions (m) and velocities (m/s), ``z = x + i y``, spin counter-clockwise.
    shaft_angle_rad : float
        Shaft angle (unwrapped).
    time_s : float
        Simulated time accumulated over chained runs (book-keeping; profiles use each run's
        own clock).
    """

    rotor_m: complex = 0j
    rotor_velocity_m_s: complex = 0j
    stator_m: complex = 0j
    stator_velocity_m_s: complex = 0j
    shaft_angle_rad: float = 0.0
    time_s: float = 0.0

    def __post_init__(self) -> None:
        for f in ("rotor_m", "rotor_velocity_m_s", "stator_m", "stator_velocity_m_s"):
            v = getattr(self, f)
            validate_type(v, (complex, float, int, np.number), f, error=SettingsError)
            if not cmath.isfinite(complex(v)):
                raise SettingsError(f"not finite: {v!r}", field=f"SimState.{f}")
            object.__setattr__(self, f, complex(v))
        for f in ("shaft_angle_rad", "time_s"):
            object.__setattr__(self, f, check_number(getattr(self, f), f"SimState.{f}",
                                                     error=SettingsError))

    @classmethod
    def at_rest(cls) -> SimState:
        """Rotor and stator centred and at rest."""
        return cls()

    @classmethod
    def backward_whirl(cls, rig: Rig, speed_hz: float, *, stator_present: bool = True,
                       friction_coefficient: float | None = None) -> SimState:
        """A contact state that starts backward whirl, like an experimenter's tap.

        The steady full-rub state (no eccentricity) at the rolling whirl ``-a Omega / C`` when
        it pushes (``N > 0``) and needs no more friction than ``mu`` (the rig's unless given);
        otherwise the one at the dry-whip whirl (:func:`rubexp.theory.dry_whip_whirl_hz`,
        else ``-w_rs+``; ``-2 w_r`` without a stator). The motion then settles into whatever
        backward state the rig supports, or leaves contact.
        """
        f = check_number(speed_hz, "speed_hz", error=SettingsError, nonnegative=True)
        mu = rig.friction_coefficient if friction_coefficient is None else friction_coefficient
        w = -2 * math.pi * rig.contact_radius_m * f / rig.clearance_m
        state = full_rub_state(rig, w, stator_present=stator_present)
        z_r, v_r, z_s, v_s, n = state
        f_stator = (z_s * _dyn(rig.stator_stiffness_n_m, rig.stator_mass_kg,
                               rig.stator_damping_ns_m, w)) if stator_present else 0j
        needs = abs(f_stator.imag / n) if (stator_present and n > 0) else 0.0
        if n <= 0.0 or (mu is not None and needs > mu):
            w = _fallback_whirl_rad_s(rig, stator_present, mu)
            state = full_rub_state(rig, w, stator_present=stator_present)
        z_r, v_r, z_s, v_s, _ = state
        return cls(z_r, v_r, z_s, v_s)

    def rotated(self, angle_rad: float) -> SimState:
        """The same state turned by ``angle_rad`` about the bearing centre (shaft angle kept)."""
        q = cmath.exp(1j * angle_rad)
        return SimState(self.rotor_m * q, self.rotor_velocity_m_s * q, self.stator_m * q,
                        self.stator_velocity_m_s * q, self.shaft_angle_rad, self.time_s)

    def as_vector(self) -> np.ndarray:
        """The kernel's state vector (8 reals)."""
        return np.array([self.rotor_m.real, self.rotor_m.imag, self.rotor_velocity_m_s.real,
                         self.rotor_velocity_m_s.imag, self.stator_m.real, self.stator_m.imag,
                         self.stator_velocity_m_s.real, self.stator_velocity_m_s.imag])

    @classmethod
    def from_vector(cls, y: np.ndarray, shaft_angle_rad: float, time_s: float) -> SimState:
        """Inverse of :meth:`as_vector`."""
        return cls(complex(y[0], y[1]), complex(y[2], y[3]), complex(y[4], y[5]),
                   complex(y[6], y[7]), float(shaft_angle_rad), float(time_s))


@dataclass(frozen=True)
class Trigger:
    """A tap on the rotor at ``time_s`` (the run's clock: 0 at the end of settling).

    Parameters
    ----------
    time_s : float
        When it acts (may be negative: during settling).
    impulse_n_s : complex
        Impulse on the rotor, ``x + i y`` (N s): the rotor velocity jumps by ``impulse / M_r``.
    backward_whirl : bool
        If True, the rotor and stator are put into :meth:`SimState.backward_whirl` at the
        speed of that instant, turned to the current direction of the relative orbit.
    """

    time_s: float
    impulse_n_s: complex = 0j
    backward_whirl: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "time_s", check_number(self.time_s, "Trigger.time_s",
                                                        error=SettingsError))
        validate_type(self.impulse_n_s, (complex, float, int), "Trigger.impulse_n_s",
                      error=SettingsError)
        if not cmath.isfinite(complex(self.impulse_n_s)):
            raise SettingsError("not finite", field="Trigger.impulse_n_s")
        object.__setattr__(self, "impulse_n_s", complex(self.impulse_n_s))
        validate_type(self.backward_whirl, bool, "Trigger.backward_whirl", error=SettingsError)

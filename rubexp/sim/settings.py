"""Settings of the contact model and of the integrator, validated, with benchmarked defaults.

The defaults come from ``rubexp bench sim`` (:mod:`rubexp.bench.sim`): adaptive
Dormand-Prince 5(4) at ``rtol = 1e-7`` in a compiled kernel, penalty contact
``k_c = 1e7 N/m`` and the stabilised stick-slip friction law (no regularisation bias).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from rubexp._validate import SettingsError, check_number, check_option

__all__ = ["ContactSettings", "IntegratorSettings", "SimSettings"]

FrictionModel = Literal["stick_slip", "regularised"]
Method = Literal["dopri5", "rk4"]


@dataclass(frozen=True)
class ContactSettings:
    """The contact law.

    Parameters
    ----------
    contact_stiffness_n_m : float
        Penalty stiffness ``k_c``. Penetration is ``N / k_c``: with 1e7 N/m it stays below
        0.5 % of C in continuous contact on the paper's rigs (N <= ~20 N; measured <= 0.45 %)
        and below 2.5 % of C at partial-rub impacts (N peaks ~200 N; measured <= 1.9 %; 3.9 %
        at one regime change of the case-2 sample); the rolling whirl is
        ``-a Omega / (C + N / k_c)``, within 0.2 % of ``-a Omega / C`` up to 13 Hz on case 1.
        A simulation warns beyond a few % of C and refuses a whole clearance
        (:mod:`rubexp.sim.penetration`).
    contact_damping_ratio : float
        Damping of the contact mode, ``c_c = 2 zeta_c sqrt(k_c m_rs)`` with
        ``1/m_rs = 1/M_r + 1/M_s``; sets the energy lost per impact in partial rub.
    friction_model : {"stick_slip", "regularised"}
        ``"stick_slip"`` (default): the tangential force that holds the slip velocity at zero,
        relaxing as ``dv/dt = -v / stick_relaxation_s``, clipped to ``mu N`` (rolling has no
        bias). ``"regularised"``: ``mu N v / sqrt(v^2 + v_eps^2)`` (biased; for comparison).
    stick_relaxation_s : float
        Relaxation time ``tau`` of the stick constraint (drift correction only: a steady
        rolling state is exact for any ``tau``).
    slip_regularisation_m_s : float
        ``v_eps`` of the regularised law.
    """

    contact_stiffness_n_m: float = 1e7
    contact_damping_ratio: float = 0.2
    friction_model: FrictionModel = "stick_slip"
    stick_relaxation_s: float = 5e-4
    slip_regularisation_m_s: float = 1e-3

    def __post_init__(self) -> None:
        check_number(self.contact_stiffness_n_m, "contact_stiffness_n_m", error=SettingsError,
                     positive=True)
        check_number(self.contact_damping_ratio, "contact_damping_ratio",
                     error=SettingsError, nonnegative=True, maximum=10.0)
        check_option(self.friction_model, ("stick_slip", "regularised"), "friction_model",
                     error=SettingsError)
        check_number(self.stick_relaxation_s, "stick_relaxation_s", error=SettingsError,
                     positive=True)
        check_number(self.slip_regularisation_m_s, "slip_regularisation_m_s",
                     error=SettingsError, positive=True)


@dataclass(frozen=True)
class IntegratorSettings:
    """The time integrator.

    Parameters
    ----------
    method : {"dopri5", "rk4"}
        ``"dopri5"`` (default): adaptive Dormand-Prince 5(4) with error control;
        ``"rk4"``: classical fixed-step RK4 (no error control; for the benchmark).
    rtol : float
        Relative tolerance of ``dopri5``; absolute tolerances are ``rtol * L`` on positions and
        ``rtol * L * w_ref`` on velocities (``L = C``, or ``2 e`` when smaller; ``w_ref`` the
        fastest of the natural frequencies and the rolling whirl at the top speed).
    step_s : float
        Fixed step of ``rk4``; first step of ``dopri5``.
    max_step_s : float
        Largest step of ``dopri5`` (steps also land on every output sample).
    divergence_clearances : float
        The run fails with a SettingsError when ``|z_r - z_s|`` exceeds this many clearances
        (a penetrating, diverging solution: contact stiffness or step too coarse).
    """

    method: Method = "dopri5"
    rtol: float = 1e-7
    step_s: float = 2e-5
    max_step_s: float = 1e-3
    divergence_clearances: float = 3.0

    def __post_init__(self) -> None:
        check_option(self.method, ("dopri5", "rk4"), "method", error=SettingsError)
        check_number(self.rtol, "rtol", error=SettingsError, positive=True, maximum=1e-2)
        check_number(self.step_s, "step_s", error=SettingsError, positive=True, maximum=1e-2)
        check_number(self.max_step_s, "max_step_s", error=SettingsError, positive=True)
        check_number(self.divergence_clearances, "divergence_clearances",
                     error=SettingsError, minimum=1.0)


@dataclass(frozen=True)
class SupportSettings:
    """The rotor's supports as a lab rig has them: stiffer along one axis than the other.

    Parameters
    ----------
    stiffness_ratio_y : float
        ``K_y / K_x`` of the rotor's supports. rig.toml's rotor natural frequency is taken as
        the geometric mean of the two axes' (``K_x K_y = K_r^2``), as a user who measured
        both would enter it; 1 is an isotropic rotor.
    """

    stiffness_ratio_y: float = 1.0

    def __post_init__(self) -> None:
        check_number(self.stiffness_ratio_y, "stiffness_ratio_y", error=SettingsError,
                     minimum=0.25, maximum=4.0)

    def rotor_stiffness_n_m(self, stiffness_n_m: float) -> tuple[float, float]:
        """``(K_x, K_y)`` of a rotor whose geometric-mean stiffness is ``stiffness_n_m``."""
        root = math.sqrt(self.stiffness_ratio_y)
        return stiffness_n_m / root, stiffness_n_m * root


@dataclass(frozen=True)
class SimSettings:
    """The settings of :func:`rubexp.sim.dynamics.simulate_motion`."""

    contact: ContactSettings = field(default_factory=ContactSettings)
    integrator: IntegratorSettings = field(default_factory=IntegratorSettings)
    supports: SupportSettings = field(default_factory=SupportSettings)

    def __post_init__(self) -> None:
        if not isinstance(self.supports, SupportSettings):
            raise SettingsError(f"got {type(self.supports).__name__}", field="supports",
                                expected="SupportSettings")
        if not isinstance(self.contact, ContactSettings):
            raise SettingsError(f"got {type(self.contact).__name__}", field="contact",
                                expected="ContactSettings")
        if not isinstance(self.integrator, IntegratorSettings):
            raise SettingsError(f"got {type(self.integrator).__name__}", field="integrator",
                                expected="IntegratorSettings")

    @classmethod
    def coerce(cls, settings: object) -> SimSettings:
        """Accept None, a SimSettings, a ContactSettings, an IntegratorSettings or a
        SupportSettings."""
        if settings is None:
            return cls()
        if isinstance(settings, SimSettings):
            return settings
        if isinstance(settings, ContactSettings):
            return cls(contact=settings)
        if isinstance(settings, IntegratorSettings):
            return cls(integrator=settings)
        if isinstance(settings, SupportSettings):
            return cls(supports=settings)
        raise SettingsError(f"got {type(settings).__name__}", field="settings",
                            expected="None, SimSettings, ContactSettings, IntegratorSettings "
                                     "or SupportSettings")

"""Time-domain rotor/stator rub: the paper's Eq. 1-2 with penalty contact and Coulomb friction.

Rotor and stator are 2-D damped oscillators (complex coordinates, spin counter-clockwise); the
rotor carries an unbalance ``M_r e`` at phase ``beta`` to the shaft angle and touches the
stator across the radial clearance ``C`` with its contact radius ``a``. Contact is a penalty
normal force; friction opposes the true slip velocity ``a Omega + Im(conj(n) d')`` with a
stabilised stick-slip law that is exact in rolling (see :mod:`rubexp.sim._kernel`). Under a
speed ramp the tangential unbalance term ``i M_r e Omega' exp(i(phi - beta))`` is included.

The kernel is compiled with numba (adaptive Dormand-Prince 5(4) by default); the choice and
the defaults come from ``rubexp bench sim``.

Clock: each call runs its own clock ``t``: settling on ``[-settle_s, 0)``, the returned motion
on ``[0, duration_s)`` (``time_s[k] = k / output_rate_hz``). The speed profile and triggers
are read on that clock (so a ramp from ``t0_s = 0`` settles at its start speed).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from rubexp._validate import RubexpError, SettingsError, check_number, validate_type
from rubexp.rig import Rig, load_rig
from rubexp.sim.labels import DEFAULT_WINDOW_S, label_regimes
from rubexp.sim.motion import Motion
from rubexp.sim.profiles import SpeedProfile
from rubexp.sim.settings import ContactSettings, IntegratorSettings, SimSettings, SupportSettings
from rubexp.sim.state import SimState, Trigger

__all__ = ["SimState", "Trigger", "ContactSettings", "IntegratorSettings", "SimSettings",
           "SupportSettings",
           "SimModel", "build_model", "simulate_motion", "kernel"]


def kernel() -> ModuleType:
    """The compiled kernel module (imports numba on first use)."""
    try:
        from rubexp.sim import _kernel
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise RubexpError(
            f"the simulator needs numba ({exc})", field="numba",
            expected="`pip install numba` (a dependency of rubexp.sim)") from exc
    return _kernel


@dataclass(frozen=True, eq=False)
class SimModel:
    """The arrays the kernel integrates: parameters, speed knots and tolerances.

    Attributes
    ----------
    params : ndarray
        Kernel parameter vector (indices ``P_*`` of :mod:`rubexp.sim._kernel`).
    knot_times_s, knot_speeds_hz, knot_revolutions : ndarray
        The speed profile's knots (:attr:`SpeedProfile.knots`).
    atol : ndarray, shape (8,)
        Absolute tolerances per state component.
    rtol, step_s, max_step_s, divergence_m : float
    method : int
        0 dopri5, 1 rk4.
    contact_damping_ns_m : float
    """

    params: np.ndarray
    knot_times_s: np.ndarray
    knot_speeds_hz: np.ndarray
    knot_revolutions: np.ndarray
    atol: np.ndarray
    rtol: float
    step_s: float
    max_step_s: float
    divergence_m: float
    method: int
    contact_damping_ns_m: float

    def revolutions(self, t_s: np.ndarray) -> np.ndarray:
        """Revolutions since the first knot at ``t_s`` (the kernel's shaft angle / 2 pi)."""
        t, f, rev = self.knot_times_s, self.knot_speeds_hz, self.knot_revolutions
        j = np.clip(np.searchsorted(t, t_s, side="right") - 1, 0, len(t) - 1)
        dt = t_s - t[j]
        slope = np.zeros_like(f)
        if len(t) > 1:
            slope[:-1] = np.diff(f) / np.diff(t)
        s = np.where((t_s < t[0]) | (j == len(t) - 1), 0.0, slope[j])
        return rev[j] + f[j] * dt + 0.5 * s * dt**2


def build_model(rig: Rig, profile: SpeedProfile, *, friction_coefficient: float,
                eccentricity_m: float, eccentricity_phase_rad: float, stator_present: bool,
                settings: SimSettings, shaft_angle_offset_rad: float = 0.0) -> SimModel:
    """Assemble the kernel arrays (also used by the benchmark's scipy references)."""
    k = kernel()
    c, integ = settings.contact, settings.integrator
    m_rs = (1.0 / (1.0 / rig.rotor_mass_kg + 1.0 / rig.stator_mass_kg) if stator_present
            else rig.rotor_mass_kg)
    c_c = 2.0 * c.contact_damping_ratio * math.sqrt(c.contact_stiffness_n_m * m_rs)
    p = np.zeros(k.N_PARAMS)
    p[k.P_MR], p[k.P_CR] = rig.rotor_mass_kg, rig.rotor_damping_ns_m
    p[k.P_KR], p[k.P_KRY] = settings.supports.rotor_stiffness_n_m(rig.rotor_stiffness_n_m)
    p[k.P_MS], p[k.P_CS], p[k.P_KS] = (rig.stator_mass_kg, rig.stator_damping_ns_m,
                                       rig.stator_stiffness_n_m)
    # stator-free: the stator (and with it the contact ring) is removed, nothing to touch
    p[k.P_CLEAR] = rig.clearance_m if stator_present else math.inf
    p[k.P_RADIUS] = rig.contact_radius_m
    p[k.P_ECC], p[k.P_BETA], p[k.P_MU] = eccentricity_m, eccentricity_phase_rad, \
        friction_coefficient
    p[k.P_KC], p[k.P_CC] = c.contact_stiffness_n_m, c_c
    p[k.P_TAU], p[k.P_VEPS] = c.stick_relaxation_s, c.slip_regularisation_m_s
    p[k.P_MODE] = 0.0 if c.friction_model == "stick_slip" else 1.0
    p[k.P_STATOR] = 1.0 if stator_present else 0.0
    p[k.P_PHI0] = shaft_angle_offset_rad
    w_ref = max(rig.rotor_omega_rad_s, rig.stator_omega_rad_s,
                2 * math.pi * profile.max_speed_hz * rig.contact_radius_m / rig.clearance_m)
    # position scale: C, or 2 e when smaller (a stator-free rotor with the ring opened wide)
    scale_m = rig.clearance_m if eccentricity_m <= 0 else min(rig.clearance_m,
                                                              2 * eccentricity_m)
    atol_pos = integ.rtol * scale_m
    atol = np.array([atol_pos, atol_pos, atol_pos * w_ref, atol_pos * w_ref] * 2)
    kt, kf, krev = profile.knots
    # the divergence guard: a few clearances with a stator; without one, a few times the free
    # rotor's resonance amplitude 2 e / eta (there is no ring to stop it)
    reach_m = (rig.clearance_m if stator_present
               else max(rig.clearance_m, 2 * eccentricity_m / max(rig.rotor_loss_factor, 1e-3)))
    return SimModel(p, kt, kf, krev, atol, integ.rtol, integ.step_s, integ.max_step_s,
                    integ.divergence_clearances * reach_m,
                    0 if integ.method == "dopri5" else 1, c_c)


def _integrate(model: SimModel, y: np.ndarray, t0: float, t1: float, out_t: np.ndarray,
               h: float) -> tuple[np.ndarray, np.ndarray, int, int, float]:
    k = kernel()
    y_end, y_out, n_steps, n_rej, h_last, status = k.integrate(
        model.method, y, t0, t1, out_t, model.params, model.knot_times_s,
        model.knot_speeds_hz, model.knot_revolutions, model.rtol, model.atol, h,
        model.max_step_s, model.divergence_m)
    if status == 2 and model.params[k.P_STATOR] > 0.5 and np.isfinite(y_end[:6]).all():
        # with a stator, a finite state beyond the limit is the rotor deep in the stator
        from rubexp.sim.penetration import Penetration, check_penetration

        c = float(model.params[k.P_CLEAR])
        frac = math.hypot(y_end[0] - y_end[4], y_end[1] - y_end[5]) / c - 1.0
        try:
            check_penetration(Penetration(frac * c, frac, math.nan),
                              contact_stiffness_n_m=float(model.params[k.P_KC]),
                              clearance_m=c)
        except SettingsError as exc:
            raise SettingsError(
                f"the solution diverged between t = {t0:.6g} s and {t1:.6g} s: {exc.problem}; "
                "the stiffness is a lower bound (measured where the integration stopped)",
                field=exc.field, expected=f"{exc.expected}, or a smaller step or tolerance"
            ) from None
    if status != 0:
        problem = ("step size underflow" if status == 1 else
                   "the solution diverged (|z_r - z_s| beyond the divergence limit)")
        raise SettingsError(f"{problem} between t = {t0:.6g} s and {t1:.6g} s",
                            field="simulate_motion",
                            expected="a stiffer contact, a smaller step or tolerance")
    return y_end, y_out, n_steps, n_rej, h_last


def _apply_trigger(trig: Trigger, y: np.ndarray, t: float, rig: Rig, profile: SpeedProfile,
                   stator_present: bool) -> np.ndarray:
    y = y.copy()
    if trig.backward_whirl:
        d = complex(y[0] - y[4], y[1] - y[5])
        angle = math.atan2(d.imag, d.real) if abs(d) > 0 else 0.0
        kick = SimState.backward_whirl(rig, float(profile.speed_hz(t)),
                                       stator_present=stator_present).rotated(angle)
        y = kick.as_vector()
    y[2] += trig.impulse_n_s.real / rig.rotor_mass_kg
    y[3] += trig.impulse_n_s.imag / rig.rotor_mass_kg
    if not stator_present:
        y[4:] = 0.0
    return y


def simulate_motion(
    rig: Rig | str,
    profile: SpeedProfile,
    duration_s: float,
    *,
    output_rate_hz: float = 10000.0,
    eccentricity_phase_rad: float = 0.0,
    stator_present: bool = True,
    initial_state: SimState | None = None,
    triggers: Sequence[Trigger] = (),
    settle_s: float = 0.0,
    friction_coefficient: float | None = None,
    settings: SimSettings | ContactSettings | IntegratorSettings | SupportSettings | None = None,
    label_window_s: float = DEFAULT_WINDOW_S,
) -> tuple[Motion, SimState]:
    """Simulate rotor/stator motion with rub.

    Parameters
    ----------
    rig : Rig or str
        The rig (or anything :func:`rubexp.rig.load_rig` accepts). Its ``eccentricity_m``
        (0 when unknown) and ``friction_coefficient`` are used.
    profile : SpeedProfile
        Spin speed on the run's clock (0 at the end of settling).
    duration_s : float
        Length of the returned motion.
    output_rate_hz : float
        Sample rate of the returned motion (the integrator lands on every sample).
    eccentricity_phase_rad : float
        Phase ``beta`` of the unbalance behind the shaft angle.
    stator_present : bool
        False for a stator-free run: the stator is removed, so the rotor whirls free (no
        contact whatever its runout), as in the paper's eccentricity runs.
    initial_state : SimState, optional
        Where to start (default at rest); chain runs with the returned final state.
    triggers : sequence of Trigger
        Taps on the rotor (impulses or kicks into backward whirl).
    settle_s : float
        Time integrated before the returned window (not returned).
    friction_coefficient : float, optional
        Coulomb coefficient ``mu`` (default: the rig's).
    settings : SimSettings, ContactSettings, IntegratorSettings or SupportSettings, optional
        Contact law, integrator (benchmarked defaults) and the rotor supports' anisotropy.
    label_window_s : float
        Window of the regime and whirl labels (:mod:`rubexp.sim.labels`).

    Returns
    -------
    motion : Motion
        The sampled motion with contact state and truth labels.
    final_state : SimState
        The state at ``t = duration_s``.

    Raises
    ------
    SettingsError
        On bad arguments, an unknown friction coefficient, a failed integration, or a contact
        that lets the rotor a whole clearance into the stator (field
        ``contact_stiffness_n_m``, see :mod:`rubexp.sim.penetration`).

    Warns
    -----
    PenetrationWarning
        When the contact lets the rotor more than a few % of C into the stator
        (:mod:`rubexp.sim.penetration`; the measures are in ``motion.attrs``
        ``max_penetration_fraction_c`` and ``window_penetration_fraction_c``, stored with
        each record's truth).
    """
    rig = load_rig(rig)
    validate_type(profile, SpeedProfile, "profile", error=SettingsError)
    duration = check_number(duration_s, "duration_s", error=SettingsError, positive=True)
    fs = check_number(output_rate_hz, "output_rate_hz", error=SettingsError, positive=True)
    beta = check_number(eccentricity_phase_rad, "eccentricity_phase_rad", error=SettingsError)
    settle = check_number(settle_s, "settle_s", error=SettingsError, nonnegative=True)
    check_number(label_window_s, "label_window_s", error=SettingsError, positive=True)
    validate_type(stator_present, bool, "stator_present", error=SettingsError)
    mu = rig.friction_coefficient if friction_coefficient is None else friction_coefficient
    if mu is None:
        raise SettingsError("no friction coefficient: the rig has none and none was given",
                            field="friction_coefficient", expected="a number >= 0")
    mu = check_number(mu, "friction_coefficient", error=SettingsError, nonnegative=True)
    state = SimState.at_rest() if initial_state is None else initial_state
    validate_type(state, SimState, "initial_state", error=SettingsError)
    trigs = sorted(triggers, key=lambda tr: tr.time_s)
    for tr in trigs:
        validate_type(tr, Trigger, "triggers", error=SettingsError)
    sim = SimSettings.coerce(settings)
    ecc = 0.0 if rig.eccentricity_m is None else rig.eccentricity_m
    n_out = int(round(duration * fs))
    if n_out < 1:
        raise SettingsError(f"duration {duration} s gives no sample at {fs} Hz",
                            field="duration_s")
    out_t = np.arange(n_out) / fs
    # shaft angle = offset + 2 pi * revolutions since the first knot; continuous from state
    model0 = build_model(rig, profile, friction_coefficient=mu, eccentricity_m=ecc,
                         eccentricity_phase_rad=beta, stator_present=stator_present,
                         settings=sim)
    offset = state.shaft_angle_rad - 2 * math.pi * float(model0.revolutions(np.array(-settle)))
    model = build_model(rig, profile, friction_coefficient=mu, eccentricity_m=ecc,
                        eccentricity_phase_rad=beta, stator_present=stator_present,
                        settings=sim, shaft_angle_offset_rad=offset)

    y = state.as_vector()
    if not stator_present:
        y[4:] = 0.0
    h = model.step_s
    t = -settle
    n_steps = n_rej = 0
    y_out = np.empty((n_out, 8))
    bounds = [tr.time_s for tr in trigs if -settle <= tr.time_s < duration] + [duration]
    pending = [tr for tr in trigs if -settle <= tr.time_s < duration]
    for t_stop in bounds:
        while pending and pending[0].time_s <= t:
            y = _apply_trigger(pending.pop(0), y, t, rig, profile, stator_present)
        if t_stop > t:
            sel = (out_t >= t) & (out_t < t_stop) if t_stop < duration else out_t >= t
            idx = np.nonzero(sel)[0]
            y, ys, ns, nr, h = _integrate(model, y, t, t_stop, out_t[idx], h)
            y_out[idx] = ys
            n_steps += ns
            n_rej += nr
            t = t_stop
    while pending:
        y = _apply_trigger(pending.pop(0), y, t, rig, profile, stator_present)

    motion = _assemble(rig, profile, model, out_t, y_out, fs, label_window_s)
    attrs = {
        "eccentricity_m": ecc, "eccentricity_phase_rad": beta, "friction_coefficient": mu,
        "contact_stiffness_n_m": sim.contact.contact_stiffness_n_m,
        "contact_damping_ns_m": model.contact_damping_ns_m,
        "friction_model": sim.contact.friction_model,
        "stick_relaxation_s": sim.contact.stick_relaxation_s,
        "integrator": sim.integrator.method, "rtol": sim.integrator.rtol,
        "n_steps": n_steps, "n_rejected_steps": n_rej, "stator_present": stator_present,
        "settle_s": settle, "label_window_s": label_window_s,
    }
    attrs.update(_penetration(motion, rig, sim.contact.contact_stiffness_n_m,
                              label_window_s))
    motion.attrs.update(attrs)
    final_angle = offset + 2 * math.pi * float(model.revolutions(np.array(duration)))
    final = SimState.from_vector(y, final_angle, state.time_s + settle + duration)
    return motion, final


def _penetration(motion: Motion, rig: Rig, contact_stiffness_n_m: float, window_s: float
                 ) -> dict[str, float]:
    """``max_penetration_m``, ``max_penetration_fraction_c`` and
    ``window_penetration_fraction_c`` of the output samples, refused or warned on by
    :func:`rubexp.sim.penetration.check_penetration`."""
    from rubexp.sim.penetration import check_penetration, measure_penetration

    pen = measure_penetration(motion.rotor_m - motion.stator_m, motion.in_contact,
                              rig.clearance_m, motion.sample_rate_hz, window_s)
    check_penetration(pen, contact_stiffness_n_m=contact_stiffness_n_m,
                      clearance_m=rig.clearance_m, stacklevel=4)
    return {"max_penetration_m": pen.max_m, "max_penetration_fraction_c": pen.max_fraction,
            "window_penetration_fraction_c": pen.sustained_fraction}


def _assemble(rig: Rig, profile: SpeedProfile, model: SimModel, out_t: np.ndarray,
              y_out: np.ndarray, fs: float, window_s: float) -> Motion:
    k = kernel()
    nn, tt, vt, om, acc = k.contact_outputs(out_t, y_out, model.params, model.knot_times_s,
                                            model.knot_speeds_hz, model.knot_revolutions)
    rotor = y_out[:, 0] + 1j * y_out[:, 1]
    stator = y_out[:, 4] + 1j * y_out[:, 5]
    in_contact = nn > 0.0
    surface = rig.contact_radius_m * om
    regime, whirl = label_regimes(rotor - stator, in_contact, vt, surface, fs, window_s)
    angle = model.params[k.P_PHI0] + 2 * math.pi * model.revolutions(out_t)
    return Motion(
        sample_rate_hz=fs, time_s=out_t, rotor_m=rotor, stator_m=stator,
        rotor_velocity_m_s=y_out[:, 2] + 1j * y_out[:, 3],
        stator_velocity_m_s=y_out[:, 6] + 1j * y_out[:, 7], stator_acceleration_m_s2=acc,
        shaft_angle_rad=angle, speed_hz=profile.speed_hz(out_t), normal_force_n=nn,
        tangential_force_n=tt, slip_velocity_m_s=vt, in_contact=in_contact, regime=regime,
        whirl_hz=whirl, attrs={},
    )

"""The generalization suite's rig box: random rigs over a physical box, simulated runs.

:func:`random_rig` draws a rig and its acquisition over the box of :data:`BOX` (log-uniform
where a range spans a decade or more, uniform otherwise); :func:`simulate_box_run` writes its
run directory with :func:`rubexp.simulate_run`; :func:`make_suite` writes ``n_rigs`` of them.
Only the simulator side: no classifier threshold is written or tuned here.

The lab box (:data:`LAB_BOX`, ``lab=True``) draws besides what lab rigs add: anisotropic
supports (``K_y / K_x`` 0.75-1, :class:`rubexp.sim.settings.SupportSettings`), the drive's
speed fluctuation (up to +-0.5 %), mains hum at 50 or 60 Hz on the vibration channels
(:data:`HUM_V` times the noise level), DAQ rates of 2.56-20 kHz, and a near-miss step: the
speed below the critical where the free 1X is 0.95-1.0 C (:func:`near_miss_hz`).

What the box fixes besides its dimensions (none is tuned on processing):

- the rotor: modal mass 0.2-1 kg (log-uniform) and natural frequency 10-18 Hz around the
  paper's two rotors (0.26-0.53 kg, 11.7-16.6 Hz), loss factor 0.02 (both of the paper's);
  the stator's loss factor 0.02-0.08 (the paper's two values); spin either way, the unbalance
  at a random phase; a 60-tooth gear;
- the acquisition's analog low-pass (order 4) at ``max(100 Hz, 1.25 x the fastest whirl the
  sweep can reach)``, rounded up to 50 Hz, so the whirl lines are inside the band, as an
  experimenter would set it; a 24-bit ADC whose ranges hold the largest motion the rig can
  make (:func:`sensor_ranges`), so nothing clips and the resolution stays below the noise.

The sweep (:func:`plan_sweep`) is chosen from the rig's theory
(:func:`rubexp.theory.transitions`, friction criterion: the simulator's Coulomb contact obeys
it) so that the regimes the rig allows occur: from below the backward-rolling band and the free
rotor's contact band (free whirl, no rub) to 15 % above the last of the slipping band's end
(``Omega_slip``), the rolling band's end, the free contact band (partial rub) and the start of
the forward-whirl band; in geometric steps (the transitions crowd at low speed) with a point of
each band on the grid. The top is capped at 2.5 times the highest natural frequency, at the
speed where steady rolling would press the rotor more than :data:`MAX_COMPLIANCE` of C into the
stator (soft contacts on small clearances), and at the 111 Hz whose gear 20 kHz samples 3 times
per tooth. Taps into backward whirl: on the run-up early in the rolling band when that band
ends below the top (the run-up then shows rolling, slipping and what follows), and at the top
before the coast-down when backward whirl can hold there; a rolling band reaching the top is
left to the coast-down, so that the run-up shows the free rotor's own regimes (no rub, partial
rub, forward whirl). Records hold at least 2.5 revolutions at the lowest speed (2 after
settling are needed). The record rate is the drawn one unless the gear needs more, 3 samples
per tooth at the top speed and the top baseline speed (``simulate_run`` refuses fewer): it is
then raised to that. Baselines: five stator-free records at 0.4-1.5 f_r, 15 % or more from the
critical speed.

Each run directory gets ``rigbox.json`` beside ``rig.toml``: the draw, the rig's true
parameters, the simulation options, the theory's transitions and the records' penetration, so
that processing can be judged later (the per-sample truth is in every record). ``rig.toml``
holds what an experimenter knows: no eccentricity and no friction coefficient (their true
values are in ``rigbox.json`` and in every record's truth).
"""

from __future__ import annotations

import json
import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.constants

from rubexp._validate import SettingsError, check_number
from rubexp.rig import Rig, rig_to_toml

__all__ = ["BOX", "LAB_BOX", "RigSpec", "SweepPlan", "random_rig", "rig_from_draw", "plan_sweep",
           "near_miss_hz", "HUM_HZ", "HUM_V",
           "sensor_ranges", "simulate_box_run", "make_suite", "SuiteRun", "MANIFEST"]

#: The box: name -> (low, high). Log-uniform when high / low >= 10 (and low > 0).
BOX: dict[str, tuple[float, float]] = {
    "mass_ratio": (0.3, 3.0),               # M_s / M_r
    "frequency_ratio": (0.5, 3.0),          # f_s / f_r
    "clearance_mm": (0.3, 2.0),             # C
    "radius_ratio": (1.5, 6.0),             # a / C
    "contact_stiffness_n_m": (1e6, 1e8),
    "friction_coefficient": (0.05, 0.5),
    "eccentricity_ratio": (0.05, 0.5),      # e / C
    "noise": (0.5, 3.0),                    # x the default sensor noise
    "sample_rate_hz": (2000.0, 20000.0),
    "record_length_s": (1.0, 8.0),
}
#: The lab box (``lab=True``): the box with what lab rigs add, and a DAQ's rates.
LAB_BOX: dict[str, tuple[float, float]] = {
    **BOX,
    "sample_rate_hz": (2560.0, 20000.0),   # a DAQ's rates
    "stiffness_ratio_y": (0.75, 1.0),       # K_y / K_x of the rotor's supports
    "speed_fluctuation": (0.0, 0.005),      # the drive's, relative
    "near_miss_ratio": (0.95, 1.0),         # the free 1X of the near-miss step, over C
}
#: Mains frequencies (one drawn per rig) and the hum each vibration channel picks up (V, times
#: the rig's noise level).
HUM_HZ = (50.0, 60.0)
HUM_V = 1e-3
#: What the box fixes around the paper's rigs (see the module notes).
ROTOR_MASS_KG = (0.2, 1.0)
ROTOR_FREQUENCY_HZ = (10.0, 18.0)
ROTOR_LOSS_FACTOR = 0.02
STATOR_LOSS_FACTOR = (0.02, 0.08)
GEAR_TEETH = 60
LOWPASS_ORDER = 4
ADC_BITS = 24
#: Samples per gear tooth the record rate must give at the top speed (simulate_run's limit).
SAMPLES_PER_TOOTH = 3.0
#: The highest speed whose gear the box's top rate samples 3 times per tooth (111 Hz).
GEAR_TOP_HZ = 20000.0 / (SAMPLES_PER_TOOTH * GEAR_TEETH)
#: The top of the sweep: at most this many times the highest natural frequency.
TOP_SPEED_FACTOR = 2.5
#: The largest steady compliance of the contact a sweep goes to, N / (k_c C) in rolling: the
#: 1-7 % met on real rigs and other simulators (issue 10). Softer is still a contact (the
#: simulator refuses only a whole clearance) but no longer a rig such processing meets.
MAX_COMPLIANCE = 0.07
#: Revolutions at the lowest speed (processing needs 2 after settling).
MIN_REVOLUTIONS = 2.5
#: Seconds of settling per step (the samples' value) and before each baseline record.
SETTLE_S = 1.0
BASELINE_SETTLE_S = 3.0
#: Baseline speeds as fractions of f_r: both sides of the critical, >= 15 % from it (five
#: records fit the Jeffcott model's four parameters with one to spare).
BASELINE_FRACTIONS = (0.4, 0.7, 0.85, 1.15, 1.5)
#: The integrator's output rate, where the analog low-pass is modelled, in cutoffs (the
#: bilinear twin matches the analog filter to 0.1 % in magnitude from 50x).
MOTION_RATE_PER_CUTOFF = 50.0
#: The integrator's relative tolerance (absolute: ``rtol C`` on positions). A light contact
#: on a stiff stator penetrates by ``N / k_c``, down to 1e-5 C (1.4 N on 8e7 N/m): the error
#: of a step must stay well below that, or the integration itself makes the rotor bounce
#: (at 1e-6 such a contact left the bore ~100 times a second, 9 % of the time, and its
#: truth said partial rub); 1e-8 gives the contact of 1e-10 exactly
#: (tests/sim/test_rigbox.py).
INTEGRATOR_RTOL = 1e-8
#: The run directory's description of itself.
MANIFEST = "rigbox.json"


def _draw(rng: np.random.Generator, lo: float, hi: float) -> float:
    if lo > 0 and hi / lo >= 10:
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    return float(rng.uniform(lo, hi))


@dataclass(frozen=True)
class RigSpec:
    """A rig drawn from the box, with the simulation options drawn with it.

    Attributes
    ----------
    rig : Rig
        The true rig (eccentricity and friction coefficient included); its ``lowpass_hz`` is
        set by :func:`plan_sweep`'s fastest whirl.
    draw : dict
        Every drawn value, by the names of :data:`BOX` plus the fixed-around-the-paper ones.
    contact_stiffness_n_m, noise, sample_rate_hz, record_length_s : float
        The drawn simulation options (the rate before the gear's limit is applied).
    eccentricity_phase_rad : float
    """

    rig: Rig
    draw: dict[str, Any]
    contact_stiffness_n_m: float
    noise: float
    sample_rate_hz: float
    record_length_s: float
    eccentricity_phase_rad: float


def random_rig(rng: np.random.Generator, name: str = "box-rig", *, lab: bool = False
               ) -> RigSpec:
    """Draw a rig and its simulation options over :data:`BOX` (``lab``: :data:`LAB_BOX`,
    and a mains frequency; see the module notes)."""
    d: dict[str, Any] = {k: _draw(rng, lo, hi) for k, (lo, hi) in
                         (LAB_BOX if lab else BOX).items()}
    d["rotor_mass_kg"] = _draw(rng, *ROTOR_MASS_KG)
    d["rotor_natural_frequency_hz"] = _draw(rng, *ROTOR_FREQUENCY_HZ)
    d["stator_loss_factor"] = _draw(rng, *STATOR_LOSS_FACTOR)
    # an acquisition's rate in steps of 10 Hz (so the 0.1 s filter warm-up is a whole number of
    # samples and the record's instants fall on the integrator's), a length in whole ms
    d["sample_rate_hz"] = float(10 * round(d["sample_rate_hz"] / 10))
    d["record_length_s"] = round(d["record_length_s"], 3)
    d["spin"] = "x_to_y" if rng.uniform() < 0.5 else "y_to_x"
    d["eccentricity_phase_rad"] = float(rng.uniform(0.0, 2 * math.pi))
    if lab:
        d["hum_hz"] = HUM_HZ[int(rng.integers(len(HUM_HZ)))]
    return rig_from_draw(d, name)


def rig_from_draw(draw: dict[str, Any], name: str = "box-rig") -> RigSpec:
    """The rig and options of a draw (the keys :func:`random_rig` fills), checked to lie in
    the box (a corner of the box, for example)."""
    d = dict(draw)
    box = LAB_BOX if "stiffness_ratio_y" in d else BOX
    for k, (lo, hi) in {**box, "rotor_mass_kg": ROTOR_MASS_KG,
                        "rotor_natural_frequency_hz": ROTOR_FREQUENCY_HZ,
                        "stator_loss_factor": STATOR_LOSS_FACTOR}.items():
        check_number(d[k], k, error=SettingsError, minimum=lo * (1 - 1e-9),
                     maximum=hi * (1 + 1e-9))
    c = d["clearance_mm"] * 1e-3
    rig = Rig(
        name=name, rotor_mass_kg=d["rotor_mass_kg"],
        rotor_natural_frequency_hz=d["rotor_natural_frequency_hz"],
        rotor_loss_factor=ROTOR_LOSS_FACTOR, contact_radius_m=d["radius_ratio"] * c,
        stator_mass_kg=d["mass_ratio"] * d["rotor_mass_kg"],
        stator_natural_frequency_hz=d["frequency_ratio"] * d["rotor_natural_frequency_hz"],
        stator_loss_factor=d["stator_loss_factor"], clearance_m=c,
        eccentricity_m=d["eccentricity_ratio"] * c,
        friction_coefficient=d["friction_coefficient"], gear_teeth=GEAR_TEETH,
        lowpass_order=LOWPASS_ORDER, spin="x_to_y" if d["spin"] == "x_to_y" else "y_to_x")
    return RigSpec(rig, d, d["contact_stiffness_n_m"], d["noise"], d["sample_rate_hz"],
                   d["record_length_s"], d["eccentricity_phase_rad"])


def near_miss_hz(rig: Rig, ratio: float) -> float | None:
    """The speed below the rotor's critical where its free 1X (the isotropic Jeffcott rotor's
    ``e x^2 / |1 - x^2 + i eta|``, ``x = Omega / f_n``) is ``ratio`` of the clearance: a free
    orbit that nearly touches. None when the free 1X never gets there below the critical."""
    e, c = rig.eccentricity_m, rig.clearance_m
    if e is None:
        return None
    x = np.linspace(0.05, 1.0, 4000)
    amp = e * x**2 / np.abs(1.0 - x**2 + 1j * rig.rotor_loss_factor)
    hit = np.flatnonzero(amp >= ratio * c)
    return None if hit.size == 0 else float(x[hit[0]] * rig.rotor_natural_frequency_hz)


@dataclass(frozen=True)
class SweepPlan:
    """The sweep of one box rig, chosen from its theory (see the module notes).

    Attributes
    ----------
    speeds_hz : tuple of float
        Stepped speeds (run-up, then the same down).
    backward_trigger_hz : float or None
    coast_down_from : {"continue", "backward_whirl"}
    sample_rate_hz : float
        The record rate used (the drawn one, or raised for the gear).
    output_rate_hz : float
        Integrator output rate: the smallest multiple of the record rate that is at least
        :data:`MOTION_RATE_PER_CUTOFF` times the low-pass.
    lowpass_hz : float
    baseline_speeds_hz : tuple of float
    why : dict
        The transition speeds the choice came from, and the reasons for the rate.
    theory : dict
        The rig's :func:`rubexp.theory.transitions` (friction criterion), as JSON.
    """

    speeds_hz: tuple[float, ...]
    backward_trigger_hz: float | None
    coast_down_from: str
    sample_rate_hz: float
    output_rate_hz: float
    lowpass_hz: float
    baseline_speeds_hz: tuple[float, ...]
    why: dict[str, Any] = field(default_factory=dict)
    theory: dict[str, Any] = field(default_factory=dict)


def _band_point(lo: float | None, hi: float | None, top: float) -> float | None:
    """A speed inside the band ``[lo, hi]`` (``hi`` None: unbounded) below ``top``: its
    geometric middle, but no more than 30 % above its start (early in a wide band, where a
    tap starts what the band holds; the grid covers the rest)."""
    if lo is None or lo >= top:
        return None
    end = top if hi is None else min(hi, top)
    return min(math.sqrt(lo * end), 1.3 * lo)


def _grid(lo: float, hi: float, n: int, must: Sequence[float]) -> tuple[float, ...]:
    """``n`` geometric steps from ``lo`` to ``hi``; each of ``must`` (unless within 3 % of one
    already placed) replaces its nearest free step."""
    g = list(np.geomspace(lo, hi, n))
    taken: set[int] = {0, n - 1}
    for m in must:
        free = [i for i in range(n) if i not in taken]
        if not free or any(abs(math.log(g[i] / m)) < 0.03 for i in taken):
            continue
        i = min(free, key=lambda j: abs(math.log(g[j] / m)))
        g[i] = m
        taken.add(i)
    return tuple(sorted(round(float(x), 2) for x in g))


def _compliance_limit_hz(spec: RigSpec, top_hz: float) -> float:
    """The highest speed up to ``top_hz`` below which steady rolling (Eq. 4-7, e = 0) presses
    the rotor at most :data:`MAX_COMPLIANCE` of C into the stator (``N / k_c``)."""
    from rubexp.theory import full_rub

    rig = spec.rig
    speed = np.geomspace(0.5, top_hz, 400)
    n = full_rub(rig, -rig.contact_radius_m / rig.clearance_m * speed).normal_force_n
    p = np.where(np.isfinite(n) & (n > 0), n, 0.0) / (spec.contact_stiffness_n_m
                                                      * rig.clearance_m)
    over = np.flatnonzero(p > MAX_COMPLIANCE)
    return top_hz if over.size == 0 else float(speed[max(over[0] - 1, 0)])


def plan_sweep(spec: RigSpec, n_speeds: int = 10) -> SweepPlan:
    """Speeds, triggers, rates and low-pass of a box rig's run, from its theory."""
    from rubexp.theory import transitions

    check_number(n_speeds, "n_speeds", error=SettingsError, integer=True, minimum=4)
    rig = spec.rig
    # the friction criterion (Black 1968): the simulator's Coulomb contact obeys it
    t = transitions(rig, criterion="friction")
    f_hi = max(rig.rotor_natural_frequency_hz, rig.stator_natural_frequency_hz)
    cap = TOP_SPEED_FACTOR * f_hi
    free = t.free_contact_band_hz
    fwd_lo = min((b[0] for b in t.forward_whirl_bands_hz if b[0] < cap), default=None)
    slip_end = t.backward_slipping_to_hz or t.omega_slip_hz
    events = [x for x in (free[1] if free else None, slip_end, t.backward_rolling_to_hz,
                          fwd_lo, t.rolling_down_to_hz) if x is not None and x < cap]
    top = min(cap, 1.15 * max(events + [1.3 * (free[1] if free and free[1] else f_hi)]),
              GEAR_TOP_HZ)
    compliant_top = _compliance_limit_hz(spec, top)
    if compliant_top < top:
        top = compliant_top
        cap_reason = (f"top speed capped at {top:.2f} Hz: faster rolling would press the rotor "
                      f"more than {100 * MAX_COMPLIANCE:.0f} % of C into the stator")
    else:
        cap_reason = None
    starts = [x for x in (t.backward_rolling_from_hz, free[0] if free else None) if x]
    lo = max(MIN_REVOLUTIONS / spec.record_length_s, 0.7 * min(starts, default=0.5 * top))
    lo = min(lo, 0.5 * top)
    lo, top = round(lo, 2), round(top, 2)

    def on_grid(x: float | None) -> float | None:
        return None if x is None or not lo < x < top else round(x, 2)

    roll = on_grid(_band_point(t.backward_rolling_from_hz, t.backward_rolling_to_hz, top))
    slip = on_grid(_band_point(t.backward_slipping_from_hz, slip_end, top))
    contact = on_grid(_band_point(free[0], free[1], top) if free else None)
    fwd = on_grid(None if fwd_lo is None else 1.05 * fwd_lo)
    ratio = spec.draw.get("near_miss_ratio")
    near = None if ratio is None else on_grid(near_miss_hz(rig, float(ratio)))
    speeds = _grid(lo, top, n_speeds, [m for m in (roll, slip, contact, fwd, near)
                                       if m is not None])
    # the taps: on the run-up where backward rolling starts when the rolling band ends below
    # the top (the run-up then shows rolling, slipping and what follows); at the top before the
    # coast-down when backward whirl can hold there (rolling, or slipping below Omega_slip).
    # A rolling band that reaches the top is left to the coast-down, so the run-up shows the
    # free rotor's own regimes (no rub, partial rub, forward whirl) on its way up.
    roll_to = t.backward_rolling_to_hz
    trigger = roll if roll is not None and roll_to is not None and roll_to < top else None
    down_rolls = t.rolling_down_to_hz is not None and t.rolling_down_to_hz <= top
    down_slips = (t.backward_slipping_from_hz is not None and slip_end is not None
                  and t.backward_slipping_from_hz <= top <= slip_end)
    if trigger is None and not (down_rolls or down_slips):
        # no backward whirl at the top: tap on the run-up where rolling, else slipping (dry
        # whip), can start
        trigger = roll if roll is not None else slip
    # gear: >= 3 samples per tooth at the top speed and the top baseline speed
    fn = rig.rotor_natural_frequency_hz
    baseline = tuple(round(fn * r, 2) for r in BASELINE_FRACTIONS)
    # (the drive's fluctuation lifts the top speed by up to its share)
    need = SAMPLES_PER_TOOTH * rig.gear_teeth * max(top, max(baseline)) * (
        1.0 + float(spec.draw.get("speed_fluctuation", 0.0)))
    rate = spec.sample_rate_hz
    why: dict[str, Any] = {"transitions_hz": {
        "free_contact_band": list(free) if free else None,
        "backward_rolling": [t.backward_rolling_from_hz, t.backward_rolling_to_hz],
        "backward_slipping": [t.backward_slipping_from_hz, slip_end],
        "forward_whirl_from": fwd_lo, "rolling_down_to": t.rolling_down_to_hz},
        "top_speed_cap_hz": cap, "compliance_cap": cap_reason}
    if rate < need:  # the top speeds were capped to keep this within the box's 20 kHz
        rate = float(math.ceil(need / 100) * 100)
        why["sample_rate"] = f"raised from {spec.sample_rate_hz:.0f} Hz for 3 samples per " \
                             f"gear tooth at {max(top, max(baseline)):.2f} Hz"
    # the fastest whirl: rolling at the top speed, or slipping at the dry-whip / coupled one
    whirl_top = max(spec.draw["radius_ratio"] * max(speeds), max(speeds), t.w_rs_plus_hz,
                    abs(t.dry_whip_whirl_hz or 0.0))
    lowpass = float(max(100, math.ceil(1.25 * whirl_top / 50) * 50))
    # the analog low-pass is modelled at the integrator's rate, to 0.1 % from 50x its cutoff
    out_rate = rate * math.ceil(max(MOTION_RATE_PER_CUTOFF * lowpass, rate) / rate)
    return SweepPlan(speeds, trigger, "backward_whirl" if down_rolls or down_slips else "continue",
                     rate, out_rate, lowpass, baseline, why, t.to_dict())


def sensor_ranges(rig: Rig, plan: SweepPlan) -> dict[str, float]:
    """Sensitivities of a 24-bit chain whose ranges hold the largest motion of the sweep.

    Displacements stay within ``6 C + 2 mm`` (contact bounds the rotor to C plus the
    stator's runout, and a free rotor 15 % off its critical to 4 e <= 2 C); accelerations of the
    stator within ``w^2 x 5 C`` at the fastest whirl the sweep reaches, twice over. The LSB at
    24 bits stays below the sensor noise (checked by the suite's test: no channel clips).
    """
    disp_mm = 6 * rig.clearance_m * 1e3 + 2.0
    w = 2 * math.pi * max(rig.contact_radius_m / rig.clearance_m, 1.0) * max(plan.speeds_hz)
    acc_g = max(20.0, 2 * w**2 * 5 * rig.clearance_m / scipy.constants.g)

    def down125(x: float) -> float:
        mag = 10.0 ** math.floor(math.log10(x))
        return max(m * mag for m in (1.0, 2.0, 5.0) if m * mag <= x * (1 + 1e-12))

    # the proximeter's gap voltage of -2 V leaves -8 V below it inside the +-10 V range
    return {"prox_sensitivity_v_per_mm": down125(8.0 / disp_mm),
            "acc_sensitivity_v_per_g": down125(10.0 / acc_g)}


def simulate_box_run(rig_spec: RigSpec, out_dir: str | Path, seed: int, *, n_speeds: int = 10,
                     rig_knows_unknowns: bool = False, overwrite: bool = False) -> Path:
    """Write the run directory of a box rig (``rubexp.simulate_run``) and its manifest.

    Parameters
    ----------
    rig_spec : RigSpec
        From :func:`random_rig`.
    out_dir : str or Path
        The run directory (refused when it exists and is not empty, unless ``overwrite``).
    seed : int
        Seed of the run's random parts.
    n_speeds : int
        Speeds per sweep direction (8-12 keep a 10-rig suite well under a minute).
    rig_knows_unknowns : bool
        Keep the true eccentricity and friction coefficient in ``rig.toml`` (default: only
        in :data:`MANIFEST` and the truth, as an experimenter does not know them).
    overwrite : bool

    Returns
    -------
    Path
        The run directory: ``rig.toml``, ``records/``, ``baseline/``, :data:`MANIFEST`.
    """
    from rubexp import __version__
    from rubexp.sim.penetration import PenetrationWarning
    from rubexp.sim.sensors import SensorSettings
    from rubexp.sim.settings import (
        ContactSettings,
        IntegratorSettings,
        SimSettings,
        SupportSettings,
    )
    from rubexp.sim.sweeps import simulate_run

    t0, c0 = time.perf_counter(), time.process_time()
    plan = plan_sweep(rig_spec, n_speeds)
    rig = rig_spec.rig.replace(lowpass_hz=plan.lowpass_hz)
    ranges = sensor_ranges(rig, plan)
    # the gear's tooth errors differ from rig to rig (hardware_seed), like real gears
    sensors = SensorSettings(noise=rig_spec.noise, adc_bits=ADC_BITS,
                             prox_sensitivity_v_per_mm=ranges["prox_sensitivity_v_per_mm"],
                             acc_sensitivity_v_per_g=ranges["acc_sensitivity_v_per_g"],
                             hardware_seed=int(seed) % 2**31,
                             hum_hz=float(rig_spec.draw.get("hum_hz", 50.0)),
                             hum_v=HUM_V * rig_spec.noise if "hum_hz" in rig_spec.draw
                             else 0.0)
    options: dict[str, Any] = dict(
        speeds_hz=plan.speeds_hz, sweep="both", duration_s=rig_spec.record_length_s,
        min_revolutions=2.0, settle_s=SETTLE_S, sample_rate_hz=plan.sample_rate_hz,
        noise=rig_spec.noise, seed=int(seed), baseline=True,
        baseline_speeds_hz=plan.baseline_speeds_hz, baseline_settle_s=BASELINE_SETTLE_S,
        backward_trigger_hz=plan.backward_trigger_hz, coast_down_from=plan.coast_down_from,
        eccentricity_phase_rad=rig_spec.eccentricity_phase_rad,
        output_rate_hz=plan.output_rate_hz,
        speed_fluctuation=float(rig_spec.draw.get("speed_fluctuation", 0.0)))
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always", PenetrationWarning)
        out = simulate_run(rig, out_dir, sensor_settings=sensors, overwrite=overwrite,
                           sim_settings=SimSettings(
                               ContactSettings(contact_stiffness_n_m=rig_spec.contact_stiffness_n_m),
                               IntegratorSettings(rtol=INTEGRATOR_RTOL),
                               SupportSettings(stiffness_ratio_y=float(
                                   rig_spec.draw.get("stiffness_ratio_y", 1.0)))),
                           **options)
    pen_warnings = [str(w.message) for w in seen if issubclass(w.category, PenetrationWarning)]
    if not rig_knows_unknowns:
        (out / "rig.toml").write_text(rig_to_toml(rig.replace(
            eccentricity_m=None, friction_coefficient=None)), encoding="utf-8")
    manifest = {
        "rubexp_version": __version__, "seed": int(seed), "box": {k: list(v) for k, v in
                                                               BOX.items()},
        "draw": rig_spec.draw, "rig": rig.to_dict(),
        "rig_toml_has_eccentricity_and_friction": rig_knows_unknowns,
        "simulation": {**{k: (list(v) if isinstance(v, tuple) else v)
                          for k, v in options.items()},
                       "contact_stiffness_n_m": rig_spec.contact_stiffness_n_m,
                       "integrator_rtol": INTEGRATOR_RTOL,
                       "sensor_settings": sensors.to_dict(),
                       "samples_per_tooth_at_top": plan.sample_rate_hz / (
                           rig.gear_teeth * max(plan.speeds_hz)),
                       "plan": {k: (list(v) if isinstance(v, tuple) else v)
                                for k, v in asdict(plan).items()}},
        "theory": plan.theory,
        "penetration": _penetration_summary(out, pen_warnings),
        "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
    }
    (out / MANIFEST).write_text(json.dumps(manifest, indent=1, default=_jsonable) + "\n",
                                encoding="utf-8")
    return out


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"not JSON: {type(x).__name__}")


def _penetration_summary(run_dir: Path, warnings_seen: list[str]) -> dict[str, Any]:
    import h5py

    peak = window = 0.0
    for path in sorted((run_dir / "records").glob("*.h5")):
        with h5py.File(path, "r") as f:  # the attributes only, not the arrays
            attrs = f["truth"].attrs
            peak = max(peak, float(attrs["max_penetration_fraction_c"]))
            window = max(window, float(attrs["window_penetration_fraction_c"]))
    return {"max_fraction_c": peak, "window_fraction_c": window, "warnings": warnings_seen}


@dataclass(frozen=True)
class SuiteRun:
    """One run of :func:`make_suite`: where it is, what was drawn, how long it took (wall and
    CPU seconds of this process)."""

    path: Path
    spec: RigSpec
    wall_s: float
    cpu_s: float


def make_suite(root: str | Path, n_rigs: int = 10, seed: int = 20250, *, n_speeds: int = 10,
               overwrite: bool = False, lab: bool = False) -> list[SuiteRun]:
    """Draw ``n_rigs`` rigs from the box (fixed ``seed``) and write their run directories.

    ``ROOT/rig-00``, ``ROOT/rig-01``, ... and ``ROOT/suite.json`` (the seed and, per rig, its
    directory and the wall and CPU seconds it took to simulate: about 3 s of CPU per rig with
    10 speeds, 28 s for the default 10 rigs on one core).
    """
    check_number(n_rigs, "n_rigs", error=SettingsError, integer=True, minimum=1)
    check_number(seed, "seed", error=SettingsError, integer=True, minimum=0)
    root = Path(root)
    streams = np.random.SeedSequence(int(seed)).spawn(int(n_rigs))
    runs = []
    for i, ss in enumerate(streams):
        rng = np.random.default_rng(ss)
        spec = random_rig(rng, name=f"box-{seed}-{i:02d}", lab=lab)
        t0, c0 = time.perf_counter(), time.process_time()
        path = simulate_box_run(spec, root / f"rig-{i:02d}", int(rng.integers(2**31)),
                                n_speeds=n_speeds, overwrite=overwrite)
        runs.append(SuiteRun(path, spec, time.perf_counter() - t0, time.process_time() - c0))
    index = {"seed": int(seed), "n_rigs": int(n_rigs), "n_speeds": int(n_speeds), "lab": lab,
             "runs": [{"dir": r.path.name, "rig": r.spec.rig.name, "wall_s": r.wall_s,
                       "cpu_s": r.cpu_s} for r in runs]}
    (root / "suite.json").write_text(json.dumps(index, indent=1) + "\n", encoding="utf-8")
    return runs

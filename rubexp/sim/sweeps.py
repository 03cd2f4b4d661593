"""Simulated experiments: a whole run directory from a rig and a speed sweep.

:func:`simulate_run` plans the run (:func:`plan_run`), integrates each step with
:func:`rubexp.sim.dynamics.simulate_motion`, measures it with
:func:`rubexp.sim.sensors.measure` and writes the run directory of the record format::

    OUT_DIR/rig.toml
    OUT_DIR/records/000_up_02.00hz.h5 ...     stator in place, in acquisition order
    OUT_DIR/baseline/000_baseline_03.51hz.h5  stator-free, speeds spanning f_n

How the run is made (what gives it its hysteresis):

- A stepped sweep continues each step from the previous step's final state: the speed moves
  to the new value over the first part of the settling time (``settle_s``), the rest lets the
  motion settle, then a filter warm-up of :data:`FILTER_WARMUP_S` feeds the analog low-pass and
  the record starts. Up then down (``sweep="both"``) is one continuous history.
- Backward whirl needs a trigger, as on the real rig: ``backward_trigger_hz`` taps the rotor
  into backward whirl at the first run-up step at or above that speed (during its settling),
  and ``coast_down_from="backward_whirl"`` taps it at the top speed before the coast-down. The
  paper's choices are in :func:`paper_triggers` (case 1: tap at ~4.1 Hz, coast-down from
  rolling at the top speed; case 2: backward whirl from 7 Hz).
- ``ramp=True`` records one continuous ramp per direction instead of steps (a trigger lands
  where the ramp crosses ``backward_trigger_hz``).
- Baseline records are stator-free (no accelerometers): a stepped run-up through
  :func:`default_baseline_speeds` (around the rotor's natural frequency, so the Jeffcott fit
  of eccentricity, natural frequency and damping is well conditioned). The stator - and with
  it the contact ring - is removed (``simulate_motion(stator_present=False)``), so the rotor
  is a free Jeffcott rotor.

Every record gets its own random stream (``SeedSequence(seed).spawn``), so a run is
reproducible from its seed. The directory is built beside ``OUT_DIR`` and moved into place
when complete. Before anything is planned or simulated the run's size is judged against the
memory available and the free disk space (:mod:`rubexp.sim.budget`); the plan itself is in
:mod:`rubexp.sim.plan`. A contact that lets the rotor more than a few % of C into the stator
gives one :class:`~rubexp.sim.penetration.PenetrationWarning` for the run (every record's truth
says how deep); a whole clearance is refused (:mod:`rubexp.sim.penetration`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import uuid
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rubexp._validate import SettingsError, check_number, check_option
from rubexp.rig import Rig, load_rig, rig_to_toml
from rubexp.sim.budget import (
    DEFAULT_DURATION_S,
    DEFAULT_OUTPUT_RATE_HZ,
    DEFAULT_SAMPLE_RATE_HZ,
    RunSize,
    check_run_budget,
)
from rubexp.sim.penetration import (
    WARN_IMPACT_FRACTION,
    WARN_PENETRATION_FRACTION,
    Penetration,
    PenetrationWarning,
    stiffness_needed,
)
from rubexp.sim.plan import (
    COAST_DOWN_FROM,
    FILTER_WARMUP_S,
    SWEEPS,
    SpeedGrid,
    StepPlan,
    default_baseline_speeds,
    paper_triggers,
    plan_run,
    record_duration_s,
    speed_range,
)
from rubexp.sim.sensors import TRUTH_DETAILS, SensorSettings, measure

__all__ = [
    "SWEEPS", "FORMATS", "COAST_DOWN_FROM", "FILTER_WARMUP_S",
    "StepPlan", "SpeedGrid", "speed_range", "paper_triggers", "default_baseline_speeds",
    "plan_run", "simulate_run",
]

#: Record layouts by file extension.
FORMATS: tuple[str, ...] = ("h5", "csv", "mat")
#: Fraction of the settling time over which a step changes the speed.
_SPEED_CHANGE_FRACTION = 0.4
#: Samples per gear tooth the record rate must give at the top speed.
_MIN_SAMPLES_PER_TOOTH = 3.0
#: ... and at the top default baseline speed (gear decoders want about 4).
_BASELINE_SAMPLES_PER_TOOTH = 4.0

Progress = Callable[[int, int, str], None]


def _motion_tail_s(duration_s: float, sample_rate_hz: float, output_rate_hz: float) -> float:
    """Motion to integrate beyond the record's end so that it holds ``round(duration_s *
    sample_rate_hz)`` record samples (0 when it already does, e.g. 2 s at 4.8 kHz from
    10 kHz; then the motion and so every random draw of the chain stay as they were)."""
    n_want = int(round(duration_s * sample_rate_hz))
    n_out = int(round((FILTER_WARMUP_S + duration_s) * output_rate_hz))
    t_last = (n_out - 1) / output_rate_hz - FILTER_WARMUP_S
    n_have = int(math.floor(t_last * sample_rate_hz * (1 + 1e-12))) + 1
    return 0.0 if n_have >= n_want else (n_want - n_have + 1) / sample_rate_hz


def _step_motion(plan: StepPlan, rig: Rig, state: Any, *, duration_s: float, settle_s: float,
                 output_rate_hz: float, eccentricity_phase_rad: float,
                 friction_coefficient: float | None, sim_settings: Any,
                 tail_s: float = 0.0,
                 fluctuation: tuple[float, np.random.SeedSequence] | None = None
                 ) -> tuple[Any, Any]:
    """Integrate one planned record (settling + warm-up + record); the run clock's 0 is the
    end of settling, the record starts at :data:`FILTER_WARMUP_S`. ``fluctuation``: the
    drive's relative speed fluctuation and the record's random stream (see
    :func:`_fluctuating`)."""
    from rubexp.sim.dynamics import simulate_motion
    from rubexp.sim.profiles import SpeedProfile
    from rubexp.sim.state import Trigger

    warm = FILTER_WARMUP_S
    change_s = _SPEED_CHANGE_FRACTION * settle_s
    triggers = []
    if plan.direction == "ramp":
        profile = SpeedProfile.ramp(plan.start_hz, plan.stop_hz, duration_s, t0_s=warm)
        if plan.tap and plan.tap_hz is not None:
            frac = (plan.tap_hz - plan.start_hz) / (plan.stop_hz - plan.start_hz)
            t_tap = warm + frac * duration_s if plan.tap_hz != plan.start_hz else -settle_s
            triggers.append(Trigger(time_s=t_tap, backward_whirl=True))
    else:
        if plan.previous_hz is None or plan.previous_hz == plan.start_hz or change_s == 0:
            profile = SpeedProfile.steady(plan.start_hz)
        else:
            profile = SpeedProfile.piecewise([-settle_s, -settle_s + change_s],
                                             [plan.previous_hz, plan.start_hz])
        if plan.tap:
            triggers.append(Trigger(time_s=-settle_s + change_s, backward_whirl=True))
        if fluctuation is not None:
            profile = _fluctuating(profile, plan.start_hz, -settle_s + change_s,
                                   warm + duration_s + tail_s, *fluctuation)
    return simulate_motion(
        rig, profile, warm + duration_s + tail_s, output_rate_hz=output_rate_hz,
        eccentricity_phase_rad=eccentricity_phase_rad, stator_present=plan.stator_present,
        initial_state=state if plan.continues else None, triggers=tuple(triggers),
        settle_s=settle_s, friction_coefficient=friction_coefficient, settings=sim_settings)


#: The drive's speed wanders with this correlation time (a speed controller's loop).
_FLUCTUATION_STEP_S = 0.25


def _fluctuating(profile: Any, speed_hz: float, t0_s: float, t1_s: float, amplitude: float,
                 stream: np.random.SeedSequence) -> Any:
    """``profile`` from ``t0_s`` (the set point reached) to ``t1_s`` with the speed wandering
    within ``+-amplitude`` of ``speed_hz``: knots every :data:`_FLUCTUATION_STEP_S` at
    uniform random relative offsets, linear between (a drive's controller holding its set
    point), from a child of the record's stream (the record's other draws stay as they
    were)."""
    from rubexp.sim.profiles import SpeedProfile

    rng = np.random.default_rng(np.random.SeedSequence(stream.entropy,
                                                       spawn_key=(*stream.spawn_key, 7)))
    t = np.arange(t0_s, t1_s + _FLUCTUATION_STEP_S, _FLUCTUATION_STEP_S)
    f = speed_hz * (1.0 + amplitude * rng.uniform(-1.0, 1.0, t.size))
    f[0] = speed_hz
    times, speeds = profile.knots[0], profile.knots[1]
    keep = times < t0_s
    return SpeedProfile.piecewise(np.concatenate((times[keep], t)),
                                  np.concatenate((speeds[keep], f)))


def _prepare_out_dir(out_dir: Path, overwrite: bool) -> None:
    if out_dir.exists() and not out_dir.is_dir():
        raise SettingsError("exists and is not a directory", source=out_dir, field="OUT_DIR")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not overwrite:
        raise SettingsError("directory is not empty", source=out_dir, field="OUT_DIR",
                            expected="an empty or new directory, or overwrite=True "
                                     "(--overwrite)")


def _move_into_place(tmp: Path, out_dir: Path) -> None:
    old = None
    if out_dir.exists():
        old = out_dir.with_name(f".{out_dir.name}.old-{uuid.uuid4().hex[:8]}")
        os.replace(out_dir, old)
    os.replace(tmp, out_dir)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


#: Shortest default settling of a baseline step (s), as before it followed the rig.
MIN_BASELINE_SETTLE_S = 3.0


def free_settle_s(rig: Rig, settings: SensorSettings) -> float:
    """Settling that leaves a free rotor's start-up transient below the proximeters' noise.

    The transient rings at the natural frequency with time constant ``tau = 1 / (zeta w_n)
    = 1 / (pi eta f_n)`` from at most the resonant response ``e / eta`` (e the rig's
    eccentricity, else its clearance); it is below the probe noise ``sigma`` (or one ADC step
    where there is no noise) after ``tau ln(e / (eta sigma))``. A shorter settling leaves a
    ringing that leaks into the 1X vectors near resonance: with 3 s on case 2 (tau 0.96 s)
    the eccentricity came out 0.994 x the truth at 22 of its standard uncertainties, with
    15 s 0.99996 x within one.
    """
    eta = max(rig.rotor_loss_factor, 1e-3)
    tau_s = 1.0 / (math.pi * eta * rig.rotor_natural_frequency_hz)
    amp_mm = 1e3 * (rig.eccentricity_m or rig.clearance_m) / eta
    lsb_mm = 2 * settings.adc_range_v / 2 ** settings.adc_bits / settings.prox_sensitivity_v_per_mm
    sigma_mm = max(settings.prox_noise_mm * settings.noise, lsb_mm)
    return max(MIN_BASELINE_SETTLE_S, tau_s * math.log(max(amp_mm / sigma_mm, 1.0)))


def simulate_run(
    rig: Rig | str | Path,
    out_dir: str | Path,
    *,
    speeds_hz: Sequence[float],
    sweep: str = "both",
    ramp: bool = False,
    duration_s: float = DEFAULT_DURATION_S,
    min_revolutions: float = 9.0,
    settle_s: float = 1.0,
    sample_rate_hz: float = DEFAULT_SAMPLE_RATE_HZ,
    noise: float = 1.0,
    seed: int = 0,
    baseline: bool = True,
    baseline_speeds_hz: Sequence[float] | None = None,
    baseline_settle_s: float | None = None,
    format: str = "h5",
    backward_trigger_hz: float | None = None,
    coast_down_from: str = "continue",
    eccentricity_phase_rad: float = 0.0,
    output_rate_hz: float | None = None,
    sensor_settings: SensorSettings | None = None,
    truth_detail: str = "compact",
    friction_coefficient: float | None = None,
    sim_settings: Any = None,
    speed_fluctuation: float = 0.0,
    overwrite: bool = False,
    progress: Progress | None = None,
) -> Path:
    """Simulate an experiment and write its run directory.

    Parameters
    ----------
    rig : Rig, str or Path
        A rig, a ``rig.toml`` path or a bundled name (``choi1994-case1``/``-case2``).
    out_dir : str or Path
        The run directory to write; refused when it exists and is not empty, unless
        ``overwrite``.
    speeds_hz : sequence of float
        Rotor speeds of the stepped sweep (any order; sorted), or the ramp's start and stop
        (lowest and highest). A :class:`~rubexp.sim.plan.SpeedGrid` (:func:`speed_range`) is
        judged without being built.
    sweep : {"up", "down", "both"}
        Run-up, coast-down, or run-up then coast-down (one continuous history).
    ramp : bool
        One continuous record per direction instead of steps.
    duration_s : float
        Length of each record (of the ramp with ``ramp=True``).
    min_revolutions : float
        Steady records are lengthened to hold at least this many revolutions (processing
        wants about 8: at 2 Hz a 2 s record becomes 4.5 s); 0 keeps ``duration_s``.
    settle_s : float
        Settling before each step (speed change, then settling; not recorded).
    sample_rate_hz : float
        Record rate (>= 3 samples per gear tooth at the top speed).
    noise : float
        Sensor noise level (:attr:`SensorSettings.noise`; 0 = no random noise).
    seed : int
        Seed of every random part of the run.
    baseline : bool
        Also write stator-free records to ``baseline/``.
    baseline_speeds_hz : sequence of float, optional
        Their speeds (default :func:`default_baseline_speeds`).
    baseline_settle_s : float, optional
        Settling before each baseline step (default :func:`free_settle_s`: the free rotor's
        transients decay slowly, time constant ``1 / (zeta w_n)``, 1.4 s for case 1, and a
        transient left in a baseline record biases the eccentricity fit).
    format : {"h5", "csv", "mat"}
        Record layout.
    backward_trigger_hz : float, optional
        Tap into backward whirl at the first run-up step at or above this speed.
    coast_down_from : {"continue", "backward_whirl"}
        Start the coast-down from the run-up's state, or tap into backward whirl first.
    eccentricity_phase_rad : float
        Phase of the unbalance on the shaft (the same rotor for all records).
    output_rate_hz : float, optional
        Integrator output rate, where the analog low-pass acts: at least the record rate and
        8x the rig's low-pass; default the larger of those and 10 kHz.
    sensor_settings : SensorSettings, optional
        The measurement chain (default ``SensorSettings(noise=noise)``; ``noise`` overrides
        its level).
    truth_detail : {"compact", "full"}
        Truth stored with each record (see :func:`~rubexp.sim.sensors.measure`).
    friction_coefficient : float, optional
        Coulomb coefficient (default: the rig's).
    sim_settings : optional
        Contact and integrator settings for :func:`~rubexp.sim.dynamics.simulate_motion`.
    speed_fluctuation : float
        The drive's relative speed fluctuation about each set point (0.005: +-0.5 %, a lab
        drive's controller; 0: none), steady records only.
    overwrite : bool
        Replace a non-empty ``out_dir``.
    progress : callable, optional
        Called as ``progress(done, total, filename)`` after each record.

    Returns
    -------
    Path
        The run directory.

    Raises
    ------
    SettingsError
        Bad arguments, a non-empty ``out_dir``, or a failed simulation (nothing is left
        behind: the directory is built beside ``out_dir`` and moved in when complete). A run
        too large for the memory available or the free disk space is refused before anything
        is simulated, with ``field`` the argument to change (:mod:`rubexp.sim.budget`).
    RigError
        A bad rig.
    """
    rig = load_rig(rig)
    out = Path(out_dir)
    fluctuation = check_number(speed_fluctuation, "speed_fluctuation", error=SettingsError,
                               nonnegative=True, maximum=0.1)
    check_option(format, FORMATS, "format", error=SettingsError)
    check_option(truth_detail, TRUTH_DETAILS, "truth_detail", error=SettingsError)
    check_option(sweep, SWEEPS, "sweep", error=SettingsError)
    dur = check_number(duration_s, "duration_s", error=SettingsError, positive=True)
    min_revs = check_number(min_revolutions, "min_revolutions", error=SettingsError,
                            nonnegative=True)
    settle = check_number(settle_s, "settle_s", error=SettingsError, nonnegative=True)
    bl_settle = None if baseline_settle_s is None else check_number(
        baseline_settle_s, "baseline_settle_s", error=SettingsError, nonnegative=True)
    fs = check_number(sample_rate_hz, "sample_rate_hz", error=SettingsError, positive=True)
    check_number(seed, "seed", error=SettingsError, integer=True, minimum=0)
    out_rate = _output_rate(rig, fs, output_rate_hz)
    settings = (SensorSettings() if sensor_settings is None else sensor_settings).replace(
        noise=check_number(noise, "noise", error=SettingsError, nonnegative=True))
    if bl_settle is None:
        bl_settle = free_settle_s(rig, settings)
    speeds = _checked_speeds(speeds_hz)
    bl_max_hz = fs / (_BASELINE_SAMPLES_PER_TOOTH * rig.gear_teeth)
    bl_speeds: Sequence[float] = ()
    if baseline:
        bl_speeds = (default_baseline_speeds(rig, bl_max_hz) if baseline_speeds_hz is None
                     else _checked_speeds(baseline_speeds_hz, "baseline_speeds_hz"))
    # judged before anything is planned or allocated (a SpeedGrid of 10^8 speeds is 3 numbers)
    check_run_budget(RunSize(speeds, 2 if sweep == "both" else 1, ramp, bl_speeds, dur,
                             min_revs, fs, out_rate, format, truth_detail), out)
    gear_max_hz = fs / (_MIN_SAMPLES_PER_TOOTH * rig.gear_teeth)
    plans = plan_run(rig, speeds_hz=speeds, sweep=sweep, ramp=ramp,
                     backward_trigger_hz=backward_trigger_hz, coast_down_from=coast_down_from,
                     baseline=baseline, baseline_speeds_hz=bl_speeds if baseline else None,
                     max_speed_hz=bl_max_hz)
    top = max(max(p.start_hz, p.stop_hz) for p in plans)
    if top > gear_max_hz:
        raise SettingsError(
            f"{fs} Hz gives {fs / (rig.gear_teeth * top):.2f} samples per gear tooth at "
            f"{top} Hz", field="sample_rate_hz",
            expected=f">= {_MIN_SAMPLES_PER_TOOTH * rig.gear_teeth * top:.0f} Hz")
    _prepare_out_dir(out, overwrite)

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.partial-{uuid.uuid4().hex[:8]}")
    streams = np.random.SeedSequence(int(seed)).spawn(len(plans))
    try:
        (tmp / "records").mkdir(parents=True)
        if baseline:
            (tmp / "baseline").mkdir()
        (tmp / "rig.toml").write_text(rig_to_toml(rig), encoding="utf-8")
        _write_records(plans, rig, tmp, streams, settings=settings, duration_s=dur,
                       min_revolutions=min_revs, settle_s=settle, baseline_settle_s=bl_settle,
                       sample_rate_hz=fs, output_rate_hz=out_rate, format=format,
                       eccentricity_phase_rad=eccentricity_phase_rad,
                       friction_coefficient=friction_coefficient, sim_settings=sim_settings,
                       truth_detail=truth_detail, seed=int(seed), progress=progress,
                       speed_fluctuation=fluctuation)
        _move_into_place(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def _output_rate(rig: Rig, sample_rate_hz: float, output_rate_hz: float | None) -> float:
    """The integrator's output rate: the one given, checked, or the default."""
    need = max(sample_rate_hz, 8 * rig.lowpass_hz)
    if output_rate_hz is None:
        return max(DEFAULT_OUTPUT_RATE_HZ, need)
    rate = check_number(output_rate_hz, "output_rate_hz", error=SettingsError, positive=True)
    if rate < need:
        raise SettingsError(f"{rate} Hz", field="output_rate_hz",
                            expected=f">= {need:.6g} Hz (the record rate {sample_rate_hz:.6g} "
                                     f"Hz and 8x the {rig.lowpass_hz:.6g} Hz low-pass)")
    return rate


def _checked_speeds(speeds_hz: Sequence[float], name: str = "speeds_hz") -> Sequence[float]:
    """A SpeedGrid as it is (valid by construction), else the speeds checked and sorted."""
    if isinstance(speeds_hz, SpeedGrid):
        return speeds_hz
    speeds = tuple(sorted(check_number(f, f"{name}[{i}]", error=SettingsError, positive=True)
                          for i, f in enumerate(speeds_hz)))
    if not speeds and name == "speeds_hz":
        raise SettingsError("no speeds", field=name, expected="at least one speed")
    return speeds


def _write_records(plans: Sequence[StepPlan], rig: Rig, root: Path,
                   streams: Sequence[np.random.SeedSequence], *, settings: SensorSettings,
                   duration_s: float, min_revolutions: float, settle_s: float,
                   baseline_settle_s: float,
                   sample_rate_hz: float, output_rate_hz: float, format: str,
                   eccentricity_phase_rad: float, friction_coefficient: float | None,
                   sim_settings: Any, truth_detail: str, seed: int,
                   progress: Progress | None, speed_fluctuation: float = 0.0) -> None:
    from rubexp import io

    state: dict[str, Any] = {"records": None, "baseline": None}
    worst = (Penetration(0.0, 0.0, 0.0), "", 0.0)
    n_deep = 0
    for k, (plan, stream) in enumerate(zip(plans, streams, strict=True)):
        dur = record_duration_s(plan, duration_s, min_revolutions)
        with warnings.catch_warnings():  # one warning for the run, below
            warnings.simplefilter("ignore", PenetrationWarning)
            motion, state[plan.folder] = _step_motion(
                plan, rig, state[plan.folder], duration_s=dur,
                settle_s=settle_s if plan.stator_present else baseline_settle_s,
                output_rate_hz=output_rate_hz, eccentricity_phase_rad=eccentricity_phase_rad,
                friction_coefficient=friction_coefficient, sim_settings=sim_settings,
                tail_s=_motion_tail_s(dur, sample_rate_hz, output_rate_hz),
                fluctuation=(speed_fluctuation, stream) if speed_fluctuation > 0 else None)
        pen = Penetration(float(motion.attrs["max_penetration_m"]),
                          float(motion.attrs["max_penetration_fraction_c"]),
                          float(motion.attrs["window_penetration_fraction_c"]))
        deep = (pen.sustained_fraction > WARN_PENETRATION_FRACTION
                or pen.max_fraction > WARN_IMPACT_FRACTION)
        n_deep += deep
        if deep and pen.max_fraction > worst[0].max_fraction:
            worst = (pen, f"{plan.folder}/{plan.filename_stem}.{format}",
                     float(motion.attrs["contact_stiffness_n_m"]))
        motion.attrs.update(seed=seed, record_stream=k, tapped=plan.tap)
        what = ("stator-free" if not plan.stator_present else "stator in place")
        speed = (f"{plan.start_hz:.2f} Hz" if plan.direction != "ramp"
                 else f"ramp {plan.start_hz:.2f} -> {plan.stop_hz:.2f} Hz")
        extra: dict[str, Any] = {"sweep_direction": plan.direction,
                                 "step_index": plan.step_index}
        if plan.direction == "ramp":
            extra.update(ramp_start_hz=plan.start_hz, ramp_stop_hz=plan.stop_hz)
        record = measure(
            motion, rig, settings, np.random.default_rng(stream),
            sample_rate_hz=sample_rate_hz, warmup_s=FILTER_WARMUP_S,
            stator_present=plan.stator_present, nominal_speed_hz=plan.nominal_speed_hz,
            description=f"{rig.name}: simulated {plan.direction} step {plan.step_index}, "
                        f"{speed}, {what}" + (", tapped into backward whirl"
                                               if plan.tap else ""),
            extra=extra, truth_detail=truth_detail, source=plan.filename_stem)
        n_want = int(round(dur * sample_rate_hz))
        if record.n_samples != n_want:  # the motion's last sample may round one more in
            record = _trim(record, n_want)
        name = f"{plan.filename_stem}.{format}"
        io.write(record, root / plan.folder / name)
        if progress is not None:
            progress(k + 1, len(plans), f"{plan.folder}/{name}")
    if n_deep:
        p, name, contact_stiffness = worst
        warnings.warn(f"simulate_run: in {n_deep} of {len(plans)} records the contact lets the "
                      f"rotor more than {100 * WARN_PENETRATION_FRACTION:.0f} % of the "
                      f"clearance into the stator sustained or {100 * WARN_IMPACT_FRACTION:.0f} "
                      f"% at a peak (the deepest {100 * p.max_fraction:.3g} %, "
                      f"{100 * p.sustained_fraction:.3g} % sustained, in {name}; every "
                      "record's truth has max_ and window_penetration_fraction_c): the "
                      "rigid-ring quantities (rolling whirl a Omega / C, Eq. 4-7) are off by "
                      f"as much; contact_stiffness_n_m >= "
                      f"{stiffness_needed(contact_stiffness, p):.2g} N/m avoids it",
                      PenetrationWarning, stacklevel=3)


def _trim(record: Any, n: int) -> Any:
    """The first ``n`` samples of an in-memory record (and of its truth)."""
    from rubexp.record import MemoryBackend, Truth

    if record.n_samples < n:
        raise SettingsError(f"record has {record.n_samples} samples, {n} expected",
                            field="duration_s")
    truth = record.truth()
    chans = {k: record.raw(k)[:n] for k in record.channels}
    t2 = None if truth is None else Truth(
        {k: np.asarray(v)[:n] for k, v in truth.arrays.items()}, dict(truth.attrs))
    return dataclasses.replace(record, n_samples=n, backend=MemoryBackend(chans, t2))

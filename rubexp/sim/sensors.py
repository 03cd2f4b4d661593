"""The measurement chain: from the simulator's true :class:`Motion` to a :class:`Record`.

What each channel goes through, in order (``SensorSettings`` holds every number):

``prox_x``, ``prox_y`` (rotor proximeters, stored in mm)
    true rotor displacement in probe axes (the spin map of
    :func:`~rubexp.sim.sensors_analog.to_probe_frame`) + mechanical and electrical runout
    (profiles fixed on the shaft) + a DC offset left by the gap calibration + sensor noise,
    times the sensitivity (V/mm), plus the probe's static gap voltage; then the analog
    Butterworth low-pass; then sampling and the ADC. The record's ``offset`` removes the
    nominal gap voltage, so the physical value is displacement + runout + DC offset + noise.
``acc_x``, ``acc_y`` (stator accelerometers, stored in g; absent without a stator)
    true stator acceleration in probe axes + a small DC offset + noise, times the
    sensitivity (V/g); low-pass, sampling, ADC.
``gear`` (pickup, stored in V)
    pulses made from the shaft angle at the sample instants (see
    :mod:`rubexp.sim.sensors_gear`), noise, ADC; **not** low-passed.

The low-pass runs at the integrator's output rate (the Motion's), before sampling, like the
analog filter it stands for; it is causal, so it delays the signal as the real one does. Noise
levels are rms values *inside* the low-pass band (what a record shows), so they do not depend on
the integrator's rate. ``SensorSettings.noise`` scales every random part (sensor noise, gear
noise, jitter); 0 gives a noise-free record (systematic parts - runout, offsets, tooth errors -
stay; :meth:`SensorSettings.ideal` removes them too).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.constants

from rubexp._validate import SettingsError, check_number, check_option, validate_type
from rubexp.record import REGIMES, Record, Truth
from rubexp.rig import Rig
from rubexp.sim.motion import Motion
from rubexp.sim.sensors_analog import (
    adc_lsb,
    adc_quantise,
    lowpass_sos,
    probe_angles_rad,
    shaped_noise,
    surface_runout,
    to_probe_frame,
)
from rubexp.sim.sensors_gear import PULSE_SHAPES, gear_signal, tooth_errors_rad

__all__ = ["SensorSettings", "measure", "G_M_S2", "TRUTH_DETAILS",
           "FORCE_SIGNIFICANT_BITS", "round_significant"]

#: Standard gravity, m/s^2 per g (scipy.constants.g).
G_M_S2 = scipy.constants.g
#: How much truth a record carries: labels and contact forces, or also positions and slip.
TRUTH_DETAILS: tuple[str, ...] = ("compact", "full")

#: Truth whirl frequencies are stored in steps of 1 / _WHIRL_QUANTUM Hz.
_WHIRL_QUANTUM = 1024.0
#: Significant bits kept of the truth contact forces (float32 has 24): a relative rounding
#: of at most 2^-12 = 2.4e-4 on every sample, whatever the rig's force scale, far below what a
#: force measured from 16-bit records resolves; the 11 zero low bits let the arrays compress.
FORCE_SIGNIFICANT_BITS = 12

_TUPLE_FIELDS = ("prox_offset_mm", "acc_offset_g", "mechanical_runout_mm",
                 "mechanical_runout_phase_rad", "electrical_runout_mm",
                 "electrical_runout_phase_rad")


@dataclass(frozen=True)
class SensorSettings:
    """Every number of the measurement chain, validated.

    Parameters
    ----------
    noise : float
        Scales all random parts (sensor noise, gear noise, jitter); 0 = no randomness.
    prox_sensitivity_v_per_mm : float
        Proximeter sensitivity.
    prox_gap_v : float
        Proximeter output with the rotor at the bearing centre (its static gap voltage),
        removed again by the record's ``offset``.
    prox_offset_mm : (float, float)
        DC offset of x and y that the gap calibration leaves (the probes' zero is not at O).
    prox_noise_mm : float
        Rms proximeter noise inside the low-pass band, at ``noise = 1``.
    mechanical_runout_mm, mechanical_runout_phase_rad : tuple of float
        Shaft surface profile (orders 1, 2, ...): amplitude and phase, see
        :func:`~rubexp.sim.sensors_analog.surface_runout`.
    electrical_runout_mm, electrical_runout_phase_rad : tuple of float
        The same for the shaft's electrical (conductivity/permeability) runout.
    acc_sensitivity_v_per_g : float
        Accelerometer sensitivity (with its conditioning amplifier).
    acc_offset_g : (float, float)
        Small DC offset of the accelerometer channels.
    acc_noise_g : float
        Rms accelerometer noise inside the band, at ``noise = 1``.
    gear_amplitude_v, gear_shape, gear_duty, gear_edge : float, str, float, float
        Pulse height, shape (one of ``trapezoid``, ``square``, ``sine``), width and edge width
        in tooth spacings.
    gear_tooth_error_rms_rad : float
        Rms tooth-spacing error of the gear (fixed per gear, drawn from ``hardware_seed``).
    gear_jitter_s : float
        Rms timing jitter of each pulse at ``noise = 1``.
    gear_noise_v : float
        Rms electrical noise on the gear channel at ``noise = 1`` (white, not filtered).
    gear_missing_pulses, gear_extra_pulses : int
        Pulses removed / glitches added per record, at random tooth passes.
    lowpass_order : int or None
        Butterworth order of the analog low-pass; None takes the rig's, else 4.
    adc_bits : int
        ADC resolution (stored as int16 up to 16 bits, int32 above).
    adc_range_v : float
        ADC input range ``[-adc_range_v, adc_range_v)``.
    hardware_seed : int
        Seed of the fixed imperfections (tooth errors, the hum's phases): the same gear and
        wiring in every record.
    hum_hz, hum_v : float
        Mains hum picked up by the vibration channels' cables (50 or 60 Hz; 0 V for none):
        a line of ``hum_v`` volts on each of them before the analog low-pass, at a phase of
        its own per channel (not scaled by ``noise``).
    """

    noise: float = 1.0
    prox_sensitivity_v_per_mm: float = 2.0
    prox_gap_v: float = -2.0
    prox_offset_mm: tuple[float, float] = (0.020, -0.015)
    prox_noise_mm: float = 0.001
    mechanical_runout_mm: tuple[float, ...] = (0.008, 0.002)
    mechanical_runout_phase_rad: tuple[float, ...] = (0.4, 2.0)
    electrical_runout_mm: tuple[float, ...] = (0.0, 0.003, 0.002)
    electrical_runout_phase_rad: tuple[float, ...] = (0.0, 1.1, 4.0)
    acc_sensitivity_v_per_g: float = 0.5
    acc_offset_g: tuple[float, float] = (0.004, -0.003)
    acc_noise_g: float = 0.002
    gear_amplitude_v: float = 5.0
    gear_shape: str = "trapezoid"
    gear_duty: float = 0.4
    gear_edge: float = 0.1
    gear_tooth_error_rms_rad: float = 5e-4
    gear_jitter_s: float = 2e-6
    gear_noise_v: float = 0.02
    gear_missing_pulses: int = 0
    gear_extra_pulses: int = 0
    lowpass_order: int | None = None
    adc_bits: int = 16
    adc_range_v: float = 10.0
    hardware_seed: int = 1994
    hum_hz: float = 50.0
    hum_v: float = 0.0

    def __post_init__(self) -> None:
        err = SettingsError
        src = "SensorSettings"
        for f in ("noise", "prox_noise_mm", "acc_noise_g", "gear_tooth_error_rms_rad",
                  "gear_jitter_s", "gear_noise_v", "hum_hz", "hum_v"):
            check_number(getattr(self, f), f, source=src, error=err, nonnegative=True)
        for f in ("prox_sensitivity_v_per_mm", "acc_sensitivity_v_per_g", "gear_amplitude_v",
                  "adc_range_v", "gear_edge"):
            check_number(getattr(self, f), f, source=src, error=err, positive=True)
        check_number(self.prox_gap_v, "prox_gap_v", source=src, error=err)
        check_number(self.gear_duty, "gear_duty", source=src, error=err, positive=True,
                     maximum=0.9)
        check_option(self.gear_shape, PULSE_SHAPES, "gear_shape", source=src, error=err)
        for f in ("gear_missing_pulses", "gear_extra_pulses", "hardware_seed"):
            check_number(getattr(self, f), f, source=src, error=err, integer=True,
                         minimum=0)
        check_number(self.adc_bits, "adc_bits", source=src, error=err, integer=True,
                     minimum=2, maximum=32)
        if self.lowpass_order is not None:
            check_number(self.lowpass_order, "lowpass_order", source=src, error=err,
                         integer=True, minimum=1, maximum=12)
        for f in _TUPLE_FIELDS:
            v = validate_type(getattr(self, f), (tuple, list), f, source=src, error=err)
            for i, x in enumerate(v):
                check_number(x, f"{f}[{i}]", source=src, error=err)
            object.__setattr__(self, f, tuple(float(x) for x in v))
        for f in ("prox_offset_mm", "acc_offset_g"):
            if len(getattr(self, f)) != 2:
                raise err(f"has {len(getattr(self, f))} values", source=src, field=f,
                          expected="two values (x, y)")
        for amp, ph in (("mechanical_runout_mm", "mechanical_runout_phase_rad"),
                        ("electrical_runout_mm", "electrical_runout_phase_rad")):
            if len(getattr(self, amp)) != len(getattr(self, ph)):
                raise err(f"has {len(getattr(self, ph))} phases for "
                          f"{len(getattr(self, amp))} amplitudes", source=src, field=ph,
                          expected=f"one phase per order of {amp}")
        if self.gear_shape != "sine" and self.gear_duty + self.gear_edge >= 1:
            raise err(f"duty {self.gear_duty} + edge {self.gear_edge} >= 1 tooth spacing",
                      source=src, field="gear_duty", expected="pulses that do not overlap")

    @classmethod
    def ideal(cls, **changes: Any) -> SensorSettings:
        """A perfect chain: no noise, offsets, runout, tooth errors or jitter (ADC stays)."""
        base: dict[str, Any] = dict(
            noise=0.0, prox_offset_mm=(0.0, 0.0), mechanical_runout_mm=(),
            mechanical_runout_phase_rad=(), electrical_runout_mm=(),
            electrical_runout_phase_rad=(), acc_offset_g=(0.0, 0.0),
            gear_tooth_error_rms_rad=0.0)
        base.update(changes)
        return cls(**base)

    def replace(self, **changes: Any) -> SensorSettings:
        """A copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """The settings as plain values (tuples as lists), e.g. for a JSON attribute."""
        return {k: list(v) if isinstance(v, tuple) else v
                for k, v in dataclasses.asdict(self).items()}

    def resolved_lowpass_order(self, rig: Rig) -> int:
        """The Butterworth order used for ``rig``: the settings', else the rig's
        (:attr:`rubexp.rig.Rig.effective_lowpass_order`)."""
        if self.lowpass_order is not None:
            return int(self.lowpass_order)
        return rig.effective_lowpass_order


def _record_instants(motion: Motion, sample_rate_hz: float,
                     warmup_s: float) -> tuple[np.ndarray, np.ndarray | None]:
    """Record sample instants (simulation time) and, when they fall on motion samples, their
    indices into the motion."""
    t = np.asarray(motion.time_s, dtype=float)
    t_first = t[0] + warmup_s
    n = int(math.floor((t[-1] - t_first) * sample_rate_hz * (1 + 1e-12))) + 1
    if n < 2:
        raise SettingsError(f"motion of {t[-1] - t[0]:.4g} s leaves no record after a "
                            f"warm-up of {warmup_s} s", field="warmup_s")
    ratio = motion.sample_rate_hz / sample_rate_hz
    start = warmup_s * motion.sample_rate_hz
    if abs(ratio - round(ratio)) < 1e-9 and abs(start - round(start)) < 1e-6:
        idx = int(round(start)) + int(round(ratio)) * np.arange(n)
        idx = idx[idx < t.size]
        return t[idx], idx
    t_rec = t_first + np.arange(n) / sample_rate_hz
    return t_rec[t_rec <= t[-1] + 1e-12], None


def _resample(t_src: np.ndarray, y: np.ndarray, t_dst: np.ndarray,
              idx: np.ndarray | None) -> np.ndarray:
    """Band-limited values at the record instants: picked when aligned, else cubic spline."""
    if idx is not None:
        return y[idx]
    from scipy.interpolate import CubicSpline  # scipy loads on first use: a light import

    return CubicSpline(t_src, y)(t_dst)


def _nearest(t_src: np.ndarray, y: np.ndarray, t_dst: np.ndarray,
             idx: np.ndarray | None) -> np.ndarray:
    """Categorical values at the record instants (nearest motion sample)."""
    if idx is not None:
        return y[idx]
    j = np.clip(np.searchsorted(t_src, t_dst), 1, t_src.size - 1)
    j -= (t_dst - t_src[j - 1]) < (t_src[j] - t_dst)
    return y[j]


def _check_inputs(motion: Motion, rig: Rig, settings: SensorSettings, sample_rate_hz: float,
                  warmup_s: float, truth_detail: str) -> int:
    validate_type(motion, Motion, "motion", error=SettingsError)
    validate_type(rig, Rig, "rig", error=SettingsError)
    validate_type(settings, SensorSettings, "settings", error=SettingsError)
    check_number(sample_rate_hz, "sample_rate_hz", error=SettingsError, positive=True)
    check_number(warmup_s, "warmup_s", error=SettingsError, nonnegative=True)
    check_option(truth_detail, TRUTH_DETAILS, "truth_detail", error=SettingsError)
    if motion.n_samples < 4:
        raise SettingsError(f"only {motion.n_samples} samples", field="motion",
                            expected="at least 4")
    fs_motion = float(motion.sample_rate_hz)
    if sample_rate_hz > fs_motion * (1 + 1e-12):
        raise SettingsError(f"{sample_rate_hz} Hz is above the motion's {fs_motion} Hz",
                            field="sample_rate_hz", expected="at most the integrator rate")
    if fs_motion < 8 * rig.lowpass_hz:
        raise SettingsError(f"motion sampled at {fs_motion} Hz", field="motion.sample_rate_hz",
                            expected=f">= 8 x the {rig.lowpass_hz} Hz low-pass, so the analog "
                                     "filter can be modelled")
    top_hz = float(np.max(np.abs(motion.speed_hz)))
    if sample_rate_hz < 3 * rig.gear_teeth * top_hz:
        raise SettingsError(
            f"{sample_rate_hz} Hz gives {sample_rate_hz / (rig.gear_teeth * top_hz):.2f} samples "
            f"per gear tooth at {top_hz:.3g} Hz", field="sample_rate_hz",
            expected=f">= {3 * rig.gear_teeth * top_hz:.0f} Hz (3 samples per tooth)")
    return settings.resolved_lowpass_order(rig)


def measure(
    motion: Motion,
    rig: Rig,
    settings: SensorSettings,
    rng: np.random.Generator,
    *,
    sample_rate_hz: float = 5000.0,
    warmup_s: float = 0.0,
    stator_present: bool | None = None,
    nominal_speed_hz: float | None = None,
    description: str | None = None,
    extra: Mapping[str, Any] | None = None,
    truth_detail: str = "compact",
    source: str = "<memory>",
) -> Record:
    """Measure a simulated motion with the rig's sensors: a :class:`Record` of ADC counts.

    Parameters
    ----------
    motion : Motion
        True motion in the spin frame, sampled at the integrator's rate (>= 8x the low-pass).
    rig : Rig
        Supplies the spin direction, the low-pass cutoff (and order), and the gear's teeth.
    settings : SensorSettings
        The chain's numbers.
    rng : numpy Generator
        Source of every random part (noise, jitter, missing-pulse places).
    sample_rate_hz : float
        Record rate; at least 3 samples per gear tooth at the top speed.
    warmup_s : float
        Motion time fed to the analog filter but not recorded, so its start transient dies out:
        it decays as ``exp(-2 pi fc sin(pi / 2n) t)``, 6e-6 after 0.05 s for fc = 100 Hz and
        order 4, 5e-6 after 0.1 s for order 8.
    stator_present : bool, optional
        False for a stator-free record (no accelerometer channels); by default
        ``motion.attrs["stator_present"]``, else True.
    nominal_speed_hz, description, extra : optional
        Root attributes of the record (``extra`` e.g. ``sweep_direction``, ``step_index``).
    truth_detail : {"compact", "full"}
        ``compact``: ``speed_hz``, ``whirl_hz`` (float32, the latter in steps of 2^-10 Hz),
        ``regime`` (uint8), ``in_contact`` (bool), and the contact force the rotor puts on
        the stator, ``normal_force_n`` and ``tangential_force_n`` (float32 rounded to
        :data:`FORCE_SIGNIFICANT_BITS` significant bits; sign convention and frame in
        :class:`~rubexp.record.Truth`); ``full`` adds true positions in probe axes and the
        slip velocity (float32).
    source : str
        Name given to the in-memory record.

    Returns
    -------
    Record
        Stored values are int16 ADC counts with ``scale``/``offset`` to mm, g and V; the
        record's :meth:`~Record.truth` holds the true labels sampled at the record instants
        (nearest motion sample for ``regime``/``in_contact``, linear between motion samples
        for the contact forces, which have corners where contact starts and ends, cubic
        otherwise).
    """
    from scipy import signal as sps

    order = _check_inputs(motion, rig, settings, sample_rate_hz, warmup_s, truth_detail)
    if stator_present is None:
        stator_present = bool(motion.attrs.get("stator_present", True))
    fs_m = float(motion.sample_rate_hz)
    t_m = np.asarray(motion.time_s, dtype=float)
    n_m = t_m.size
    t_rec, idx = _record_instants(motion, sample_rate_hz, warmup_s)
    lvl = settings.noise
    sos = lowpass_sos(rig.lowpass_hz, order, fs_m)
    lsb = adc_lsb(settings.adc_bits, settings.adc_range_v)
    theta_m = np.asarray(motion.shaft_angle_rad, dtype=float)

    def analog(volts_m: np.ndarray) -> np.ndarray:
        # causal Butterworth started in its steady state for the first input value
        zi = sps.sosfilt_zi(sos) * volts_m[0]
        return sps.sosfilt(sos, volts_m, zi=zi)[0]

    channels: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    scale: dict[str, float] = {}
    offset: dict[str, float] = {}
    clipped: dict[str, int] = {}

    hum_phase = np.random.default_rng([settings.hardware_seed, 50]).uniform(0, 2 * math.pi, 4)

    def hum(i: int) -> np.ndarray | float:
        """The mains hum on vibration channel ``i`` (volts, at the motion's instants)."""
        if not settings.hum_v > 0:
            return 0.0
        return settings.hum_v * np.sin(2 * math.pi * settings.hum_hz * t_m + hum_phase[i])

    rotor_p = to_probe_frame(np.asarray(motion.rotor_m), rig.spin)
    angles = probe_angles_rad(rig.spin)
    for i, (name, part) in enumerate((("prox_x", rotor_p.real), ("prox_y", rotor_p.imag))):
        mm = (part * 1e3 + settings.prox_offset_mm[i]
              + surface_runout(theta_m, angles[i], settings.mechanical_runout_mm,
                               settings.mechanical_runout_phase_rad)
              + surface_runout(theta_m, angles[i], settings.electrical_runout_mm,
                               settings.electrical_runout_phase_rad)
              + shaped_noise(rng, n_m, lvl * settings.prox_noise_mm, fs_m, rig.lowpass_hz,
                             order))
        volts = settings.prox_gap_v + settings.prox_sensitivity_v_per_mm * mm + hum(i)
        channels[name], clipped[name] = adc_quantise(
            _resample(t_m, analog(volts), t_rec, idx), settings.adc_bits, settings.adc_range_v)
        units[name] = "mm"
        scale[name] = lsb / settings.prox_sensitivity_v_per_mm
        offset[name] = -settings.prox_gap_v / settings.prox_sensitivity_v_per_mm

    if stator_present:
        acc_p = to_probe_frame(np.asarray(motion.stator_acceleration_m_s2), rig.spin) / G_M_S2
        for i, (name, part) in enumerate((("acc_x", acc_p.real), ("acc_y", acc_p.imag))):
            g = (part + settings.acc_offset_g[i]
                 + shaped_noise(rng, n_m, lvl * settings.acc_noise_g, fs_m, rig.lowpass_hz,
                                order))
            volts = settings.acc_sensitivity_v_per_g * g + hum(2 + i)
            channels[name], clipped[name] = adc_quantise(
                _resample(t_m, analog(volts), t_rec, idx), settings.adc_bits,
                settings.adc_range_v)
            units[name] = "g"
            scale[name] = lsb / settings.acc_sensitivity_v_per_g
            offset[name] = 0.0

    speed_m = np.asarray(motion.speed_hz, dtype=float)
    if idx is not None:
        theta_rec, speed_rec = theta_m[idx], speed_m[idx]
    else:
        from scipy.interpolate import CubicHermiteSpline

        theta_rec = CubicHermiteSpline(t_m, theta_m, 2 * math.pi * speed_m)(t_rec)
        speed_rec = np.interp(t_rec, t_m, speed_m)
    t_rel = t_rec - t_rec[0]
    pulses = gear_signal(
        t_rel, theta_rec, speed_rec, teeth=rig.gear_teeth,
        errors_rad=tooth_errors_rad(rig.gear_teeth, settings.gear_tooth_error_rms_rad,
                                    settings.hardware_seed),
        amplitude_v=settings.gear_amplitude_v, shape=settings.gear_shape,
        duty=settings.gear_duty, edge=settings.gear_edge, jitter_s=lvl * settings.gear_jitter_s,
        missing=settings.gear_missing_pulses, extra=settings.gear_extra_pulses, rng=rng,
        missing_teeth=rig.gear_missing_teeth)
    gear_v = pulses.volts
    if lvl * settings.gear_noise_v > 0:
        gear_v = gear_v + rng.normal(0.0, lvl * settings.gear_noise_v, gear_v.size)
    channels["gear"], clipped["gear"] = adc_quantise(gear_v, settings.adc_bits,
                                                     settings.adc_range_v)
    units["gear"], scale["gear"], offset["gear"] = "V", lsb, 0.0

    truth = _truth(motion, rig, settings, t_rec, idx, truth_detail, order, pulses, clipped)
    return Record.from_arrays(
        channels, units, sample_rate_hz, stator_present=stator_present, scale=scale,
        offset=offset, truth=truth, nominal_speed_hz=nominal_speed_hz,
        description=description, source=source, extra=extra)


def round_significant(x: np.ndarray, bits: int) -> np.ndarray:
    """``x`` as float32 rounded to ``bits`` significant bits (to nearest, ties away from 0).

    Zeros stay zero and the relative change is at most ``2^-bits``; the dropped low
    mantissa bits are zero, so a compressor (HDF5 shuffle + gzip) packs the array tightly.
    """
    if not 1 <= bits <= 24:
        raise ValueError(f"bits must be 1..24, got {bits}")
    f = np.ascontiguousarray(x, dtype=np.float32)
    drop = 24 - bits
    if drop == 0:
        return f.copy()
    u = f.view(np.uint32)
    # adding half of the dropped range rounds the magnitude; a carry moves into the exponent
    # (still exact: the next power of two); the sign bit is never touched for finite input
    r = (u + np.uint32(1 << (drop - 1))) & np.uint32(~((1 << drop) - 1) & 0xFFFFFFFF)
    return r.view(np.float32)


def _truth(motion: Motion, rig: Rig, settings: SensorSettings, t_rec: np.ndarray,
           idx: np.ndarray | None, detail: str, order: int, pulses: Any,
           clipped: Mapping[str, int]) -> Truth:
    t_m = np.asarray(motion.time_s, dtype=float)

    def smooth(y: np.ndarray) -> np.ndarray:
        y = np.asarray(y, dtype=float)
        return _resample(t_m, y, t_rec, idx).astype(np.float32)

    def force(y: np.ndarray) -> np.ndarray:
        # linear between motion samples: a cubic would ring at the corners where contact
        # starts and ends (a negative normal force out of contact)
        y = np.asarray(y, dtype=float)
        v = y[idx] if idx is not None else np.interp(t_rec, t_m, y)
        return round_significant(v, FORCE_SIGNIFICANT_BITS)

    regime = np.asarray(_nearest(t_m, np.asarray(motion.regime), t_rec, idx))
    if regime.size and (regime.min() < 0 or regime.max() >= len(REGIMES)):
        raise SettingsError(f"regime codes outside 0..{len(REGIMES) - 1}",
                            field="motion.regime")
    arrays: dict[str, np.ndarray] = {
        "speed_hz": smooth(motion.speed_hz),
        # quantised to 2^-10 Hz (~1 mHz, far below any estimator's resolution): the low
        # mantissa bits are zero and the array compresses tenfold
        "whirl_hz": (np.round(smooth(motion.whirl_hz).astype(np.float64) * _WHIRL_QUANTUM)
                     / _WHIRL_QUANTUM).astype(np.float32),
        "regime": regime.astype(np.uint8),
        "in_contact": np.asarray(_nearest(t_m, np.asarray(motion.in_contact), t_rec, idx),
                                 dtype=bool),
        "normal_force_n": force(motion.normal_force_n),
        "tangential_force_n": force(motion.tangential_force_n),
    }
    if detail == "full":
        rotor = to_probe_frame(np.asarray(motion.rotor_m), rig.spin)
        stator = to_probe_frame(np.asarray(motion.stator_m), rig.spin)
        arrays.update(rotor_x_m=smooth(rotor.real), rotor_y_m=smooth(rotor.imag),
                      stator_x_m=smooth(stator.real), stator_y_m=smooth(stator.imag),
                      slip_velocity_m_s=smooth(motion.slip_velocity_m_s))
    attrs: dict[str, Any] = {k: v for k, v in motion.attrs.items()
                             if isinstance(v, (int, float, str, bool, np.number))}
    attrs.update(
        spin=rig.spin, lowpass_hz=float(rig.lowpass_hz), lowpass_order=int(order),
        record_start_time_s=float(t_rec[0]), gear_teeth_passed=int(pulses.n_teeth_passed),
        gear_missing_pulses=int(pulses.missing_times_s.size),
        gear_extra_pulses=int(pulses.extra_times_s.size),
        # lists, not arrays: every layout's writer can store a list of floats
        gear_missing_times_s=[float(x) for x in pulses.missing_times_s],
        gear_extra_times_s=[float(x) for x in pulses.extra_times_s],
        sensor_settings_json=json.dumps(settings.to_dict()),
        **{f"adc_clipped_{k}": int(v) for k, v in clipped.items()},
    )
    return Truth(arrays=arrays, attrs=attrs)

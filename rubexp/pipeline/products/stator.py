"""Stator products: acceleration, its double integration (lines and residual), relative orbit.

The stator displacement is the acceleration's steady lines integrated exactly (searched above
half the high-pass at ``highpass_fraction`` of the lowest speed) plus the rest (impacts, any
non-steady motion, and the accelerometer's noise) integrated in the frequency domain with its
own high-pass at ``residual_highpass_fraction`` of the lowest speed. Integrated white
acceleration noise has a displacement spectrum falling as ``f^-4``: nearly all of it lies
within 1.5 times that high-pass, where :func:`rubexp.analysis.kinematics.lowband_noise`
measures it. Raising the residual high-pass lowers that noise (as ``hp^-1.5``) but removes
real non-steady motion below it (a beating coupled mode, say), so it stays at the lines'.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from rubexp.pipeline.graph import Context, product
from rubexp.pipeline.settings import ProcessSettings

if TYPE_CHECKING:
    from rubexp.signal.mains import MainsHum

__all__ = ["StatorParts", "highpasses", "settling_samples", "one_axis_stator",
           "ONE_AXIS_FLOOR"]


@dataclass(frozen=True)
class StatorParts:
    """The stator's displacement in its two integration paths (their sum is the motion)."""

    lines: np.ndarray
    residual: np.ndarray
    #: the residual path's high-pass (Hz) and samples it needs to settle at the record's start
    #: and end (a ramp's differ: its high-pass follows the speed)
    residual_highpass_hz: float
    settling_samples: int
    #: the acceleration left after its lines (m/s^2): noise, impacts, transients
    acc_residual: np.ndarray
    settling_samples_end: int = -1
    #: the stator's motion below the lines' high-pass, from the rotor's force balance
    #: (:func:`rubexp.analysis.forces.quasi_static_stator`; None: not estimated, a ramp)
    quasi_static: np.ndarray | None = None

    @property
    def settling_end(self) -> int:
        """Samples the residual path needs to settle at the record's end."""
        return self.settling_samples if self.settling_samples_end < 0 else \
            self.settling_samples_end

    @property
    def steady(self) -> np.ndarray:
        """The steady lines and the quasi-static motion (what needs no settling)."""
        return self.lines if self.quasi_static is None else self.lines + self.quasi_static

    @property
    def total(self) -> np.ndarray:
        z = self.steady + self.residual
        return z - z.mean()


def highpasses(speed_hz: np.ndarray, st: ProcessSettings, duration_s: float
                ) -> tuple[float, float]:
    """The lines' and the residual path's high-passes for a stretch of ``duration_s``.

    The residual path settles in three periods of its high-pass at each end; a record too
    short for that at ``residual_highpass_fraction`` of the speed gets the lowest high-pass
    that settles within a quarter of it at each end (``13 / duration``), so half of every
    record is usable: its steady lines are integrated exactly all the same, and only
    non-steady stator motion below that high-pass is left out.
    """
    lowest = float(np.percentile(speed_hz, 1))
    hp = max(st.highpass_fraction * lowest, 0.2)
    # 13 / T rather than 12 / T: the settling is rounded up to whole samples
    hp_res = max(st.residual_highpass_fraction * lowest, 0.2, 13.0 / duration_s)
    return hp, hp_res


def settling_samples(sample_rate_hz: float, residual_highpass_hz: float) -> int:
    """Samples at each end of an integrated stretch where the residual path settles
    (3 periods of its high-pass)."""
    return int(np.ceil(3.0 * sample_rate_hz / residual_highpass_hz))


def _integrate(acc: np.ndarray, speed_hz: np.ndarray, fs: float, st: ProcessSettings,
               lowpass_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float]:
    """The integration's parts, and its lines' and residual path's high-passes."""
    from rubexp.signal.integrate_lines import double_integrate_lines

    hp, hp_res = highpasses(speed_hz, st, acc.shape[0] / fs)
    p = double_integrate_lines(acc, fs, highpass_hz=hp, lowpass_hz=lowpass_hz,
                               residual_highpass_hz=hp_res, parts=True)
    return p.lines, p.residual, p.acc_residual, hp, hp_res


@product("stator_acc_raw", "record", needs=("record",))
def _stator_acc_raw(ctx: Context) -> np.ndarray | None:
    """Stator acceleration as measured, spin frame, m/s^2 (None for stator-free records)."""
    from rubexp.io.ingest import spin_frame

    rec = ctx["record"]
    if not (rec.has("acc_x") or rec.has("acc_y")):
        return None
    if not (rec.has("acc_x") and rec.has("acc_y")):
        ax, ay = one_axis_stator(rec.si("acc_x") if rec.has("acc_x") else None,
                                 rec.si("acc_y") if rec.has("acc_y") else None,
                                 rec.si("prox_x"), rec.si("prox_y"))
        return spin_frame(ax, ay, ctx.rig.spin)
    return spin_frame(rec.si("acc_x"), rec.si("acc_y"), ctx.rig.spin)


@product("mains_hum", "record", needs=("record", "stator_acc_raw", "rotor_orbit", "speed"))
def _mains_hum(ctx: Context) -> MainsHum | None:
    """The mains hum on the accelerometers, told from motion by the rotor
    (:func:`rubexp.signal.mains.remove_mains_hum`; None for stator-free records)."""
    from rubexp.signal.mains import remove_mains_hum

    acc = ctx["stator_acc_raw"]
    if acc is None:
        return None
    rec = ctx["record"]
    speed = np.asarray(ctx["speed"].speed_hz, dtype=float)
    return remove_mains_hum(acc, ctx["rotor_orbit"], rec.sample_rate_hz, ctx.rig,
                            shaft_hz=(float(np.min(speed)), float(np.max(speed))))


@product("stator_acc", "record", needs=("mains_hum",))
def _stator_acc(ctx: Context) -> np.ndarray | None:
    """Stator acceleration, spin frame, m/s^2, without the cables' mains hum (None for
    stator-free records)."""
    hum = ctx["mains_hum"]
    return None if hum is None else hum.acc


#: Rotor lines weaker than this fraction of the orbit's strongest carry no stator axis over
#: (their gain would be the ratio of two noises).
ONE_AXIS_FLOOR = 1e-3


def one_axis_stator(acc_x: np.ndarray | None, acc_y: np.ndarray | None,
                    prox_x: np.ndarray, prox_y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both stator axes from one accelerometer, through the rotor's orbit.

    A stator driven by its rotor (through the contact) moves, at each frequency line, as the
    rotor's orbit times one complex gain: ``Z_s(f) = G(f) Z_r(f)`` line by line. When each
    line whirls in one sense (a circular whirl, forward or backward), the gain of the present
    axis, ``G = A(f) / P(f)`` against the probe on the same axis, carries over exactly to the
    other axis: ``A_other(f) = G(f) P_other(f)`` (both senses, the sign worked out in the
    conjugates). It is not exact for a line that whirls both ways with different gains (an
    elliptic stator orbit) and misses what the stator does on its own (ringing at its natural
    frequency, impacts): the pipeline flags such records (``flag_one_accelerometer``) and caps
    their confidence. Lines of the rotor below :data:`ONE_AXIS_FLOOR` of its strongest carry
    nothing (a Tikhonov floor on the ratio).
    """
    if acc_x is None and acc_y is None:
        raise ValueError("no accelerometer")
    have, probe, other = ((acc_x, prox_x, prox_y) if acc_x is not None
                          else (acc_y, prox_y, prox_x))
    assert have is not None
    n = have.shape[0]
    a = np.fft.rfft(have - have.mean())
    p = np.fft.rfft(probe - probe.mean())
    q = np.fft.rfft(other - other.mean())
    floor = (ONE_AXIS_FLOOR * float(np.abs(p).max(initial=0.0))) ** 2
    gain = a * np.conj(p) / (np.abs(p) ** 2 + (floor if floor > 0 else 1.0))
    rebuilt = np.fft.irfft(gain * q, n)
    return (have, rebuilt) if acc_x is not None else (rebuilt, have)


@product("stator_parts", "record", needs=("record", "stator_acc", "speed", "windows",
                                          "rotor_orbit"))
def _stator_parts(ctx: Context) -> StatorParts | None:
    """The stator's displacement, lines and residual apart (see the module notes).

    A steady record is integrated whole. A ramp's lines are only steady over a window, so it
    is integrated block by block: each block of ``window_step_s`` padded on either side by
    the residual path's settling time (at least half a window), its high-passes set by the
    lowest speed in that stretch, and only the block itself kept.
    """
    acc = ctx["stator_acc"]
    if acc is None:
        return None
    rec = ctx["record"]
    st = ctx.settings
    fs = rec.sample_rate_hz
    speed = ctx["speed"].speed_hz
    lp = ctx.rig.lowpass_hz
    if not ctx["windows"].ramp:
        from rubexp.analysis.forces import quasi_static_stator

        lines, resid, acc_res, hp, hp_res = _integrate(acc, speed, fs, st, lp)
        qs = (quasi_static_stator(ctx["rotor_orbit"], fs, ctx.rig, hp)
              if st.quasi_static_stator else None)
        return StatorParts(lines, resid, hp_res, settling_samples(fs, hp_res), acc_res,
                           quasi_static=qs)
    n = acc.shape[0]
    block = max(int(round(st.window_step_s * fs)), 1)
    lines = np.empty(n, dtype=complex)
    resid = np.empty(n, dtype=complex)
    acc_res = np.empty(n, dtype=complex)
    hp_end = hp_first = hp_last = 0.0
    for b0 in range(0, n, block):
        b1 = min(b0 + block, n)
        _, hp_res = highpasses(speed[b0:b1], st, n / fs)
        pad = int(round(max(0.5 * st.window_s, 3.0 / hp_res) * fs))
        j0, j1 = max(0, b0 - pad), min(n, b1 + pad)
        zl, zr, ar, _, _ = _integrate(acc[j0:j1], speed[j0:j1], fs, st, lp)
        lines[b0:b1] = zl[b0 - j0: b1 - j0]
        resid[b0:b1] = zr[b0 - j0: b1 - j0]
        acc_res[b0:b1] = ar[b0 - j0: b1 - j0]
        hp_end = hp_res if b0 == 0 else min(hp_end, hp_res)
        hp_first = hp_res if b0 == 0 else hp_first
        hp_last = hp_res
    return StatorParts(lines - lines.mean(), resid - resid.mean(), hp_end,
                       settling_samples(fs, hp_first), acc_res, settling_samples(fs, hp_last))


@product("stator_orbit", "record", needs=("stator_parts",))
def _stator_orbit(ctx: Context) -> np.ndarray | None:
    """Stator displacement (spin frame, m, mean removed)."""
    parts = ctx["stator_parts"]
    return None if parts is None else parts.total


@product("relative_orbit", "record", needs=("rotor_orbit", "stator_orbit"))
def _relative_orbit(ctx: Context) -> np.ndarray | None:
    """Rotor relative to stator (the clearance is measured on this orbit)."""
    zs = ctx["stator_orbit"]
    return None if zs is None else ctx["rotor_orbit"] - zs

"""1X vectors of stator-free baseline records with one phase reference across the run.

A 60-tooth gear has no once-per-revolution mark, so each record's shaft angle starts at
whichever tooth passed first: its 1X phase is known only up to a whole tooth (k * 6 deg).
Real gears are not perfect, and the pattern of tooth-spacing errors is a signature of the
gear: circular cross-correlation of the per-tooth interval pattern of two records tells
which tooth each started on, and so aligns their shaft angles. When the signature is too weak
to decide (a near-perfect gear, heavy jitter), the vectors' phases are marked unreliable.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["tooth_signature", "tooth_offset", "baseline_vectors", "ToothAlignment"]


def tooth_signature(pulse_times_s: np.ndarray, teeth: int) -> np.ndarray | None:
    """Mean relative interval error per tooth, starting at the record's first pulse.

    Intervals are detrended by a running mean over one revolution (removing speed changes);
    None when fewer than two whole revolutions are available.
    """
    t = np.asarray(pulse_times_s, dtype=float)
    dt = np.diff(t)
    n_rev = dt.size // teeth
    if n_rev < 2:
        return None
    dt = dt[: n_rev * teeth]
    kernel = np.ones(teeth) / teeth
    trend = np.convolve(np.pad(dt, (teeth // 2, teeth - 1 - teeth // 2), mode="edge"),
                        kernel, mode="valid")
    rel = dt / trend - 1.0
    return rel.reshape(n_rev, teeth).mean(axis=0)


@dataclass(frozen=True)
class ToothAlignment:
    """Offset (in teeth) of a record's first pulse in the reference numbering."""

    offset: int
    score: float  # normalised correlation at the best offset
    distinct: bool  # best clearly above the runner-up


def tooth_offset(sig_ref: np.ndarray, sig: np.ndarray) -> ToothAlignment:
    """Offset m such that tooth j of ``sig`` is tooth (j + m) mod teeth of ``sig_ref``."""
    a = sig_ref - sig_ref.mean()
    b = sig - sig.mean()
    # corr[m] = sum_j a[(j + m) % n] * b[j]
    corr = np.real(np.fft.ifft(np.fft.fft(a) * np.conj(np.fft.fft(b))))
    norm = float(np.linalg.norm(a) * np.linalg.norm(b)) or 1.0
    order = np.argsort(corr)[::-1]
    best, second = corr[order[0]] / norm, corr[order[1]] / norm
    return ToothAlignment(int(order[0]), float(best),
                          bool(best > 0.5 and best - second > 0.2))


def baseline_vectors(records: Sequence[Any], rig: Any, run_ctx: Any
                     ) -> tuple[list[float], list[complex], list[tuple[str, str]],
                                list[tuple[str, str]]]:
    """1X forward vectors (m) of stator-free records, in one shaft-angle reference.

    Returns the mean speeds, the vectors, the failures (file, message: records that could
    not be read) and the warnings (records left out of the fit because their tooth alignment
    is not distinct, so their phase is unknown).
    """
    from rubexp._validate import RubexpError
    from rubexp.io.ingest import DEFAULT_LOWPASS_ORDER
    from rubexp.pipeline.graph import Context
    from rubexp.signal.filters import analog_lowpass_response
    from rubexp.signal.spectrum import synchronous_vector

    speeds: list[float] = []
    vecs: list[complex] = []
    failures: list[tuple[str, str]] = []
    warnings: list[tuple[str, str]] = []
    ref_sig: np.ndarray | None = None
    teeth = rig.gear_teeth
    for rec in records:
        ctx = Context("record", {"raw_record": rec}, parent=run_ctx)
        try:
            speed = ctx.get("speed")
            z = ctx.get("rotor_orbit")
        except RubexpError as exc:
            failures.append((rec.source, str(exc)))
            continue
        if speed.source != "gear":
            failures.append((rec.source, "gear unusable: no shaft angle for the 1X vector"))
            continue
        g = speed.gear
        v = complex(synchronous_vector(z, np.asarray(g.shaft_angle_rad)))
        # undo the acquisition's analog low-pass at 1X (its phase lag grows with speed)
        f1 = float(np.mean(speed.speed_hz))
        v /= complex(analog_lowpass_response(f1, rig.lowpass_hz,
                                             rig.lowpass_order or DEFAULT_LOWPASS_ORDER)[0])
        sig = tooth_signature(np.asarray(g.pulse_times_s), teeth)
        if sig is not None:
            if ref_sig is None:
                ref_sig = sig
            else:
                al = tooth_offset(ref_sig, sig)
                if not al.distinct:
                    warnings.append((rec.source, "left out of the eccentricity fit: 1X phase "
                                     "not aligned, gear tooth signature too weak "
                                     f"(score {al.score:.2f})"))
                    continue
                v *= np.exp(-2j * np.pi * al.offset / teeth)
        speeds.append(f1)
        vecs.append(v)
    return speeds, vecs, failures, warnings

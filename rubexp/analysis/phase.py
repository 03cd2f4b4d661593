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

import numpy as np

__all__ = ["tooth_signature", "tooth_offset", "ToothAlignment", "BaselinePoint",
           "synchronous_vector_corrected", "align_baseline_vectors"]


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


@dataclass(frozen=True)
class BaselinePoint:
    """One stator-free record's 1X vector, before the records are put in one phase reference.

    Attributes
    ----------
    source : str
        The record's file (named in warnings).
    speed_hz : float
        Its mean shaft speed.
    vector_m : complex
        Forward 1X vector (0-peak, m) against the record's own shaft angle, corrected for the
        acquisition's analog low-pass (:func:`synchronous_vector_corrected`).
    pulse_times_s : ndarray
        Its gear pulse times (for the tooth signature).
    absolute_phase : bool
        The shaft angle is referenced to a once-per-revolution mark (a keyphasor or a
        missing-tooth gap): the vector needs no alignment.
    """

    source: str
    speed_hz: float
    vector_m: complex
    pulse_times_s: np.ndarray
    absolute_phase: bool = False


def synchronous_vector_corrected(z: np.ndarray, shaft_angle_rad: np.ndarray, speed_hz: float,
                                 lowpass_hz: float, lowpass_order: int) -> complex:
    """Forward 1X vector of ``z`` with the acquisition's analog low-pass undone at 1X.

    The filter's phase lag grows with speed (about ``-2.6 f / f_c`` rad for order 4) and
    would otherwise bend a Jeffcott fit's damping.
    """
    from rubexp.signal.filters import analog_lowpass_response
    from rubexp.signal.spectrum import synchronous_vector

    v = complex(synchronous_vector(z, np.asarray(shaft_angle_rad)))
    return v / complex(analog_lowpass_response(speed_hz, lowpass_hz, lowpass_order)[0])


def align_baseline_vectors(points: Sequence[BaselinePoint], teeth: int
                           ) -> tuple[list[float], list[complex], list[tuple[str, str]]]:
    """Put baseline 1X vectors in one shaft-angle reference by their gear tooth signatures.

    The first record with a signature is the reference; each other record's vector is
    rotated by the tooth offset that best matches its signature. A record whose alignment is
    not distinct is left out with a warning (its phase is unknown). Records with an absolute
    phase reference are taken as they are.

    Returns
    -------
    speeds_hz, vectors_m : list
        The records kept, in order.
    warnings : list of (source, message)
        The records left out, and why.
    """
    speeds: list[float] = []
    vecs: list[complex] = []
    warnings: list[tuple[str, str]] = []
    ref_sig: np.ndarray | None = None
    for pt in points:
        v = complex(pt.vector_m)
        if not pt.absolute_phase:
            sig = tooth_signature(np.asarray(pt.pulse_times_s), teeth)
            if sig is not None:
                if ref_sig is None:
                    ref_sig = sig
                else:
                    al = tooth_offset(ref_sig, sig)
                    if not al.distinct:
                        warnings.append((pt.source, "left out of the eccentricity fit: 1X phase "
                                         "not aligned, gear tooth signature too weak "
                                         f"(score {al.score:.2f})"))
                        continue
                    v *= np.exp(-2j * np.pi * al.offset / teeth)
        speeds.append(float(pt.speed_hz))
        vecs.append(v)
    return speeds, vecs, warnings

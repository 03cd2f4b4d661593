"""1X vectors of stator-free baseline records with one phase reference across the run.

A 60-tooth gear has no once-per-revolution mark, so each record's shaft angle starts at
whichever tooth passed first: its 1X phase is known only up to a whole tooth (k * 6 deg).
Real gears are not perfect, and the pattern of tooth-spacing errors is a signature of the
gear: circular cross-correlation of the per-tooth interval pattern of two records tells
which tooth each started on, and so aligns their shaft angles. When the signature is too weak
to decide (a near-perfect gear, heavy jitter, too few samples per tooth), the record keeps a
phase reference of its own: the eccentricity fit then takes its 1X amplitudes
(:mod:`rubexp.analysis.baseline_fit`), as it does for a record whose gear gives no shaft angle
at all.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["tooth_signature", "tooth_offset", "ToothAlignment", "BaselinePoint",
           "synchronous_vector_corrected", "synchronous_vectors_corrected", "phase_groups",
           "align_baseline_vectors", "ABSOLUTE_GROUP", "TOOTH_GROUP"]

#: Phase group of the records referenced to a once-per-revolution mark, and of those aligned
#: to the run's reference record by the tooth signature (:func:`phase_groups`); every other
#: record has a group of its own.
ABSOLUTE_GROUP = -1
TOOTH_GROUP = 0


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
        acquisition's analog low-pass (:func:`synchronous_vectors_corrected`).
    pulse_times_s : ndarray
        Its gear pulse times (for the tooth signature; empty without a shaft angle).
    absolute_phase : bool
        The shaft angle is referenced to a once-per-revolution mark (a keyphasor or a
        missing-tooth gap): the vector needs no alignment.
    backward_m : complex
        Backward 1X vector (m), likewise.
    speed_source : str
        Where the speed came from (``gear``, ``orbit_1x``, ``nominal``): without the gear the
        shaft angle is ``2 pi f t`` from an unknown start, the vectors' phases unknown.
    """

    source: str
    speed_hz: float
    vector_m: complex
    pulse_times_s: np.ndarray
    absolute_phase: bool = False
    backward_m: complex = 0j
    speed_source: str = "gear"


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


def synchronous_vectors_corrected(z: np.ndarray, shaft_angle_rad: np.ndarray,
                                  speed_hz: float, lowpass_hz: float, lowpass_order: int
                                  ) -> tuple[complex, complex]:
    """Forward and backward 1X vectors of ``z`` with the analog low-pass undone at 1X.

    The same real filter acts on both probes, so it multiplies the forward 1X by its response
    ``H(f)`` and the backward one by ``H(-f) = conj(H(f))``.
    """
    from rubexp.signal.filters import analog_lowpass_response
    from rubexp.signal.spectrum import order_vectors

    v = order_vectors(z, np.asarray(shaft_angle_rad), (1.0, -1.0))
    h = complex(analog_lowpass_response(speed_hz, lowpass_hz, lowpass_order)[0])
    return complex(v[1.0]) / h, complex(v[-1.0]) / h.conjugate()


def phase_groups(points: Sequence[BaselinePoint], teeth: int
                 ) -> tuple[list[BaselinePoint], list[int], list[tuple[str, str]]]:
    """Which baseline records share a shaft-angle reference, and which keep their own.

    Records with an absolute phase share :data:`ABSOLUTE_GROUP`. Among the others, the first
    with a tooth signature is the reference, and each whose signature matches it distinctly
    (:func:`tooth_offset`) joins :data:`TOOTH_GROUP`, its vectors turned by its tooth offset
    ``m`` (forward by ``exp(-2 pi i m / teeth)``, backward by the conjugate). A record
    whose signature does not match, or that has no shaft angle from its gear, is a group of
    its own (its amplitudes only), with a note.

    Returns
    -------
    points : list of BaselinePoint
        The records, their vectors in their group's reference.
    groups : list of int
        Per record, its phase group.
    notes : list of (source, message)
        The records whose 1X phase is their own, and why.
    """
    out: list[BaselinePoint] = []
    groups: list[int] = []
    notes: list[tuple[str, str]] = []
    ref_sig: np.ndarray | None = None
    for i, pt in enumerate(points):
        if pt.absolute_phase:
            out.append(pt)
            groups.append(ABSOLUTE_GROUP)
            continue
        sig = (tooth_signature(np.asarray(pt.pulse_times_s), teeth)
               if pt.speed_source == "gear" else None)
        why = None
        if pt.speed_source != "gear":
            why = f"no shaft angle from the gear (speed from {pt.speed_source})"
        elif sig is None:
            why = "gear tooth signature not measured (fewer than two revolutions)"
        elif ref_sig is None:
            ref_sig = sig
        else:
            al = tooth_offset(ref_sig, sig)
            if al.distinct:
                turn = complex(np.exp(-2j * np.pi * al.offset / teeth))
                pt = dataclasses.replace(pt, vector_m=complex(pt.vector_m) * turn,
                                         backward_m=complex(pt.backward_m) * turn.conjugate())
            else:
                why = f"1X phase not aligned, gear tooth signature too weak (score {al.score:.2f})"
        out.append(pt)
        if why is None:
            groups.append(TOOTH_GROUP)
        else:
            groups.append(TOOTH_GROUP + 1 + i)
            notes.append((pt.source, f"{why}: its 1X amplitude only in the eccentricity fit"))
    return out, groups, notes


def align_baseline_vectors(points: Sequence[BaselinePoint], teeth: int
                           ) -> tuple[list[float], list[complex], list[tuple[str, str]]]:
    """The records that share the run's tooth-aligned (or absolute) phase reference, their
    forward vectors in it, and notes on the rest (:func:`phase_groups`)."""
    pts, groups, notes = phase_groups(points, teeth)
    kept = [p for p, g in zip(pts, groups, strict=True) if g in (TOOTH_GROUP, ABSOLUTE_GROUP)]
    return [p.speed_hz for p in kept], [complex(p.vector_m) for p in kept], notes

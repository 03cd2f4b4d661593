"""Ingestion: a record in SI, low-passed like the acquisition, and the one spin-frame mapping.

:func:`spin_frame` is the only place that applies the rig's spin direction: every forward
whirl comes out at positive frequency whatever the probes' order.

:func:`prepare` returns a record in SI (m, m/s^2, V, scale 1, offset 0) whose four vibration
channels carry the acquisition's low-pass. The acquisition's analog low-pass at
``rig.lowpass_hz`` has already removed content above it from measured records, but a record
sampled much faster than that (a simulated one, or one acquired without the filter) still
holds content between ``lowpass_hz`` and Nyquist. Rule: when
``sample_rate_hz / 2 > LOWPASS_MARGIN * lowpass_hz`` the vibration channels get a zero-phase
Butterworth low-pass at ``lowpass_hz`` of order ``rig.effective_lowpass_order`` (4 when unknown),
``sosfiltfilt``, so its magnitude is ``|H|^2``: -6 dB at ``lowpass_hz``, flat below (order 4:
attenuation below 1e-4 at 0.3 ``lowpass_hz``), no phase shift. Otherwise the band between
``lowpass_hz`` and Nyquist is under 10 % of ``lowpass_hz`` wide and already at the analog
filter's edge, and nothing is done. The filter is designed by
:func:`rubexp.signal.filters.butterworth_sos`; when float64 cannot represent it for this
record (``lowpass_hz`` a vanishing fraction of ``sample_rate_hz``, or ``lowpass_order`` beyond
:data:`~rubexp.signal.filters.MAX_ORDER`) :func:`prepare` refuses the record with a
:class:`RecordError` naming both settings, instead of failing later on the samples.

Either way the decision is a ``lowpass`` :class:`~rubexp.record.ProcessingStep`, and a filtered
record carries ``lowpass_applied_hz`` / ``lowpass_applied_order``: a record that already has
them is not filtered twice (and one low-passed otherwise than the rig asks is refused). The
gear channel is never filtered: its 60 pulses per revolution lie far above the low-pass.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rubexp._validate import RecordError, RigError, RubexpError, check_option
from rubexp.record import (
    VIBRATION_CHANNELS,
    ChannelInfo,
    ProcessingStep,
    Record,
    Truth,
    channel_kind,
)
from rubexp.rig import Rig
from rubexp.signal.filters import MAX_ORDER, FilterDesignError, butterworth_sos

__all__ = ["spin_frame", "prepare", "lowpass_needed", "lowpass_sos", "LOWPASS_MARGIN",
           "PreparedBackend", "SI_UNITS"]

#: Nyquist must exceed the low-pass corner by this factor for ingestion to filter.
LOWPASS_MARGIN = 1.1
#: SI unit of each channel kind.
SI_UNITS: dict[str, str] = {"displacement": "m", "acceleration": "m/s^2", "voltage": "V"}
#: What the low-pass is, for the provenance.
LOWPASS_DESIGN = "zero-phase Butterworth (sosfiltfilt)"


def spin_frame(x: ArrayLike, y: ArrayLike, spin: Literal["x_to_y", "y_to_x"]) -> NDArray:
    """The complex whirl coordinate in which forward whirl has positive frequency.

    Parameters
    ----------
    x, y : array_like
        The two orthogonal probe (or accelerometer) signals, same shape.
    spin : {"x_to_y", "y_to_x"}
        The rig's spin direction (``rig.spin``): the rotor turns from the x probe towards the
        y probe, or from y towards x.

    Returns
    -------
    complex ndarray
        ``z = x + i y`` for ``x_to_y``; ``z = x - i y = conj(x + i y)`` for ``y_to_x``.

    Notes
    -----
    With ``x_to_y`` spin is counter-clockwise in the (x, y) plane, and a forward circular whirl
    ``x = R cos(w t)``, ``y = R sin(w t)`` gives ``z = R exp(+i w t)``. With ``y_to_x`` spin is
    clockwise: forward whirl is ``x = R cos(w t)``, ``y = -R sin(w t)``, and ``x - i y = R
    exp(+i w t)`` again. Full spectra, orbits and whirl frequencies all start from this one
    function, so the spin direction is applied exactly once.
    """
    check_option(spin, ("x_to_y", "y_to_x"), "spin", error=RigError)
    xa = np.asarray(x, dtype=np.float64)
    ya = np.asarray(y, dtype=np.float64)
    if xa.shape != ya.shape:
        raise RecordError(f"x has shape {xa.shape} but y has {ya.shape}", field="x, y",
                          expected="two signals of the same shape")
    return xa + 1j * ya if spin == "x_to_y" else xa - 1j * ya


def lowpass_needed(sample_rate_hz: float, lowpass_hz: float) -> bool:
    """Whether :func:`prepare` filters a record of ``sample_rate_hz`` (see the module rule)."""
    return sample_rate_hz / 2 > LOWPASS_MARGIN * lowpass_hz


@dataclass(frozen=True, eq=False)
class PreparedBackend:
    """Serves SI samples of ``record``, the vibration channels through ``sos`` (zero-phase).

    Holds the original record (picklable when its backend is) and filters on each read.
    """

    record: Record
    sos: NDArray | None
    filtered: tuple[str, ...]
    #: quality flags of the channels read so far (clipping, flat: found while converting,
    #: so checking them costs no second read)
    flags: dict[str, list[Any]] = field(default_factory=dict, compare=False, repr=False)

    def read_channel(self, name: str) -> NDArray:
        from rubexp.io.quality import channel_flags

        raw = self.record.raw(name)
        self.flags[name] = channel_flags(self.record, name, raw)
        x = self.record.data(name, raw) * self.record.channels[name].to_si
        if self.sos is None or name not in self.filtered:
            return x
        padlen = 3 * (2 * self.sos.shape[0] + 1)
        if x.shape[0] <= padlen:
            raise RecordError(f"too short to low-pass ({x.shape[0]} samples, need more "
                              f"than {padlen})", source=self.record.source,
                              field=f"channels/{name}")
        from scipy import signal as sps  # here: opening a record needs no scipy

        return sps.sosfiltfilt(self.sos, x)

    def read_truth(self) -> Truth | None:
        return self.record.truth()


def _rig_name(rig: Rig) -> str:
    return f"rig.toml {rig.source}" if rig.source else f"rig {rig.name!r}"


def lowpass_sos(record: Record, rig: Rig) -> NDArray:
    """The matching digital low-pass of ``record`` under ``rig`` as second-order sections.

    Raises
    ------
    RecordError
        Of ``record``, when the filter cannot be designed or would be numerically unstable
        for its ``sample_rate_hz`` with the rig's ``lowpass_hz`` and ``lowpass_order``; the
        message names the three and what would work.
    """
    fs = record.sample_rate_hz
    order = rig.effective_lowpass_order
    where = _rig_name(rig)
    try:
        return butterworth_sos(fs, rig.lowpass_hz, order, "lowpass")
    except FilterDesignError as exc:
        ratio = rig.lowpass_hz / fs
        need = ("" if exc.min_ratio is None else
                f"lowpass_hz / sample_rate_hz >= {exc.min_ratio:.2g} for lowpass_order "
                f"{order}: check this record's sample_rate_hz and lowpass_hz in rig.toml")
        raise RecordError(
            f"{fs:g} Hz cannot carry the matching digital low-pass at lowpass_hz = "
            f"{rig.lowpass_hz:g} Hz of lowpass_order {order} ({where}): lowpass_hz / "
            f"sample_rate_hz = {ratio:.3g}, and {exc.reason}", source=record.source,
            field="sample_rate_hz", expected=need or None) from exc
    except RubexpError as exc:  # the order (rate and cut-off are valid by now)
        raise RecordError(
            f"{order} cannot be designed as the matching digital low-pass of this record "
            f"({where}; sample_rate_hz = {fs:g} Hz): {exc.problem}", source=record.source,
            field="lowpass_order",
            expected=f"a Butterworth order from 1 to {MAX_ORDER} in rig.toml") from exc


def prepare(record: Record, rig: Rig) -> Record:
    """The record in SI with the acquisition's low-pass on its vibration channels.

    Parameters
    ----------
    record : Record
        A record as read (any stored units, scale and offset).
    rig : Rig
        Gives ``lowpass_hz`` and ``lowpass_order``.

    Returns
    -------
    Record
        A new record whose channels are in SI (scale 1, offset 0); samples are computed when
        read. Its ``steps`` gain an ``si`` step and a ``lowpass`` step (``applied`` true or
        false, with the cut-off, order, channels and the reason), and when it was filtered
        ``lowpass_applied_hz`` / ``lowpass_applied_order`` are set. The gear channel is
        passed through unchanged.

    Raises
    ------
    RecordError
        When the matching low-pass cannot be designed for this record (see
        :func:`lowpass_sos`), or the record was already low-passed by rubexp at another
        cut-off or order than the rig's.
    """
    if not isinstance(rig, Rig):
        raise RigError(f"got {type(rig).__name__}", field="rig", expected="a Rig")
    infos = {n: ChannelInfo(n, SI_UNITS[channel_kind(n)]) for n in record.channels}
    fs = record.sample_rate_hz
    if fs < 2.0 * rig.lowpass_hz:
        raise RecordError(
            f"{fs:g} Hz is below twice the acquisition's low-pass, lowpass_hz = "
            f"{rig.lowpass_hz:g} Hz in {_rig_name(rig)}: the band it passes would alias",
            source=record.source, field="sample_rate_hz",
            expected=f">= {2 * rig.lowpass_hz:g} Hz (an anti-aliased record is sampled at "
                     "twice its filter or faster): check sample_rate_hz and lowpass_hz")
    order = rig.effective_lowpass_order
    sos = None
    vib = tuple(n for n in VIBRATION_CHANNELS if n in record.channels)
    state: dict[str, Any] = {}
    common = {"cutoff_hz": float(rig.lowpass_hz), "order": order, "sample_rate_hz": fs}
    if record.lowpass_applied_hz is not None:
        done = (record.lowpass_applied_hz, record.lowpass_applied_order)
        if done != (rig.lowpass_hz, order):
            raise RecordError(
                f"already low-passed by rubexp at {done[0]:g} Hz of order {done[1]}, but "
                f"{_rig_name(rig)} asks for lowpass_hz = {rig.lowpass_hz:g} Hz of order "
                f"{order}", source=record.source, field="lowpass_applied_hz",
                expected="the record as read (prepare it once, with its own rig)")
        step = ProcessingStep("lowpass", {"applied": False, **common,
                                          "reason": "already low-passed by rubexp"})
    elif lowpass_needed(fs, rig.lowpass_hz):
        sos = lowpass_sos(record, rig)
        step = ProcessingStep("lowpass", {
            "applied": True, "design": LOWPASS_DESIGN, **common, "channels": vib,
            "reason": f"fs/2 = {fs / 2:g} Hz > {LOWPASS_MARGIN:g} x lowpass_hz",
            "gear": "not filtered"})
        state = {"lowpass_applied_hz": float(rig.lowpass_hz), "lowpass_applied_order": order}
    else:
        step = ProcessingStep("lowpass", {
            "applied": False, **common,
            "reason": (f"fs/2 = {fs / 2:g} Hz <= {LOWPASS_MARGIN:g} x lowpass_hz: nothing "
                       "above the acquisition's filter")})
    si_step = ProcessingStep("si", {
        "rule": "stored * scale + offset, to m, m/s^2, V",
        **{n: f"{i.units} * {i.scale:g} + {i.offset:g}" for n, i in record.channels.items()}})
    backend = PreparedBackend(record, sos, vib if sos is not None else ())
    out = record.with_step(si_step, channels=infos, backend=backend)
    return out.with_step(step, **state)

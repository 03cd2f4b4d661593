"""Ingestion: a record in SI, low-passed like the acquisition, and the one spin-frame mapping.

:func:`spin_frame` is the only place that applies the rig's spin direction: every forward
whirl comes out at positive frequency whatever the probes' order.

:func:`prepare` returns a record in SI (m, m/s^2, V, scale 1, offset 0) whose four vibration
channels carry the acquisition's low-pass. The acquisition's analog low-pass at
``rig.lowpass_hz`` has already removed content above it from measured records, but a record
sampled much faster than that (a simulated one, or one acquired without the filter) still
holds content between ``lowpass_hz`` and Nyquist. Rule: when
``sample_rate_hz / 2 > LOWPASS_MARGIN * lowpass_hz`` the vibration channels get a zero-phase
Butterworth low-pass at ``lowpass_hz`` of order ``rig.lowpass_order`` (4 when unknown),
``sosfiltfilt``, so its magnitude is ``|H|^2``: -6 dB at ``lowpass_hz``, flat below (order 4:
attenuation below 1e-4 at 0.3 ``lowpass_hz``), no phase shift. Otherwise the band between
``lowpass_hz`` and Nyquist is under 10 % of ``lowpass_hz`` wide and already at the analog
filter's edge, and nothing is done. Either way the decision is written to ``provenance``; a
record whose provenance already holds a low-pass step is not filtered twice. The gear channel
is never filtered: its 60 pulses per revolution lie far above the low-pass.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal as sps

from rubexp._validate import RecordError, RigError, check_option
from rubexp.record import VIBRATION_CHANNELS, ChannelInfo, Record, Truth, channel_kind
from rubexp.rig import Rig

__all__ = ["spin_frame", "prepare", "lowpass_needed", "LOWPASS_MARGIN", "DEFAULT_LOWPASS_ORDER",
           "PreparedBackend", "SI_UNITS"]

#: Nyquist must exceed the low-pass corner by this factor for ingestion to filter.
LOWPASS_MARGIN = 1.1
#: Butterworth order used when the rig does not state its low-pass order.
DEFAULT_LOWPASS_ORDER = 4
#: SI unit of each channel kind.
SI_UNITS: dict[str, str] = {"displacement": "m", "acceleration": "m/s^2", "voltage": "V"}
_STEP_PREFIX = "lowpass"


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
        return sps.sosfiltfilt(self.sos, x)

    def read_truth(self) -> Truth | None:
        return self.record.truth()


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
        read. ``provenance`` gains a ``si`` step and a ``lowpass`` step saying whether and how
        the vibration channels were filtered. The gear channel is passed through unchanged.
    """
    if not isinstance(rig, Rig):
        raise RigError(f"got {type(rig).__name__}", field="rig", expected="a Rig")
    infos = {n: ChannelInfo(n, SI_UNITS[channel_kind(n)]) for n in record.channels}
    already = any(p.startswith(_STEP_PREFIX) for p in record.provenance)
    fs = record.sample_rate_hz
    order = rig.lowpass_order or DEFAULT_LOWPASS_ORDER
    sos = None
    vib = tuple(n for n in VIBRATION_CHANNELS if n in record.channels)
    if already:
        step = "lowpass: not applied again (the record is already low-passed)"
    elif lowpass_needed(fs, rig.lowpass_hz):
        sos = sps.butter(order, rig.lowpass_hz, btype="lowpass", output="sos", fs=fs)
        step = (f"lowpass: zero-phase Butterworth order {order} at {rig.lowpass_hz:g} Hz "
                f"(sosfiltfilt) on {', '.join(vib)}; fs/2 = {fs / 2:g} Hz > "
                f"{LOWPASS_MARGIN:g} x {rig.lowpass_hz:g} Hz; gear not filtered")
    else:
        step = (f"lowpass: not applied (fs/2 = {fs / 2:g} Hz <= {LOWPASS_MARGIN:g} x "
                f"lowpass_hz = {rig.lowpass_hz:g} Hz: nothing above the acquisition's filter)")
    units = ", ".join(f"{n} {i.units}*{i.scale:g}+{i.offset:g}" for n, i in
                      record.channels.items())
    si_step = f"si: stored*scale+offset to SI ({units})"
    backend = PreparedBackend(record, sos, vib if sos is not None else ())
    out = record.with_step(si_step, channels=infos, backend=backend)
    return out.with_step(step)

"""The data object: a :class:`Record` of five channels, read lazily, with validated metadata.

A record holds the rotor proximeters ``prox_x``/``prox_y``, the stator accelerometers
``acc_x``/``acc_y`` (absent in stator-free records) and the ``gear`` pickup. Opening a record
reads its metadata only; samples are read from the backend when asked for and checked then
(NaN/Inf, length, dtype). Records are immutable: operations return new records.

Processing state is data: what rubexp did to a record is a tuple of :class:`ProcessingStep`
(``Record.steps``, a name and typed parameters) and typed state fields such as
``Record.lowpass_applied_hz``; decisions read those fields. ``Record.provenance`` is the human
text generated from the steps, for reading only (never parsed back).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from rubexp._validate import RecordError, RubexpError, check_number, check_option
from rubexp.sensors import CHANNELS, UNIT_NAMES, si_factor
from rubexp.vocabulary import REGIMES

__all__ = [
    "CHANNELS", "VIBRATION_CHANNELS", "REQUIRED_CHANNELS", "REGIMES", "UNITS_TO_SI",
    "ChannelInfo", "Truth",
    "Backend", "MemoryBackend", "Record", "ProcessingStep", "channel_kind", "Segment",
    "SliceBackend",
]

#: Allowed units per channel kind and their factor to SI (m, m/s^2, V); ``g`` is the standard
#: acceleration of gravity (:data:`rubexp.sensors.STANDARD_GRAVITY_M_S2`, exact by
#: definition). Readers also accept the other spellings of
#: :data:`rubexp.sensors.UNIT_ALIASES` and convert them to these.
UNITS_TO_SI: dict[str, dict[str, float]] = {
    kind: {u: si_factor(u) for u in names} for kind, names in UNIT_NAMES.items()}
#: The four channels behind the acquisition's analog low-pass.
VIBRATION_CHANNELS: tuple[str, ...] = ("prox_x", "prox_y", "acc_x", "acc_y")
#: The channels every record must hold: the rotor orbit (a line has no whirl direction).
#: Without the gear the speed comes from the orbit's 1X or the nominal speed; with one
#: accelerometer the stator is taken from one axis (both flagged, see the pipeline).
REQUIRED_CHANNELS: tuple[str, ...] = ("prox_x", "prox_y")


def channel_kind(name: str) -> str:
    """The physical kind of a channel: displacement, acceleration or voltage."""
    check_option(name, CHANNELS, "channel", error=RecordError)
    return {"p": "displacement", "a": "acceleration", "g": "voltage"}[name[0]]


@dataclass(frozen=True)
class ChannelInfo:
    """Metadata of one channel: physical = stored * scale + offset, in ``units``."""

    name: str
    units: str
    scale: float = 1.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        kind = channel_kind(self.name)
        check_option(self.units, UNITS_TO_SI[kind], f"{self.name}.units", error=RecordError)
        check_number(self.scale, f"{self.name}.scale", error=RecordError)
        check_number(self.offset, f"{self.name}.offset", error=RecordError)
        if self.scale == 0:
            raise RecordError("must not be 0", field=f"{self.name}.scale")

    @property
    def to_si(self) -> float:
        """Factor from the channel's physical unit to SI."""
        return UNITS_TO_SI[channel_kind(self.name)][self.units]


@dataclass(frozen=True)
class Truth:
    """What a simulator knows about a record: per-sample arrays and scalar attributes.

    Per-sample arrays (same length as the channels) include at least ``speed_hz``,
    ``whirl_hz`` (signed), ``regime`` (int codes into :data:`REGIMES`) and ``in_contact``;
    rubexp's simulator adds ``normal_force_n`` and ``tangential_force_n`` (always) and, with
    its full detail, ``slip_velocity_m_s``, ``rotor_x_m``, ``rotor_y_m``, ``stator_x_m``,
    ``stator_y_m``. ``attrs`` holds scalars such as ``eccentricity_m``.

    Contact forces: the force the rotor puts on the stator at the contact (the stator's
    excitation; the rotor feels its opposite), ``F = (N + i T) n`` with
    ``n = (z_r - z_s) / |z_r - z_s|`` the unit vector along the relative position, from the
    stator centre towards the rotor centre, and ``i n`` that vector turned a quarter turn in
    the spin direction. ``normal_force_n`` is ``N >= 0`` (0 out of contact: the rotor pushes
    the stator outwards along ``n``); ``tangential_force_n`` is ``T``, signed, positive when
    the friction drags the stator in the spin direction (the sense of the rotor's rotation,
    which is when the rotor's surface slides forward over the stator), ``|T| <= mu N``. Both
    are scalars in the contact frame, so they do not depend on the probe axes or on the
    rig's ``spin`` (in the probes' ``x + i y`` the force is ``(N + i T) n`` for ``x_to_y``
    and ``(N - i T) n`` for ``y_to_x``, with ``n`` in probe axes). They are the theory's
    ``normal_force_n`` / ``tangential_force_n`` (:func:`rubexp.theory.full_rub`) in steady
    full rub.
    """

    arrays: Mapping[str, np.ndarray]
    attrs: Mapping[str, Any] = field(default_factory=dict)

    def regime_names(self) -> np.ndarray:
        """Per-sample regime names."""
        return np.asarray(REGIMES, dtype=object)[np.asarray(self.arrays["regime"], dtype=int)]


class Backend(Protocol):
    """What a reader hands a :class:`Record`: samples on demand, in stored units.

    A backend may also offer ``read_slice(name, start, stop)`` (stored values of samples
    ``start:stop`` only, read from the file without the rest); :class:`SliceBackend` uses it
    when it is there and otherwise reads the whole channel and keeps the slice.
    """

    def read_channel(self, name: str) -> np.ndarray:
        """Stored values of one channel (before scale/offset)."""
        ...

    def read_truth(self) -> Truth | None:
        """The simulator's truth when the file holds one, else None."""
        ...


@dataclass(frozen=True)
class MemoryBackend:
    """A backend over arrays already in memory."""

    channels: Mapping[str, np.ndarray]
    truth: Truth | None = None

    def read_channel(self, name: str) -> np.ndarray:
        return np.asarray(self.channels[name])

    def read_slice(self, name: str, start: int, stop: int) -> np.ndarray:
        return np.asarray(self.channels[name])[start:stop]

    def read_truth(self) -> Truth | None:
        return self.truth


@dataclass(frozen=True)
class Segment:
    """Where a record that is a slice of a longer one lies in it (:meth:`Record.slice`).

    Attributes
    ----------
    offset : int
        First sample of the slice in the parent record.
    parent_n_samples : int
        Samples of the parent record.
    core_start, core_stop : int
        The samples of the slice (its own indices) that its analysis reports; the rest is
        padding, read so that filters and integrations settle before the core.
    index : int
        Which segment of the parent this is (0-based).
    """

    offset: int
    parent_n_samples: int
    core_start: int
    core_stop: int
    index: int = 0


@dataclass(frozen=True)
class SliceBackend:
    """Samples ``start:stop`` of another backend: through its ``read_slice`` when it has one
    (only those samples are read), else the whole channel read and the slice kept (a copy:
    the whole channel is freed at once)."""

    parent: Backend
    start: int
    stop: int
    parent_n_samples: int

    def read_channel(self, name: str) -> np.ndarray:
        read_slice = getattr(self.parent, "read_slice", None)
        if read_slice is not None:
            return np.asarray(read_slice(name, self.start, self.stop))
        whole = np.asarray(self.parent.read_channel(name))
        if whole.ndim != 1 or whole.shape[0] != self.parent_n_samples:
            return whole  # the record's length check names the problem
        return whole[self.start:self.stop].copy()

    def read_truth(self) -> Truth | None:
        truth = self.parent.read_truth()
        if truth is None:
            return None
        n = self.parent_n_samples
        return Truth({k: (np.asarray(v)[self.start:self.stop]
                          if np.ndim(v) == 1 and len(v) == n else v)
                      for k, v in truth.arrays.items()}, truth.attrs)


#: Python types a :class:`ProcessingStep` parameter may hold (and tuples of them).
_PARAM_TYPES: tuple[type, ...] = (str, bool, int, float, type(None))


def _clean_param(value: Any, name: str) -> Any:
    if isinstance(value, (list, tuple)):
        return tuple(_clean_param(v, name) for v in value)
    if isinstance(value, np.generic):
        value = value.item()
    if not isinstance(value, _PARAM_TYPES):
        raise RubexpError(f"got {type(value).__name__} {value!r}", field=name,
                          expected="str, int, float, bool, None or a tuple of those")
    return value


def _param_text(value: Any) -> str:
    if isinstance(value, tuple):
        return "(" + ", ".join(_param_text(v) for v in value) + ")"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


@dataclass(frozen=True)
class ProcessingStep:
    """One processing step applied to a record, as data: a name and typed parameters.

    Parameters
    ----------
    name : str
        What was done, e.g. ``"si"`` or ``"lowpass"``.
    params : Mapping[str, Any]
        Its parameters: str, int, float, bool or None, or tuples of those (a list becomes a
        tuple, a numpy scalar a Python one). Copied, so the step stays immutable in practice.

    Notes
    -----
    ``str(step)`` (and :attr:`text`) is the human line of ``Record.provenance``:
    ``"name: key = value; key = value"``. It is generated from the data and never parsed
    back; code that needs to know what was done reads ``name`` and ``params`` (or the
    record's typed state fields).
    """

    name: str
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise RubexpError(f"got {self.name!r}", field="ProcessingStep.name",
                              expected="a non-empty str")
        clean: dict[str, Any] = {}
        for key, value in dict(self.params).items():
            if not isinstance(key, str):
                raise RubexpError(f"got key {key!r}", field=f"{self.name}.params",
                                  expected="str keys")
            clean[key] = _clean_param(value, f"{self.name}.{key}")
        object.__setattr__(self, "params", clean)

    def __hash__(self) -> int:
        return hash((self.name, tuple(self.params.items())))

    @property
    def text(self) -> str:
        """The human line: ``"name: key = value; ..."`` (``"name"`` without parameters)."""
        if not self.params:
            return self.name
        return f"{self.name}: " + "; ".join(f"{k} = {_param_text(v)}"
                                            for k, v in self.params.items())

    def __str__(self) -> str:
        return self.text


@dataclass(frozen=True, eq=False)
class Record:
    """One acquisition record.

    Parameters
    ----------
    source : str
        The file it was read from (or ``"<memory>"``); named in every error.
    sample_rate_hz : float
        Sampling rate.
    n_samples : int
        Samples per channel.
    stator_present : bool
        False for a stator-free (baseline) record.
    channels : Mapping[str, ChannelInfo]
        Metadata of the channels present (``acc_x``/``acc_y`` may be absent when
        ``stator_present`` is False).
    backend : Backend
        Where the samples come from.
    nominal_speed_hz, start_time, description : optional
        Root attributes of the record format.
    format : str
        The layout it was read from (``hdf5``, ``csv``, ``mat``, ``memory``).
    steps : tuple of ProcessingStep
        Processing steps rubexp applied, oldest first (``provenance`` is their text).
    lowpass_applied_hz, lowpass_applied_order : float and int, or None
        The zero-phase Butterworth low-pass rubexp applied to the vibration channels (cut-off
        and order of the single pass); None when rubexp did not low-pass this record (the
        acquisition's own analog filter is not recorded here). Both or neither are set.
    extra : Mapping[str, Any]
        Optional root attributes beyond the format's (e.g. ``sweep_direction``), kept as read.
    segment : Segment, optional
        Set on a slice of a longer record (:meth:`slice`): where it lies in that record.
    """

    source: str
    sample_rate_hz: float
    n_samples: int
    stator_present: bool
    channels: Mapping[str, ChannelInfo]
    backend: Backend = field(repr=False)
    nominal_speed_hz: float | None = None
    start_time: str | None = None
    description: str | None = None
    format: str = "memory"
    steps: tuple[ProcessingStep, ...] = ()
    lowpass_applied_hz: float | None = None
    lowpass_applied_order: int | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)
    segment: Segment | None = None

    def __post_init__(self) -> None:
        src = self.source
        check_number(self.sample_rate_hz, "sample_rate_hz", source=src, error=RecordError,
                     positive=True)
        check_number(self.n_samples, "n_samples", source=src, error=RecordError, integer=True,
                     minimum=1)
        if not isinstance(self.stator_present, (bool, np.bool_)):
            raise RecordError(f"got {self.stator_present!r}", source=src,
                              field="stator_present", expected="a bool")
        if self.nominal_speed_hz is not None:
            check_number(self.nominal_speed_hz, "nominal_speed_hz", source=src,
                         error=RecordError, nonnegative=True)
        for name in REQUIRED_CHANNELS:
            if name not in self.channels:
                raise RecordError("missing channel", source=src, field=f"channels/{name}",
                                  expected="both proximeters, prox_x and prox_y (the rotor "
                                  "orbit)")
        for name, info in self.channels.items():
            if name != info.name:
                raise RecordError(f"channel info named {info.name!r}", source=src, field=name)
        if not isinstance(self.steps, tuple) or not all(
                isinstance(s, ProcessingStep) for s in self.steps):
            raise RecordError(f"got {self.steps!r}", source=src, field="steps",
                              expected="a tuple of ProcessingStep")
        if (self.lowpass_applied_hz is None) != (self.lowpass_applied_order is None):
            raise RecordError(f"lowpass_applied_hz = {self.lowpass_applied_hz!r} but "
                              f"lowpass_applied_order = {self.lowpass_applied_order!r}",
                              source=src, field="lowpass_applied_hz",
                              expected="both set (a low-pass was applied) or both None")
        if self.lowpass_applied_hz is not None:
            check_number(self.lowpass_applied_hz, "lowpass_applied_hz", source=src,
                         error=RecordError, positive=True)
            check_number(self.lowpass_applied_order, "lowpass_applied_order", source=src,
                         error=RecordError, integer=True, minimum=1)

    @property
    def provenance(self) -> tuple[str, ...]:
        """The processing steps as human text, oldest first (generated from :attr:`steps`)."""
        return tuple(s.text for s in self.steps)

    # --- samples -------------------------------------------------------------------------
    @property
    def duration_s(self) -> float:
        """Record length in seconds."""
        return self.n_samples / self.sample_rate_hz

    @property
    def time_s(self) -> np.ndarray:
        """Sample times from 0."""
        return np.arange(self.n_samples) / self.sample_rate_hz

    def has(self, name: str) -> bool:
        """Whether the record holds channel ``name``."""
        return name in self.channels

    def raw(self, name: str) -> np.ndarray:
        """Stored values of ``name`` (before scale/offset), read now, checked for length."""
        if name not in self.channels:
            raise RecordError("missing channel", source=self.source, field=f"channels/{name}")
        try:
            data = np.asarray(self.backend.read_channel(name))
        except RecordError:
            raise
        except Exception as exc:  # a backend failing mid-read: name the file and channel
            raise RecordError(f"cannot read samples: {exc}", source=self.source,
                              field=f"channels/{name}") from exc
        if data.ndim != 1 or data.shape[0] != self.n_samples:
            raise RecordError(f"has shape {data.shape}", source=self.source,
                              field=f"channels/{name}",
                              expected=f"one dimension of {self.n_samples} samples")
        if data.dtype.kind not in "biuf":
            raise RecordError(f"has dtype {data.dtype}", source=self.source,
                              field=f"channels/{name}",
                              expected="a real dtype (float or integer counts)")
        return data

    def data(self, name: str, raw: np.ndarray | None = None) -> np.ndarray:
        """Physical values of ``name`` in its own units (``stored * scale + offset``).

        ``raw``: the stored values when the caller has already read them (not read again).
        """
        info = self.channels[name] if name in self.channels else None
        raw = self.raw(name) if raw is None else raw
        assert info is not None
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported below
            out = raw.astype(np.float64) * info.scale + info.offset
        bad = ~np.isfinite(out)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise RecordError(f"{int(bad.sum())} non-finite samples (NaN/Inf), first at "
                              f"sample {i} (t = {i / self.sample_rate_hz:.4g} s)",
                              source=self.source, field=f"channels/{name}",
                              expected="finite samples")
        return out

    def si(self, name: str) -> np.ndarray:
        """Values of ``name`` in SI (m, m/s^2, V), in the record's own x/y axes."""
        return self.data(name) * self.channels[name].to_si

    def truth(self) -> Truth | None:
        """The simulator's truth stored beside the samples, if any."""
        try:
            return self.backend.read_truth()
        except RecordError:
            raise
        except Exception as exc:  # a damaged truth: name the file, never a traceback
            raise RecordError(f"cannot read the truth: {type(exc).__name__}: {exc}",
                              source=self.source, field="truth") from exc

    # --- pure operations ---------------------------------------------------------------
    def slice(self, start: int, stop: int, *, core: tuple[int, int] | None = None,
              index: int = 0) -> Record:
        """Samples ``start:stop`` of this record as a record of their own (read lazily, and
        from a file that allows it only those samples: see :class:`SliceBackend`).

        ``core`` (in the slice's own samples, default all of it) is the part its analysis
        reports, the rest being padding; it is kept in :attr:`segment`, with the slice's
        place in the parent. A slice of a slice is a slice of the first record.
        """
        if not (isinstance(start, int) and isinstance(stop, int)
                and 0 <= start < stop <= self.n_samples):
            raise RecordError(f"slice {start}:{stop} of {self.n_samples} samples",
                              source=self.source, field="n_samples",
                              expected="0 <= start < stop <= n_samples")
        c0, c1 = core if core is not None else (0, stop - start)
        if not 0 <= c0 < c1 <= stop - start:
            raise RecordError(f"core {c0}:{c1} outside the slice of {stop - start} samples",
                              source=self.source, field="segment")
        base: Backend = self.backend
        offset, total = start, self.n_samples
        if isinstance(self.backend, SliceBackend) and self.segment is not None:
            base, offset = self.backend.parent, start + self.backend.start
            total = self.segment.parent_n_samples
        return dataclasses.replace(
            self, n_samples=stop - start,
            backend=SliceBackend(base, offset, offset + stop - start, total),
            segment=Segment(offset, total, c0, c1, index))

    def with_step(self, step: ProcessingStep, **changes: Any) -> Record:
        """A new record with ``changes`` applied (fields) and ``step`` appended to the steps."""
        if not isinstance(step, ProcessingStep):
            raise RubexpError(f"got {type(step).__name__}", field="step",
                              expected="a ProcessingStep")
        return dataclasses.replace(self, steps=self.steps + (step,), **changes)

    @classmethod
    def from_arrays(
        cls,
        channels: Mapping[str, np.ndarray],
        units: Mapping[str, str],
        sample_rate_hz: float,
        *,
        stator_present: bool = True,
        scale: Mapping[str, float] | None = None,
        offset: Mapping[str, float] | None = None,
        truth: Truth | None = None,
        nominal_speed_hz: float | None = None,
        start_time: str | None = None,
        description: str | None = None,
        source: str = "<memory>",
        extra: Mapping[str, Any] | None = None,
    ) -> Record:
        """Build an in-memory record from stored arrays (physical = stored*scale + offset)."""
        scale = scale or {}
        offset = offset or {}
        lengths = {k: int(np.asarray(v).shape[0]) for k, v in channels.items()}
        if len(set(lengths.values())) != 1:
            raise RecordError(f"channels differ in length: {lengths}", source=source,
                              expected="all channels the same length")
        infos = {k: ChannelInfo(k, units[k], float(scale.get(k, 1.0)),
                                float(offset.get(k, 0.0))) for k in channels}
        return cls(source=source, sample_rate_hz=float(sample_rate_hz),
                   n_samples=next(iter(lengths.values())), stator_present=bool(stator_present),
                   channels=infos, backend=MemoryBackend(dict(channels), truth),
                   nominal_speed_hz=nominal_speed_hz, start_time=start_time,
                   description=description, extra=dict(extra or {}))

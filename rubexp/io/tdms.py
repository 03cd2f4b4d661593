"""An optional TDMS record layout (``.tdms``, LabVIEW), through npTDMS (extra ``tdms``).

Not part of record format version 1; the mapping follows the HDF5 layout:

* root properties: the record's root attributes (``sample_rate_hz``, ``stator_present``, ...);
  when ``sample_rate_hz`` is absent, ``1 / wf_increment`` of the channels (LabVIEW waveform
  property) is used;
* group ``channels``: one channel per record channel, properties ``units`` (or LabVIEW's
  ``unit_string``), optional ``scale`` and ``offset``;
* group ``truth`` (rubexp's writer only; ignored as record data): one channel per per-sample
  array, the scalars as group properties and ``regimes`` (regime code names, comma-joined).

npTDMS is imported when a TDMS file is read or written, never at import.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rubexp._validate import RecordError
from rubexp.atomic import atomic_path
from rubexp.io._common import ChannelMeta, build_record, record_root_attrs, to_python
from rubexp.record import CHANNELS, REGIMES, Record, Truth

__all__ = ["TDMSBackend", "sniff", "read", "write"]


def _nptdms() -> Any:
    try:
        import nptdms
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise RecordError("reading TDMS needs the optional package npTDMS",
                          field="format", expected="pip install 'rubexp[tdms]'") from exc
    return nptdms


def sniff(path: Path) -> bool:
    """A TDMS file (lead-in tag ``TDSm``)."""
    with open(path, "rb") as f:
        return f.read(4) == b"TDSm"


def _open_meta(path: Path) -> Any:
    try:
        return _nptdms().TdmsFile.read_metadata(path)
    except RecordError:
        raise
    except Exception as exc:
        raise RecordError(f"cannot read TDMS metadata (truncated or corrupt?): {exc}",
                          source=path, field="file", expected="a complete TDMS file") from exc


@dataclass(frozen=True)
class TDMSBackend:
    """Samples of a TDMS record, streamed per channel (picklable: holds the path)."""

    path: str

    def read_channel(self, name: str) -> np.ndarray:
        with _nptdms().TdmsFile.open(self.path) as f:
            return np.asarray(f["channels"][name][:])

    def read_slice(self, name: str, start: int, stop: int) -> np.ndarray:
        """Samples ``start:stop`` of one channel, streamed (npTDMS reads only those)."""
        with _nptdms().TdmsFile.open(self.path) as f:
            return np.asarray(f["channels"][name].read_data(start, stop - start))

    def read_truth(self) -> Truth | None:
        with _nptdms().TdmsFile.open(self.path) as f:
            groups = {g.name: g for g in f.groups()}
            if "truth" not in groups:
                return None
            g = groups["truth"]
            arrays = {c.name: np.asarray(c[:]) for c in g.channels()}
            attrs = {k: to_python(v) for k, v in g.properties.items() if k != "regimes"}
            names = g.properties.get("regimes")
        if isinstance(names, str) and "regime" in arrays and names.split(",") != list(REGIMES):
            lut = np.array([REGIMES.index(n) if n in REGIMES else -1 for n in names.split(",")])
            arrays["regime"] = lut[arrays["regime"].astype(int)]
        return Truth(arrays=arrays, attrs=attrs)


def read(path: Path) -> Record:
    """Open a TDMS record: properties and channel lengths now, samples on demand."""
    path = Path(path)
    meta = _open_meta(path)
    attrs = {k: to_python(v) for k, v in meta.properties.items() if k != "name"}
    groups = {g.name: g for g in meta.groups()}
    if "channels" not in groups:
        raise RecordError("missing group", source=path, field="channels",
                          expected="a TDMS group 'channels' holding the record's channels")
    metas: dict[str, ChannelMeta] = {}
    for ch in groups["channels"].channels():
        props = ch.properties
        try:
            dtype = np.dtype(ch.dtype) if ch.dtype is not None else np.dtype("O")
            metas[ch.name] = ChannelMeta((len(ch),), dtype,
                                         props.get("units", props.get("unit_string")),
                                         props.get("scale"), props.get("offset"))
            increment = props.get("wf_increment")
            if "sample_rate_hz" not in attrs and increment:
                attrs["sample_rate_hz"] = 1.0 / float(increment)
        except (TypeError, ValueError, OverflowError, ZeroDivisionError) as exc:
            raise RecordError(f"cannot read the channel's properties: {exc}", source=path,
                              field=f"channels/{ch.name}",
                              expected="a numeric channel with units (and wf_increment "
                              "when sample_rate_hz is absent)") from exc
    return build_record(path, "tdms", attrs, metas, TDMSBackend(str(path)))


def write(record: Record, path: Path) -> None:
    """Write ``record`` as a TDMS file atomically."""
    nptdms = _nptdms()
    path = Path(path)
    objects: list[Any] = [nptdms.RootObject(record_root_attrs(record)),
                          nptdms.GroupObject("channels")]
    for name in CHANNELS:
        if name in record.channels:
            info = record.channels[name]
            objects.append(nptdms.ChannelObject(
                "channels", name, record.raw(name),
                {"units": info.units, "scale": float(info.scale), "offset": float(info.offset),
                 "wf_increment": 1.0 / record.sample_rate_hz}))
    truth = record.truth()
    if truth is not None:
        props = {k: to_python(v) for k, v in truth.attrs.items() if v is not None}
        props["regimes"] = ",".join(REGIMES)
        objects.append(nptdms.GroupObject("truth", props))
        objects.extend(nptdms.ChannelObject("truth", k, np.asarray(v))
                       for k, v in truth.arrays.items())
    with atomic_path(path) as tmp, nptdms.TdmsWriter(str(tmp)) as w:
        w.write_segment(objects)

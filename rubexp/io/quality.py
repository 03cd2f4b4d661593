"""Sample-content checks a pipeline can run on a record: non-finite, clipped, flat channels.

:func:`validate` reads every channel once and returns one :class:`QualityFlag` per problem,
naming the file and the channel, instead of raising: the caller decides what is fatal
(``severity == "error"``: the channel cannot be used) and what is worth a warning.

Clipping rules:

* integer counts at the stored dtype's full scale (``iinfo(dtype).min`` or ``.max``) for at
  least ``FULL_SCALE_RUN`` consecutive samples: the converter saturated;
* a vibration channel stuck at its own extreme (max or min) for at least ``EXTREME_RUN``
  consecutive samples *and* holding at least ``EXTREME_SPIKE`` times as many samples at that
  extreme as at the next value inwards: an amplifier or a probe out of range. A coarsely
  quantised, oversampled smooth peak also dwells many samples on its top level, but its
  level counts fall off gently (a sine's top quantisation level holds about
  ``1 / (sqrt(2) - 1) = 2.4`` times the next one), whereas a rail piles samples on one value.
  The gear channel is exempt (a pulse train legitimately sits at its two levels).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from rubexp._validate import RecordError
from rubexp.record import VIBRATION_CHANNELS, Record

__all__ = ["QualityFlag", "validate", "longest_run", "FULL_SCALE_RUN", "EXTREME_RUN",
           "EXTREME_SPIKE"]

#: Consecutive samples at the integer full scale that count as clipping.
FULL_SCALE_RUN = 2
#: Consecutive samples at a vibration channel's extreme that count as clipping.
EXTREME_RUN = 8
#: Samples at the extreme over samples at the next value inwards that count as clipping.
EXTREME_SPIKE = 5.0


@dataclass(frozen=True)
class QualityFlag:
    """One problem found in a record's samples.

    Attributes
    ----------
    source : str
        The record's file.
    field : str
        ``channels/<name>``.
    kind : {"unreadable", "non_finite", "clipped", "flat"}
    severity : {"error", "warning"}
    message : str
        What was found, with counts and the first sample concerned.
    first_sample : int or None
        Index of the first sample concerned.
    n_samples : int
        Samples concerned.
    """

    source: str
    field: str
    kind: Literal["unreadable", "non_finite", "clipped", "flat"]
    severity: Literal["error", "warning"]
    message: str
    first_sample: int | None = None
    n_samples: int = 0

    def __str__(self) -> str:
        return f"{self.source}: {self.field}: {self.kind}: {self.message}"


def longest_run(mask: NDArray[np.bool_]) -> tuple[int, int]:
    """Length and start of the longest run of True in ``mask`` ((0, -1) when none)."""
    m = np.asarray(mask, dtype=bool)
    if not m.any():
        return 0, -1
    edges = np.diff(np.concatenate(([0], m.view(np.int8), [0])))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)
    lengths = ends - starts
    k = int(np.argmax(lengths))
    return int(lengths[k]), int(starts[k])


def _channel_flags(record: Record, name: str) -> list[QualityFlag]:
    try:
        raw = record.raw(name)
    except RecordError as exc:
        return [QualityFlag(record.source, f"channels/{name}", "unreadable", "error",
                            exc.problem)]
    return channel_flags(record, name, raw)


def channel_flags(record: Record, name: str, raw: NDArray) -> list[QualityFlag]:
    """The flags of one channel from its stored values ``raw`` (already read)."""
    src, fld = record.source, f"channels/{name}"
    fs = record.sample_rate_hz
    info = record.channels[name]
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is flagged as non-finite
        phys = raw.astype(np.float64) * info.scale + info.offset
    flags: list[QualityFlag] = []
    bad = ~np.isfinite(phys)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        flags.append(QualityFlag(src, fld, "non_finite", "error",
                                 f"{int(bad.sum())} NaN/Inf samples, first at sample {i} "
                                 f"(t = {i / fs:.4g} s)", i, int(bad.sum())))
    good = phys[~bad]
    if good.size and good.max() == good.min():
        flags.append(QualityFlag(src, fld, "flat", "warning",
                                 f"all {good.size} finite samples equal {good[0]:.6g} "
                                 f"{info.units}", 0, int(good.size)))
        return flags
    if raw.dtype.kind in "iu":
        ii = np.iinfo(raw.dtype)
        run, start = longest_run((raw == ii.max) | (raw == ii.min))
        if run >= FULL_SCALE_RUN:
            n = int(((raw == ii.max) | (raw == ii.min)).sum())
            flags.append(QualityFlag(src, fld, "clipped", "warning",
                                     f"{n} samples at the {raw.dtype} full scale, longest run "
                                     f"{run} from sample {start} (t = {start / fs:.4g} s)",
                                     start, n))
            return flags
    if name in VIBRATION_CHANNELS and good.size:
        for label, value in (("maximum", good.max()), ("minimum", good.min())):
            at = phys == value
            run, start = longest_run(at)
            inner = good[good != value]
            if not inner.size:
                continue
            nxt = inner.max() if label == "maximum" else inner.min()
            spike = int(at.sum()) / max(int((good == nxt).sum()), 1)
            if run >= EXTREME_RUN and spike >= EXTREME_SPIKE:
                flags.append(QualityFlag(src, fld, "clipped", "warning",
                                         f"stuck at its {label} {value:.6g} {info.units} for "
                                         f"{run} samples from sample {start} "
                                         f"(t = {start / fs:.4g} s)", start, int(at.sum())))
    return flags


def validate(record: Record) -> list[QualityFlag]:
    """Check every channel's samples; return the problems found (empty when all is well).

    Parameters
    ----------
    record : Record
        Any record (reads each channel once).

    Returns
    -------
    list of QualityFlag
        Per file and channel: ``unreadable`` and ``non_finite`` (errors), ``clipped`` and
        ``flat`` (warnings).
    """
    flags: list[QualityFlag] = []
    for name in record.channels:
        flags.extend(_channel_flags(record, name))
    return flags

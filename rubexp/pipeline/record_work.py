"""One record, the unit of work of processing: its rows and per-window arrays.

:func:`compute_record` is what a worker runs (locally or on Dask): it gets a
:class:`RecordTask` (the record, opened lazily, and the rig, settings and outputs; small to
pickle), asks the product graph for what the outputs need, window by window, and returns a
:class:`RecordOutcome` (rows, arrays, the failure when the record could not be processed,
and the products it computed). It writes nothing: the run's results, and the per-record
cache, are written by whoever assembles the run (:mod:`rubexp.pipeline.assemble`).

A record longer than ``segment_s`` is analysed segment by segment
(:mod:`rubexp.pipeline.segments`): each segment is a padded slice of the file with a context
of its own, dropped before the next is read, so memory follows the segment.
"""

from __future__ import annotations

import contextlib
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rubexp._validate import RubexpError
from rubexp.pipeline import products as _products  # noqa: F401  (registers the products)
from rubexp.pipeline.blas import single_threaded_blas
from rubexp.pipeline.caps import mark_quality
from rubexp.pipeline.graph import Context
from rubexp.pipeline.products import OUTPUT_PRODUCTS
from rubexp.pipeline.segments import MAX_ATTEMPTS, needed_pad, pad_samples, segment_cores
from rubexp.pipeline.settings import ProcessSettings
from rubexp.record import Record
from rubexp.results.packed import PackedArray, pack_arrays
from rubexp.rig import Rig
from rubexp.signal.mains import hum_columns
from rubexp.vocabulary import text_name

__all__ = ["RecordTask", "RecordOutcome", "compute_record", "compute_records", "record_rows",
           "record_outputs", "internal_error"]

Rows = list[dict[str, Any]]
#: A record's window arrays: computed ones, then packed for the writer (large arrays).
Arrays = dict[str, dict[str, np.ndarray | PackedArray]]


def record_outputs(outputs: tuple[str, ...]) -> tuple[str, ...]:
    """The outputs made record by record (all but the run-level eccentricity)."""
    return tuple(o for o in outputs if o != "eccentricity")


def internal_error(exc: BaseException) -> str:
    """One line for an unexpected exception: its type, message and where it was raised."""
    where = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    at = f" (at {Path(where.filename).name}:{where.lineno})" if where else ""
    return f"internal error {type(exc).__name__}: {exc}{at}"


@dataclass(frozen=True)
class RecordTask:
    """What a worker needs to process one record (picklable: the record holds its path)."""

    index: int
    record: Record
    rig: Rig
    settings: ProcessSettings
    outputs: tuple[str, ...]

    @property
    def name(self) -> str:
        """The record's file name as text (the ``record`` column; bytes that are not UTF-8
        escaped, :func:`~rubexp.vocabulary.text_name`)."""
        return text_name(Path(self.record.source).name)

    @property
    def key(self) -> str:
        """``<folder>/<file>``: the record's key in the fingerprint and the cache."""
        src = Path(self.record.source)
        return f"{src.parent.name}/{src.name}"


@dataclass(frozen=True)
class RecordOutcome:
    """One record's rows and arrays, or why it failed (``failure``); ``cached`` when they came
    from the per-record cache (``deferred``: to be read from it when due), ``computed`` the
    products made for it (in order)."""

    index: int
    rows: Rows = field(default_factory=list)
    arrays: Arrays = field(default_factory=dict)
    failure: tuple[str, str] | None = None
    computed: tuple[str, ...] = ()
    cached: bool = False
    deferred: bool = False


def compute_record(task: RecordTask) -> RecordOutcome:
    """Process one record (never raises for a bad record: its failure is in the outcome).

    BLAS runs on one thread meanwhile, wherever this runs (:mod:`rubexp.pipeline.blas`), and
    a backend that can hold its file open (``backend.held()``, HDF5) holds it.
    """
    run_ctx = Context("run", rig=task.rig, settings=task.settings, baseline=[])
    rec = task.record
    held = getattr(rec.backend, "held", None)  # a file opened once for all its channels
    try:
        with single_threaded_blas(), (held() if held is not None else contextlib.nullcontext()):
            rows, arrays = record_rows(run_ctx, rec, task.name, task.outputs)
            arrays = pack_arrays(arrays)  # compressed here, not in the one writer
    except RubexpError as exc:
        return RecordOutcome(task.index, failure=(rec.source, str(exc)),
                             computed=tuple(run_ctx.computed))
    except Exception as exc:  # noqa: BLE001 - one bad record never stops the run
        return RecordOutcome(task.index, failure=(rec.source, internal_error(exc)),
                             computed=tuple(run_ctx.computed))
    return RecordOutcome(task.index, rows, arrays, computed=tuple(run_ctx.computed))


def record_rows(run_ctx: Context, rec: Record, name: str, outputs: tuple[str, ...]
                ) -> tuple[Rows, Arrays]:
    """The rows and per-window arrays of one record, whole or segment by segment."""
    if not record_outputs(outputs):
        return [], {}
    cores = segment_cores(rec.n_samples, rec.sample_rate_hz, run_ctx.settings)
    if cores is None:
        return _window_rows(Context("record", run_ctx, raw_record=rec), name, outputs)
    return _segmented_rows(run_ctx, rec, name, outputs, cores)


def _segmented_rows(run_ctx: Context, rec: Record, name: str, outputs: tuple[str, ...],
                    cores: tuple[tuple[int, int], ...]) -> tuple[Rows, Arrays]:
    st = run_ctx.settings
    fs, n = rec.sample_rate_hz, rec.n_samples
    tail = int(round(st.window_s * fs))  # a ramp's last window reaches past its core
    nominal = rec.nominal_speed_hz
    speed = nominal * (1.0 - st.gear_speed_tolerance) if nominal else None
    rows: Rows = []
    arrays: Arrays = {}
    for index, (c0, c1) in enumerate(cores):
        pad0 = pad1 = pad_samples(fs, c1 - c0, st, speed)
        for _attempt in range(MAX_ATTEMPTS):
            j0, j1 = max(0, c0 - pad0), min(n, c1 + pad1 + tail)
            sub = rec.slice(j0, j1, core=(c0 - j0, c1 - j0), index=index)
            rctx = Context("record", run_ctx, raw_record=sub)
            seg_rows, seg_arrays = _window_rows(rctx, name, outputs, first=len(rows),
                                                offset=j0)
            short0, short1, speed = _shortfall(rctx, j0 > 0, j1 < n, st)
            if not (short0 or short1):
                break
            pad0, pad1 = pad0 + short0, pad1 + short1
        rows.extend(seg_rows)
        arrays.update(seg_arrays)
    return rows, arrays


def _shortfall(rctx: Context, pad_start: bool, pad_end: bool, st: ProcessSettings
               ) -> tuple[int, int, float | None]:
    """Samples of padding a segment's slice lacked at its start and end (0 where it had
    enough, or reached the record's end), and its lowest speed (the next one's guess)."""
    rec = rctx.raw_record
    fs, n = rec.sample_rate_hz, rec.n_samples
    bounds = rctx.get("windows").bounds if rctx.has_value("windows") else ()
    lowest = None
    if rctx.has_value("speed"):
        lowest = float(np.percentile(rctx.get("speed").speed_hz, 1))
    parts = rctx.get("stator_parts") if rctx.has_value("stator_parts") else None
    if not bounds:
        return 0, 0, lowest
    settle0 = parts.settling_samples if parts is not None else 0
    settle1 = parts.settling_end if parts is not None else 0
    room0 = min(b[0] for b in bounds)
    room1 = n - max(b[1] for b in bounds)
    need0 = needed_pad(fs, n, st, lowest, settle0)
    need1 = needed_pad(fs, n, st, lowest, settle1)
    # a little more than what was missing: the longer slice lowers its own high-pass
    short0 = int(1.1 * (need0 - room0)) + 1 if pad_start and need0 > room0 else 0
    short1 = int(1.1 * (need1 - room1)) + 1 if pad_end and need1 > room1 else 0
    return short0, short1, lowest


def _window_rows(rctx: Context, name: str, outputs: tuple[str, ...], *, first: int = 0,
                 offset: int = 0) -> tuple[Rows, Arrays]:
    """Rows of the windows of one record context (a record, or a segment of one: windows
    numbered from ``first``, times counted from the record's start, ``offset`` samples
    before the segment's)."""
    wanted = [p for o in record_outputs(outputs) for p in OUTPUT_PRODUCTS[o]]
    rows: Rows = []
    arrays: Arrays = {}
    rec = rctx.raw_record
    windows = rctx.get("windows")
    fs = rec.sample_rate_hz
    prepared = rctx.get("record")
    for k, (i0, i1) in enumerate(windows.bounds, start=first):
        wctx = Context("window", rctx, bounds=(i0, i1))
        row: dict[str, Any] = {
            "record": name, "window": k, "t_start_s": (offset + i0) / fs,
            "t_end_s": (offset + i1) / fs,
            "nominal_speed_hz": (rec.nominal_speed_hz if rec.nominal_speed_hz is not None
                                 else float("nan")),
            "sweep_direction": str(rec.extra.get("sweep_direction", "")),
            "flag_ramp": windows.ramp,
            "flag_lowpass_applied": prepared.lowpass_applied_hz is not None,
        }
        for p in dict.fromkeys(wanted):
            value = wctx.get(p)
            if p == "spectra":
                arrays.setdefault(f"{name}/window_{k}", {}).update(value)
            else:
                row.update(value)
        if rctx.has_value("mains_hum") and rctx.get("mains_hum") is not None:
            row.update(hum_columns(rctx.get("mains_hum")))
        if "regime" in wanted and wctx.get("contact") is not None:
            # what the run's pass needs to judge the contact again (rubexp.pipeline.regime_pass)
            arrays.setdefault(f"{name}/window_{k}", {}).update(wctx.get("contact").arrays())
        rows.append(row)
    # quality of the channels the products read (found while converting them: no extra I/O),
    # the dead channels, and the caps they put on the confidence
    flags = [f for fl in getattr(prepared.backend, "flags", {}).values() for f in fl]
    mark_quality(rows, flags, rctx.get("channel_health"))
    return rows, arrays


def compute_records(tasks: tuple[RecordTask, ...]) -> tuple[RecordOutcome, ...]:
    """:func:`compute_record` of each task, in order: one unit of work for a scheduler whose
    cost per task is high (Dask: about 7 ms of the scheduler's and client's CPU per task,
    in the process that runs the batch)."""
    return tuple(compute_record(t) for t in tasks)

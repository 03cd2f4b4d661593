"""A run's processing in three steps: plan it, process its records, assemble its results.

* :func:`plan_run` fingerprints everything the run will read, returns the results on disk
  when they are whole and fresh (drawing the report when asked), and otherwise opens the run
  lazily and returns a :class:`RunPlan`: the records to process, as
  :class:`~rubexp.pipeline.record_work.RecordTask`, and whether the eccentricity is wanted.
* The records are processed anywhere (:func:`~rubexp.pipeline.record_work.compute_record`,
  in this process, on a local pool or on Dask), and so is the eccentricity
  (:func:`compute_eccentricity`, from the baseline records).
* :class:`RunAssembler` takes the records' outcomes in any order, streams them into the
  results set in record order (:class:`~rubexp.results.ResultsWriter`), writes the per-record
  cache for the records computed, and with the eccentricity ends with the run-level steps
  (the contact judged again with the run's accelerometer floor, the measured transitions,
  the provenance) and the atomic swap of the set.

The results do not depend on where or in which order the records were processed: the same
bytes as processing them one after the other in one process.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

import rubexp
from rubexp._validate import RubexpError
from rubexp.atomic import free_bytes, os_error_message
from rubexp.pipeline.blas import single_threaded_blas
from rubexp.pipeline.cache import EntryLimit, cache_path, load_cache, save_cache
from rubexp.pipeline.caps import plausibility_warnings, plausible
from rubexp.pipeline.fingerprint import RunFingerprint
from rubexp.pipeline.graph import Context
from rubexp.pipeline.record_work import (
    RecordOutcome,
    RecordTask,
    compute_record,
    record_outputs,
)
from rubexp.pipeline.settings import ProcessSettings
from rubexp.record import Record
from rubexp.results import ResultsError, ResultsWriter, RunResults, results_frame, writer_failure
from rubexp.results.packed import PackedArray, unpack
from rubexp.rig import Rig
from rubexp.vocabulary import text_name

__all__ = ["RunPlan", "EccentricityOutcome", "RunAssembler", "compute_eccentricity",
           "load_cached", "Progress", "catch_write_failure", "draw_report",
           "eccentricity_failed"]

#: ``progress(n_done, n_total, record_name)``, called after each record.
Progress = Callable[[int, int, str], None]


@dataclass(frozen=True)
class RunPlan:
    """A run to process: what was read, with what, and its records (small to pickle).

    ``t0_wall`` is when processing began (``time.time()``, comparable across processes).
    """

    run_dir: str
    out_dir: str
    rig: Rig
    settings: ProcessSettings
    outputs: tuple[str, ...]
    fingerprint: RunFingerprint
    reason: str
    force: bool
    records: tuple[Record, ...]
    baseline: tuple[Record, ...]
    open_failures: tuple[tuple[str, str], ...]
    n_records: int
    t0_wall: float
    #: warnings known before any record is processed (results this set replaces, ...)
    notes: tuple[tuple[str, str], ...] = ()

    @property
    def wants_eccentricity(self) -> bool:
        """Whether the run-level eccentricity is an output."""
        return "eccentricity" in self.outputs

    def task(self, index: int) -> RecordTask:
        """The work of record ``index``."""
        return RecordTask(index, self.records[index], self.rig, self.settings,
                          record_outputs(self.outputs))

    def cache_file(self, index: int) -> Path:
        """Where record ``index``'s cache entry is."""
        return cache_path(Path(self.out_dir) / "cache", self.task(index).key)

    def record_fingerprint(self, index: int) -> str:
        """Record ``index``'s fingerprint (the key of its cache entry)."""
        return self.fingerprint.record(self.task(index).key)


def load_cached(plan: RunPlan, index: int) -> RecordOutcome | None:
    """Record ``index``'s outcome from its cache entry, when it is there and fresh."""
    outputs = record_outputs(plan.outputs)
    if plan.force or not outputs:
        return None
    task = plan.task(index)
    rec = plan.records[index]
    entry = load_cache(plan.cache_file(index), plan.record_fingerprint(index), outputs,
                       task.name, EntryLimit.of(rec.n_samples, rec.sample_rate_hz,
                                                plan.settings))
    return None if entry is None else RecordOutcome(index, entry[0], entry[1], cached=True)


@dataclass(frozen=True)
class EccentricityOutcome:
    """The run's eccentricity (an ``EccentricityResult``) and the products it computed."""

    result: Any
    computed: tuple[str, ...] = ()


def compute_eccentricity(rig: Rig, settings: ProcessSettings,
                         baseline: tuple[Record, ...]) -> EccentricityOutcome:
    """The eccentricity from the stator-free baseline records (else the rig's value), with
    BLAS on one thread (:mod:`rubexp.pipeline.blas`)."""
    ctx = Context("run", rig=rig, settings=settings, baseline=list(baseline))
    with single_threaded_blas():
        result = ctx.get("eccentricity")
    return EccentricityOutcome(result, tuple(ctx.computed))


def _ecc_dict(ecc: Any) -> dict[str, Any]:
    d: dict[str, Any] = {"eccentricity_mm": None if ecc.eccentricity_m is None
                         else ecc.eccentricity_m * 1e3, "source": ecc.source}
    fit = ecc.fit
    if fit is not None:
        d.update({
            "eccentricity_std_mm": fit.eccentricity_std_m * 1e3,
            "natural_frequency_hz": fit.natural_frequency_hz,
            "natural_frequency_std_hz": fit.natural_frequency_std_hz,
            "loss_factor": fit.loss_factor,
            "loss_factor_std": fit.loss_factor_std,
            "slow_roll_mm": abs(fit.slow_roll_m) * 1e3,
            "residual_rms_mm": fit.residual_rms_m * 1e3,
            "n_points": fit.n_points,
            "speeds_hz": list(ecc.speeds_hz),
            "vectors_mm": [[v.real * 1e3, v.imag * 1e3] for v in ecc.vectors_m],
            # the complex fit, for the Bode and polar plots and their uncertainty band
            "slow_roll_vector_mm": [fit.slow_roll_m.real * 1e3, fit.slow_roll_m.imag * 1e3],
            "phase_rad": fit.phase_rad,
            "phase_std_rad": fit.phase_std_rad,
            "covariance_parameters": ["eccentricity_m", "natural_frequency_hz", "loss_factor",
                                      "slow_roll_real_m", "slow_roll_imag_m", "phase_rad"],
            "covariance": np.asarray(fit.covariance, dtype=float).tolist(),
        })
    d.update(ecc.details())
    return d


def _transitions(table: Any, outputs: tuple[str, ...], source: str
                 ) -> tuple[dict[str, Any] | None, list[tuple[str, str]]]:
    if "regime" not in outputs or table.empty:
        return None, []
    from rubexp.analysis.transitions import measured_transitions

    try:
        return measured_transitions(table, source=source).to_dict(), []
    except RubexpError as exc:
        return None, [(source, f"measured transitions: {exc}")]


def _keep_contacts(arrays: Mapping[str, Mapping[str, np.ndarray | PackedArray]],
                   into: dict[str, dict[str, np.ndarray]]) -> None:
    for key, named in arrays.items():
        if "contact_noise" in named:
            into[key] = {k: unpack(v) for k, v in named.items() if k.startswith("contact_")}


class RunAssembler:
    """Stream a run's record outcomes into its results set, then finish it (see the module).

    Use as a context manager around :meth:`add` (any order) and :meth:`finish`::

        with RunAssembler(plan) as asm:
            for outcome in outcomes:
                asm.add(outcome)
            res = asm.finish(eccentricity)

    Raises
    ------
    ResultsError, OSError
        As :class:`~rubexp.results.ResultsWriter` (the folder is not a results folder; the
        set cannot be written).
    """

    def __init__(self, plan: RunPlan, progress: Progress | None = None) -> None:
        self.plan = plan
        self.progress = progress
        self.writer = ResultsWriter(plan.out_dir)
        self.failures: list[tuple[str, str]] = list(plan.open_failures)
        self.warnings: list[tuple[str, str]] = list(plan.notes)
        self.computed: list[str] = []
        self.contacts: dict[str, dict[str, np.ndarray]] = {}
        self.n_cached = 0
        self.changed: set[str] = set()  # input files that changed while they were read
        self._pending: dict[int, RecordOutcome] = {}
        self._next = 0

    def __enter__(self) -> RunAssembler:
        self.writer.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.writer.__exit__(*exc)

    @property
    def n_done(self) -> int:
        """Records added to the set so far (in record order)."""
        return self._next

    def add(self, outcome: RecordOutcome) -> None:
        """Take one record's outcome; it is written once every record before it is."""
        self._pending[outcome.index] = outcome
        while self._next in self._pending:
            self._write(self._pending.pop(self._next))
            self._next += 1

    def _write(self, out: RecordOutcome) -> None:
        plan = self.plan
        n = len(plan.records)
        if out.deferred:  # its cache entry, read now (computed when it changed meanwhile)
            out = load_cached(plan, out.index) or compute_record(plan.task(out.index))
        if not out.cached:
            out = self._unless_changed(out)
        self.computed.extend(out.computed)
        if out.failure is not None:
            self.failures.append(out.failure)
        else:
            _keep_contacts(out.arrays, self.contacts)
            self.writer.add_windows(out.rows, out.arrays)
            if out.cached:
                self.n_cached += 1
            elif record_outputs(plan.outputs):
                self._save_cache(out, self.writer.projected_bytes(out.index + 1, n))
        if self.progress is not None:
            self.progress(out.index + 1, n, plan.task(out.index).name)

    def _unless_changed(self, out: RecordOutcome) -> RecordOutcome:
        """A computed outcome, or its record's failure when one of the record's files is not
        the file that was hashed (written or replaced while it was read): nothing computed
        from bytes other than those the provenance names is written or cached."""
        fp = self.plan.fingerprint
        key = self.plan.task(out.index).key
        keys = sorted({key, *fp.own_files(key)})
        why = fp.changed(keys)
        if why is None:
            return out
        self.changed.update(keys)
        return RecordOutcome(out.index, failure=(self.plan.records[out.index].source, why),
                             computed=out.computed)

    def _save_cache(self, out: RecordOutcome, reserve_bytes: int) -> None:
        """The cache only saves time: a failure to write it is a warning, not an error, and
        it is not written when it would take the space the rest of the results set needs."""
        path = self.plan.cache_file(out.index)

        def warn(why: str) -> None:
            if not any(w[0] == str(path.parent) for w in self.warnings):
                self.warnings.append((str(path.parent), f"cache not written: {why}"))

        free = free_bytes(path.parent)
        entry_bytes = sum((a if isinstance(a, PackedArray) else np.asarray(a)).nbytes
                          for named in out.arrays.values() for a in named.values())
        if free is not None and free - entry_bytes < reserve_bytes:
            warn(f"low disk space: the {free / 1e6:.1f} MB free are kept for the results set "
                 f"(about {reserve_bytes / 1e6:.1f} MB needed)")
            return
        try:
            save_cache(path, self.plan.record_fingerprint(out.index),
                       record_outputs(self.plan.outputs), out.rows, out.arrays)
        except OSError as exc:
            warn(os_error_message(exc).split(": ", 1)[-1])

    def finish(self, eccentricity: EccentricityOutcome | None = None) -> RunResults:
        """The run-level steps and the swap of the set; returns the :class:`RunResults`."""
        with single_threaded_blas():
            return self._finish(eccentricity)

    def _finish(self, eccentricity: EccentricityOutcome | None) -> RunResults:
        plan = self.plan
        if self._next != len(plan.records):
            raise RuntimeError(f"{len(plan.records) - self._next} records not assembled")
        writer, outputs, settings = self.writer, plan.outputs, plan.settings
        if eccentricity is not None:
            eccentricity = self._baseline_unchanged(eccentricity)
        fp = plan.fingerprint.without(self.changed) if self.changed else plan.fingerprint
        run_level: dict[str, Any] = {"rig": plan.rig.name}
        from rubexp.pipeline.verdict_run import (
            decide_run,
            sense_checks,
            sensor_scale_check,
            window_verdicts,
        )

        if any("stator_acc_noise_density" in r for r in writer.rows):
            # the stator's noise floor from the run's noise, before the verdict reads it
            from rubexp.pipeline.products.forces import noise_run_level

            run_level["stator_noise"] = noise_run_level(writer.rows, plan.rig.lowpass_hz)

        verdict, verdict_warn = decide_run(writer.rows, self.contacts, plan.rig, settings,
                                           outputs, plan.run_dir, run_level)
        self.warnings.extend(verdict_warn)
        if eccentricity is not None:
            ecc = eccentricity.result
            self.computed.extend(eccentricity.computed)
            self.failures.extend(ecc.failures)
            self.warnings.extend(ecc.warnings)
            run_level["eccentricity"] = _ecc_dict(ecc)
        out = Path(plan.out_dir)
        # (none without the whirl's and the regime's columns)
        self.failures.extend(sense_checks(verdict, writer.rows, plan.rig, plan.run_dir,
                                          run_level))
        ecc_result = None if eccentricity is None else eccentricity.result
        fit = ecc_result.fit if ecc_result is not None and ecc_result.source == "baseline_fit" \
            else None
        self.warnings.extend(window_verdicts(verdict, writer.rows, plan.rig, settings,
                                             plan.run_dir, run_level, fit))
        self.warnings[:0] = self._sensor_scale(run_level, ecc_result)
        sensor_scale_check(verdict, writer.rows, run_level.get("sensor_scale") or [])
        if "regime" in outputs or any("regime" in r for r in writer.rows):
            run_level["decision_log"] = verdict.ledger.to_dict(writer.rows)
        self.warnings.extend(plausibility_warnings(writer.rows, plan.run_dir))
        trans, trans_warn = _transitions(results_frame(plausible(writer.rows)), outputs,
                                         str(out / "results.csv"))
        self.warnings.extend(trans_warn)
        if trans is not None:
            run_level["transitions"] = trans
        if "forces" in outputs:
            from rubexp.pipeline.products.forces import friction_run_level

            run_level["friction_coefficient"], friction_warn = friction_run_level(
                plausible(writer.rows), plan.rig, run_level.get("eccentricity"))
            self.warnings.extend(friction_warn)
        # as text every format can hold (a file name's bytes that are not UTF-8 escaped)
        failures = [(text_name(a), text_name(b)) for a, b in self.failures]
        warnings = [(text_name(a), text_name(b)) for a, b in self.warnings]
        n_cached = self.n_cached
        prov = {
            "rubexp_version": rubexp.__version__,
            "run_dir": plan.run_dir,
            "settings": settings.to_dict(),
            "settings_hash": fp.settings,
            "outputs": list(outputs),
            "products": sorted(set(self.computed)),
            "inputs": dict(fp.files),
            "fingerprint": fp.run,
            "fingerprint_parts": fp.parts(),
            "input_hash": fp.run,
            "rig": plan.rig.name,
            "rig_parameters": plan.rig.to_dict(),
            "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
            "n_records": plan.n_records,
            "n_failed": len(failures),
            "n_cached": n_cached,
            "failures": failures,
            "warnings": warnings,
            "reason": plan.reason,
            "eccentricity": run_level.get("eccentricity"),
        }
        return writer.commit(
            run_dir=Path(plan.run_dir), run_level=run_level, provenance=prov,
            status="processed", failures=tuple(failures), warnings=tuple(warnings),
            message=f"{len(writer.rows)} rows, {len(failures)} failed"
                    + (f", {n_cached} from cache" if n_cached else ""),
            computed=tuple(self.computed), n_cached=n_cached,
            elapsed_s=time.time() - plan.t0_wall)

    def _sensor_scale(self, run_level: dict[str, Any], ecc: Any) -> list[tuple[str, str]]:
        """The sensor pairs whose scale no calibration explains
        (:mod:`rubexp.analysis.sensor_scale`), first among the run's warnings."""
        from rubexp.analysis.sensor_scale import scale_warnings

        plan = self.plan
        fitted = ecc.eccentricity_m if ecc is not None and ecc.source == "baseline_fit" \
            else None
        tol = math.hypot(plan.settings.contact_radius_tolerance,
                         plan.settings.clearance_tolerance)
        from rubexp.pipeline.verdict import CHECK

        # the windows flagged by a window check whose reason names the sensors' scales
        flags = [str(CHECK[c].flag) for c in ("free_whirl", "driven_stator",
                                              "rolling_off_clearance", "free_orbit")]
        misjudged = sum(any(r.get(f) is True for f in flags) for r in self.writer.rows)
        texts, entries = scale_warnings(self.writer.rows, plan.rig, tol,
                                        plan.records + plan.baseline, fitted, misjudged)
        if entries:
            run_level["sensor_scale"] = entries
        return [(plan.run_dir, "SENSOR SCALE: " + t) for t in texts]

    def _baseline_unchanged(self, ecc: EccentricityOutcome) -> EccentricityOutcome:
        """The eccentricity, or its failure when a baseline file changed while it was read
        (as :meth:`_unless_changed` for a record)."""
        plan = self.plan
        keys = [f"baseline/{Path(r.source).name}" for r in plan.baseline]
        why = plan.fingerprint.changed(keys)
        if why is None:
            return ecc
        self.changed.update(keys)
        return eccentricity_failed(plan, why)


def eccentricity_failed(plan: RunPlan, why: str) -> EccentricityOutcome:
    """The rig's eccentricity (if any) and why it was not fitted, for a fit that failed."""
    from rubexp.pipeline.products import EccentricityResult

    rig = plan.rig
    where = str(Path(plan.run_dir) / "baseline")
    return EccentricityOutcome(EccentricityResult(
        rig.eccentricity_m, "rig" if rig.eccentricity_m is not None else "none", None,
        failures=((where, f"eccentricity: {why}"),)))


@contextlib.contextmanager
def catch_write_failure(out: Path) -> Iterator[list[str]]:
    """Turn a results set that could not be written (an ``OSError``: no space, read-only,
    permission; a ``ResultsError``: the folder is not a results folder) into one line in
    the yielded list, instead of an exception."""
    caught: list[str] = []
    try:
        yield caught
    except ResultsError as exc:
        caught.append(str(exc))
    except OSError as exc:
        caught.append(writer_failure(exc, out))


def figure_progress(progress: Progress | None, n_records: int
                    ) -> Callable[[int, int, Any], None] | None:
    """``progress`` told of the report's figures as they are drawn: after ``n_records``
    records, their count (all done) and ``report: <figure> (k of n figures)``; with none,
    the figures' count and ``figure <figure>``. Takes a figure's name or a pool's job (whose
    first item is the name)."""
    if progress is None:
        return None
    tell = progress

    def done(k: int, n: int, item: Any) -> None:
        name = item[0] if isinstance(item, tuple) else item
        if n_records > 0:
            tell(n_records, n_records, f"report: {name} ({k} of {n} figures)")
        else:
            tell(k, n, f"figure {name}")

    return done


def draw_report(res: RunResults, outputs: tuple[str, ...], *, force: bool, jobs: int = 1,
                formats: Any = None, progress: Progress | None = None) -> RunResults:
    """Draw the report of ``res`` in ``formats`` (``process_run``'s ``report``: True or None
    for the default formats, else the formats) unless a whole, fresh one is there already
    (``jobs`` > 1: its figures on a local pool; ``progress`` told of each figure drawn, see
    :func:`figure_progress`); a report that cannot be written (no space, read-only) is a
    failure of this call, the results stay."""
    from rubexp.report.style import report_formats
    from rubexp.report.summary import make_report, report_staleness

    exts = report_formats(formats)
    try:
        if force or report_staleness(res, formats=exts) is not None:
            from rubexp.pipeline.executors import REPORT_PRELOAD
            from rubexp.pipeline.task_pool import pool_map

            told = figure_progress(progress, res.n_records)
            make_report(res, redraw=force, formats=exts, progress=told,
                        map_fn=pool_map(jobs, REPORT_PRELOAD, on_done=told) if jobs > 1
                        else None)
    except OSError as exc:
        where = Path(res.out_dir) / "report"
        return res.replace(failures=(*res.failures, (str(where), "report not written: "
                                                     + os_error_message(exc))))
    return res

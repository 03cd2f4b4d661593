"""Processing of one run directory: records -> speed, whirl, runout, regime (+ provenance).

:func:`process_run` is the Python API behind ``rubexp process RUN_DIR``. It fingerprints
everything it will read (rig, records, baseline, settings, version), returns the results
already on disk when they are whole and fresh, and otherwise reads the run lazily, asks the
product graph only for what the requested outputs need, reuses per-record products cached
for unchanged records, and writes the results set as one unit (:class:`~rubexp.results.
ResultsWriter`). A bad record is reported and skipped; the others are processed.
"""

from __future__ import annotations

import contextlib
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

import rubexp
from rubexp._validate import RubexpError, SettingsError, check_option
from rubexp.atomic import free_bytes, os_error_message
from rubexp.pipeline import products as _products  # noqa: F401  (registers the products)
from rubexp.pipeline import products_forces as _products_forces  # noqa: F401  (the same)
from rubexp.pipeline.cache import cache_path, load_cache, save_cache
from rubexp.pipeline.caps import mark_quality, plausibility_warnings, plausible
from rubexp.pipeline.fingerprint import RunFingerprint, fingerprint_run, what_changed
from rubexp.pipeline.graph import Context
from rubexp.pipeline.products import OUTPUT_PRODUCTS
from rubexp.pipeline.settings import OUTPUTS, ProcessSettings
from rubexp.results import (
    ResultsError,
    ResultsWriter,
    RunResults,
    check_results,
    clean_leftovers,
    read_json,
    read_results,
    results_dir,
    writer_failure,
)

__all__ = ["process_run", "resolve_outputs", "freshness", "is_up_to_date", "Progress"]

#: ``progress(n_done, n_total, record_name)``, called after each record.
Progress = Callable[[int, int, str], None]


def resolve_outputs(only: Iterable[str] | str | None) -> tuple[str, ...]:
    """The outputs to produce (all when ``only`` is None), validated, in pipeline order.

    Raises
    ------
    SettingsError
        For an unknown output, or an empty selection (nothing to compute).
    """
    if only is None:
        return OUTPUTS
    names = [only] if isinstance(only, str) else list(only)
    flat = [n.strip() for item in names for n in str(item).split(",") if n.strip()]
    if not flat:
        raise SettingsError("no output named", field="only",
                            expected="one or more of " + ", ".join(OUTPUTS))
    for n in flat:
        check_option(n, OUTPUTS, "only", error=SettingsError)
    return tuple(o for o in OUTPUTS if o in flat)


def _record_outputs(outputs: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(o for o in outputs if o != "eccentricity")


def freshness(out: Path, fp: RunFingerprint, outputs: tuple[str, ...]) -> str | None:
    """Why the results in ``out`` are not fresh for this fingerprint and these outputs, or
    None when they can be used as they are."""
    prov = read_json(out / "provenance.json")
    if prov is None:
        return "no results yet"
    damaged = check_results(out)
    if damaged is not None:
        return f"results damaged or incomplete ({damaged})"
    if prov.get("fingerprint") != fp.run:
        return f"inputs changed ({what_changed(prov.get('fingerprint_parts', {}), fp.parts())})"
    missing = [o for o in outputs if o not in prov.get("outputs", [])]
    if missing:
        return f"outputs not computed before: {', '.join(missing)}"
    return None


def is_up_to_date(run_dir: str | Path, out_dir: str | Path | None = None,
                  settings: ProcessSettings | None = None,
                  only: Iterable[str] | str | None = None) -> bool:
    """Whether the run's results are whole and fresh for these settings and outputs."""
    from rubexp.rig import load_rig

    settings = settings or ProcessSettings()
    try:
        rig = load_rig(run_dir)
    except RubexpError:
        return False
    fp = fingerprint_run(run_dir, rig, settings.settings_hash())
    return freshness(results_dir(run_dir, out_dir), fp, resolve_outputs(only)) is None


def _internal(exc: BaseException) -> str:
    where = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    at = f" (at {Path(where.filename).name}:{where.lineno})" if where else ""
    return f"internal error {type(exc).__name__}: {exc}{at}"


def _record_rows(rctx: Context, name: str, outputs: tuple[str, ...]
                 ) -> tuple[list[dict[str, Any]], dict[str, dict[str, np.ndarray]]]:
    wanted = [p for o in _record_outputs(outputs) for p in OUTPUT_PRODUCTS[o]]
    rows: list[dict[str, Any]] = []
    arrays: dict[str, dict[str, np.ndarray]] = {}
    if not wanted:
        return rows, arrays
    rec = rctx.raw_record
    windows = rctx.get("windows")
    fs = rec.sample_rate_hz
    prepared = rctx.get("record")
    for k, (i0, i1) in enumerate(windows.bounds):
        wctx = Context("window", rctx, bounds=(i0, i1))
        row: dict[str, Any] = {
            "record": name, "window": k, "t_start_s": i0 / fs, "t_end_s": i1 / fs,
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
        if "regime" in wanted and wctx.get("contact") is not None:
            # what the run's pass needs to judge the contact again (rubexp.pipeline.regime_pass)
            arrays.setdefault(f"{name}/window_{k}", {}).update(wctx.get("contact").arrays())
        rows.append(row)
    # quality of the channels the products read (found while converting them: no extra I/O),
    # the dead channels, and the caps they put on the confidence
    flags = [f for fl in getattr(prepared.backend, "flags", {}).values() for f in fl]
    mark_quality(rows, flags, rctx.get("channel_health"))
    return rows, arrays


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


def process_run(
    run_dir: str | Path,
    *,
    out_dir: str | Path | None = None,
    settings: ProcessSettings | Mapping[str, Any] | None = None,
    only: Iterable[str] | str | None = None,
    force: bool = False,
    report: bool | None = None,
    progress: Progress | None = None,
) -> RunResults:
    """Process one run directory.

    Parameters
    ----------
    run_dir : str or Path
        A run directory (``rig.toml``, ``records/``, optional ``baseline/``).
    out_dir : str or Path, optional
        Where results go (default ``RUN_DIR/results``).
    settings : ProcessSettings or mapping, optional
        Processing settings (defaults when omitted; ``rubexp settings`` lists them).
    only : str or iterable of str, optional
        Outputs to produce, among :data:`rubexp.pipeline.settings.OUTPUTS`; the product graph
        computes nothing else. Default: all.
    force : bool
        Redo everything, even what is fresh (no cache, no skip).
    report : bool, optional
        Also write the report (``results/report/``); default False. A report whose files
        are missing, damaged or older than the results is drawn again.
    progress : callable, optional
        ``progress(n_done, n_total, record_name)`` after each record.

    Returns
    -------
    RunResults
        ``status`` is ``"skipped"`` when the results on disk were fresh (read back),
        ``"failed"`` when the run as a whole could not be processed (``message`` says why;
        nothing was written), else ``"processed"``; failed records are in ``failures``.

    Raises
    ------
    RubexpError
        For bad arguments (unknown or no output, bad settings).

    Examples
    --------
    >>> import rubexp, tempfile, pathlib
    >>> run = rubexp.simulate_run("choi1994-case1", pathlib.Path(tempfile.mkdtemp()) / "run",
    ...                           speeds_hz=[5.0, 12.0], sweep="up", baseline=False)
    >>> res = rubexp.process_run(run, only=["whirl", "regime"])
    >>> res.status, res.n_failed, len(res.table)
    ('processed', 0, 2)
    >>> rubexp.process_run(run, only="whirl").status    # fresh: read back, nothing computed
    'skipped'
    """
    t0 = time.perf_counter()
    run_path = Path(run_dir)
    if not isinstance(settings, ProcessSettings):
        settings = ProcessSettings.from_dict(settings or {})
    outputs = resolve_outputs(only)
    out = results_dir(run_path, out_dir)
    settings_hash = settings.settings_hash()

    def failed(message: str) -> RunResults:
        return RunResults(str(run_path), str(out), "failed", message=message,
                          provenance={"settings": settings.to_dict(),
                                      "settings_hash": settings_hash},
                          elapsed_s=time.perf_counter() - t0)

    from rubexp.io import read_run
    from rubexp.rig import load_rig

    if not run_path.is_dir():
        return failed(f"{run_path}: no such run directory (expected a folder with rig.toml "
                      "and records/)")
    try:
        rig = load_rig(run_path)
        fp = fingerprint_run(run_path, rig, settings_hash)
    except RubexpError as exc:
        return failed(str(exc))
    except OSError as exc:  # an input that cannot be read (permission, I/O error)
        return failed(os_error_message(exc))
    clean_leftovers(out)  # what a killed writer left (never a live one's; never raises)
    stale = "forced" if force else freshness(out, fp, outputs)
    if stale is None:
        try:
            res = read_results(out).replace(status="skipped", message="up to date")
        except ResultsError as exc:  # changed between the check and the read
            stale = str(exc)
        else:
            if report:
                res = _report(res, outputs, force=False)
            return res.replace(elapsed_s=time.perf_counter() - t0)
    try:
        run = read_run(run_path)
    except RubexpError as exc:
        return failed(str(exc))
    except OSError as exc:
        return failed(os_error_message(exc))
    if not run.records and not run.failures:
        return failed(f"{run_path / 'records'}: no records (expected one record file per "
                      "acquisition: .h5, .csv + .toml or .mat)")

    run_ctx = Context("run", rig=run.rig, settings=settings, baseline=list(run.baseline))
    failures: list[tuple[str, str]] = [(str(p), str(e)) for p, e in run.failures]
    warnings: list[tuple[str, str]] = []
    rec_outputs = _record_outputs(outputs)
    cache_dir = out / "cache"
    n_cached = 0
    contacts: dict[str, dict[str, np.ndarray]] = {}
    with _catch_write_failure(out) as caught, ResultsWriter(out) as writer:
        for k, rec in enumerate(run.records):
            src = Path(rec.source)
            name, key = src.name, f"{src.parent.name}/{src.name}"
            rec_fp = fp.record(key)
            entry = None if force or not rec_outputs else load_cache(
                cache_path(cache_dir, key), rec_fp, rec_outputs, name)
            if entry is not None:
                _keep_contacts(entry[1], contacts)
                writer.add_windows(*entry)
                n_cached += 1
            else:
                rctx = Context("record", run_ctx, raw_record=rec)
                try:
                    rows, arrays = _record_rows(rctx, name, outputs)
                except RubexpError as exc:
                    failures.append((rec.source, str(exc)))
                    rows = []
                except Exception as exc:  # noqa: BLE001 - one bad record never stops the run
                    failures.append((rec.source, _internal(exc)))
                    rows = []
                else:
                    _keep_contacts(arrays, contacts)
                    writer.add_windows(rows, arrays)
                    if rec_outputs:
                        _save_cache_quietly(cache_path(cache_dir, key), rec_fp, rec_outputs,
                                            rows, arrays, warnings,
                                            writer.projected_bytes(k + 1, len(run.records)))
            if progress is not None:
                progress(k + 1, len(run.records), name)

        run_level: dict[str, Any] = {"rig": run.rig.name}
        if "regime" in outputs:
            from rubexp.pipeline.regime_pass import reassess_regimes

            floor = reassess_regimes(writer.rows, contacts, run.rig, settings)
            run_level["accelerometer_noise_floor_m_s2"] = floor
        if "eccentricity" in outputs:
            ecc = run_ctx.get("eccentricity")
            failures.extend(ecc.failures)
            warnings.extend(ecc.warnings)
            run_level["eccentricity"] = _ecc_dict(ecc)
        from rubexp.results import results_frame

        warnings.extend(plausibility_warnings(writer.rows, str(run_path)))
        trans, trans_warn = _transitions(results_frame(plausible(writer.rows)), outputs,
                                         str(out / "results.csv"))
        warnings.extend(trans_warn)
        if trans is not None:
            run_level["transitions"] = trans
        if "forces" in outputs:
            from rubexp.pipeline.products_forces import friction_run_level, noise_run_level

            run_level["friction_coefficient"], friction_warn = friction_run_level(
                plausible(writer.rows), run.rig, run_level.get("eccentricity"))
            warnings.extend(friction_warn)
            run_level["stator_noise"] = noise_run_level(writer.rows, run.rig.lowpass_hz)
        prov = {
            "rubexp_version": rubexp.__version__,
            "run_dir": str(run_path),
            "settings": settings.to_dict(),
            "settings_hash": settings_hash,
            "outputs": list(outputs),
            "products": sorted(set(run_ctx.computed)),
            "inputs": dict(fp.files),
            "fingerprint": fp.run,
            "fingerprint_parts": fp.parts(),
            "input_hash": fp.run,
            "rig": run.rig.name,
            "rig_parameters": run.rig.to_dict(),
            "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
            "n_records": len(run.records) + sum(
                1 for p, _ in run.failures if Path(p).parent.name == "records"),
            "n_failed": len(failures),
            "n_cached": n_cached,
            "failures": failures,
            "warnings": warnings,
            "reason": stale,
            "eccentricity": run_level.get("eccentricity"),
        }
        res = writer.commit(
            run_dir=run_path, run_level=run_level, provenance=prov, status="processed",
            failures=tuple(failures), warnings=tuple(warnings),
            message=f"{len(writer.rows)} rows, {len(failures)} failed"
                    + (f", {n_cached} from cache" if n_cached else ""),
            computed=tuple(run_ctx.computed), n_cached=n_cached)
    if caught:  # no space, read-only, permission, or not a results folder: nothing replaced
        return failed(caught[0])
    if report:
        res = _report(res, outputs, force=force)
    return res.replace(elapsed_s=time.perf_counter() - t0)


def _keep_contacts(arrays: Mapping[str, Mapping[str, np.ndarray]],
                   into: dict[str, dict[str, np.ndarray]]) -> None:
    for key, named in arrays.items():
        if "contact_noise" in named:
            into[key] = {k: np.asarray(v) for k, v in named.items() if k.startswith("contact_")}


@contextlib.contextmanager
def _catch_write_failure(out: Path) -> Iterator[list[str]]:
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


def _save_cache_quietly(path: Path, fingerprint: str, outputs: tuple[str, ...],
                        rows: list[dict[str, Any]], arrays: dict[str, dict[str, np.ndarray]],
                        warnings: list[tuple[str, str]], reserve_bytes: int = 0) -> None:
    """The cache only saves time: a failure to write it is a warning, not an error, and it
    is not written when it would take the space the rest of the results set needs
    (``reserve_bytes``)."""
    def warn(why: str) -> None:
        if not any(w[0] == str(path.parent) for w in warnings):
            warnings.append((str(path.parent), f"cache not written: {why}"))

    free = free_bytes(path.parent)
    entry_bytes = sum(np.asarray(a).nbytes for named in arrays.values() for a in named.values())
    if free is not None and free - entry_bytes < reserve_bytes:
        warn(f"low disk space: the {free / 1e6:.1f} MB free are kept for the results set "
             f"(about {reserve_bytes / 1e6:.1f} MB needed)")
        return
    try:
        save_cache(path, fingerprint, outputs, rows, arrays)
    except OSError as exc:
        warn(os_error_message(exc).split(": ", 1)[-1])


def _report(res: RunResults, outputs: tuple[str, ...], *, force: bool) -> RunResults:
    """Draw the report of ``res`` unless a whole, fresh one is there already; a report that
    cannot be written (no space, read-only) is a failure of this call, the results stay."""
    from rubexp.report.summary import make_report, report_staleness

    try:
        if force or report_staleness(res) is not None:
            make_report(res, redraw=force)
    except OSError as exc:
        where = Path(res.out_dir) / "report"
        return res.replace(failures=(*res.failures, (str(where), "report not written: "
                                                     + os_error_message(exc))))
    return res

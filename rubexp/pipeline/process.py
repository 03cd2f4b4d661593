"""Processing of one run directory: records -> speed, whirl, runout, regime (+ provenance).

``process_run`` is the Python API behind ``rubexp process RUN_DIR``. It reads the run lazily,
asks the product graph only for what the requested outputs need, reuses per-record products
already computed for unchanged inputs, and writes ``results.csv``, ``results.h5`` and
``provenance.json`` atomically. A bad record is reported and skipped; the others are processed.
"""

from __future__ import annotations

import hashlib
import math
import pickle
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

import numpy as np

import rubexp
from rubexp._validate import RubexpError, SettingsError, check_option
from rubexp.io._common import atomic_path
from rubexp.pipeline import products as _products  # noqa: F401  (registers the products)
from rubexp.pipeline.graph import Context
from rubexp.pipeline.outputs import read_json, results_frame, write_json, write_results
from rubexp.pipeline.products import OUTPUT_PRODUCTS
from rubexp.pipeline.settings import OUTPUTS, ProcessSettings

__all__ = ["RunResult", "process_run", "run_fingerprint", "is_up_to_date", "resolve_outputs"]

Status = Literal["processed", "skipped", "failed"]
_CACHE_VERSION = 1


@dataclass(frozen=True)
class RunResult:
    """Small, picklable summary of processing one run."""

    run_dir: str
    out_dir: str
    status: Status
    n_records: int = 0
    n_failed: int = 0
    failures: tuple[tuple[str, str], ...] = ()
    warnings: tuple[tuple[str, str], ...] = ()
    message: str = ""
    results_csv: str | None = None
    input_hash: str = ""
    settings_hash: str = ""
    elapsed_s: float = 0.0
    computed: tuple[str, ...] = field(default=(), compare=False)

    @property
    def ok(self) -> bool:
        """True when nothing failed."""
        return self.status != "failed" and self.n_failed == 0


def resolve_outputs(only: Iterable[str] | str | None) -> tuple[str, ...]:
    """The outputs to produce (all when ``only`` is None), validated."""
    if only is None:
        return OUTPUTS
    names = [only] if isinstance(only, str) else list(only)
    flat = [n.strip() for item in names for n in item.split(",") if n.strip()]
    for n in flat:
        check_option(n, OUTPUTS, "only", error=SettingsError)
    return tuple(o for o in OUTPUTS if o in flat)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _input_files(run_dir: Path) -> list[Path]:
    files = [run_dir / "rig.toml"]
    for sub in ("records", "baseline"):
        d = run_dir / sub
        if d.is_dir():
            files.extend(sorted(p for p in d.iterdir() if p.is_file()
                                and not p.name.startswith(".")))
    return [p for p in files if p.exists()]


def _hash_inputs(run_dir: Path) -> tuple[dict[str, str], str]:
    per = {str(p.relative_to(run_dir)): _sha256(p) for p in _input_files(run_dir)}
    total = hashlib.sha256("\n".join(f"{k} {v}" for k, v in sorted(per.items())).encode())
    return per, total.hexdigest()


def run_fingerprint(run_dir: str | Path, settings: ProcessSettings | None = None,
                    only: Iterable[str] | str | None = None) -> tuple[str, str]:
    """(input_hash, settings_hash) of a run: hashes of the files, no processing."""
    settings = settings or ProcessSettings()
    return _hash_inputs(Path(run_dir))[1], settings.settings_hash()


def _default_out(run_dir: Path, out_dir: str | Path | None) -> Path:
    return Path(out_dir) if out_dir is not None else run_dir / "results"


def is_up_to_date(run_dir: str | Path, out_dir: str | Path | None = None,
                  settings: ProcessSettings | None = None,
                  only: Iterable[str] | str | None = None) -> bool:
    """Whether the run's provenance shows the same inputs, settings and products."""
    run_dir = Path(run_dir)
    settings = settings or ProcessSettings()
    out = _default_out(run_dir, out_dir)
    if read_json(out / "provenance.json") is None:
        return False  # no need to hash the inputs
    return _matches(out, run_fingerprint(run_dir, settings)[0], settings.settings_hash(), only)


def _matches(out: Path, input_hash: str, settings_hash: str,
             only: Iterable[str] | str | None) -> bool:
    prov = read_json(out / "provenance.json")
    if prov is None:
        return False
    return (prov.get("input_hash") == input_hash
            and prov.get("settings_hash") == settings_hash
            and prov.get("rubexp_version") == rubexp.__version__
            and set(resolve_outputs(only)) <= set(prov.get("outputs", []))
            and (out / "results.csv").exists())


def _record_rows(rctx: Context, rec: Any, name: str, outputs: tuple[str, ...]
                 ) -> tuple[list[dict[str, Any]], dict[str, dict[str, np.ndarray]]]:
    wanted = [p for o in outputs if o != "eccentricity" for p in OUTPUT_PRODUCTS[o]]
    rows: list[dict[str, Any]] = []
    arrays: dict[str, dict[str, np.ndarray]] = {}
    if not wanted:
        return rows, arrays
    windows = rctx.get("windows")
    fs = rec.sample_rate_hz
    for k, (i0, i1) in enumerate(windows.bounds):
        wctx = Context("window", {"bounds": (i0, i1)}, parent=rctx)
        row: dict[str, Any] = {
            "record": name, "window": k, "t_start_s": i0 / fs, "t_end_s": i1 / fs,
            "nominal_speed_hz": (rec.nominal_speed_hz if rec.nominal_speed_hz is not None
                                 else math.nan),
            "sweep_direction": str(rec.extra.get("sweep_direction", "")),
            "flag_ramp": windows.ramp,
            "flag_lowpass_applied": any("lowpass" in s for s in rctx.get("record").provenance),
        }
        for p in wanted:
            value = wctx.get(p)
            if p == "spectra":
                arrays[f"{name}/window_{k}"] = value
            else:
                row.update(value)
        if "confidence" in row:
            row["flag_low_confidence"] = bool(row["confidence"] < 0.7)
        rows.append(row)
    # quality of the channels the products read (found while converting them: no extra I/O)
    flags = [f for fl in getattr(rctx.get("record").backend, "flags", {}).values() for f in fl]
    for row in rows:
        row["flag_clipped"] = any(f.kind == "clipped" for f in flags)
        row["flag_flat"] = any(f.kind == "flat" for f in flags)
        row["quality"] = "; ".join(f"{f.field}: {f.message}" for f in flags)
        if row["flag_clipped"] and "confidence" in row:
            # a clipped orbit understates runouts and distorts the spectrum: do not trust it
            row["confidence"] = min(row["confidence"], 0.5)
            row["flag_low_confidence"] = True
    return rows, arrays


def process_run(
    run_dir: str | Path,
    *,
    out_dir: str | Path | None = None,
    settings: ProcessSettings | Mapping[str, Any] | None = None,
    only: Iterable[str] | str | None = None,
    force: bool = False,
    report: bool | None = None,
) -> RunResult:
    """Process one run directory.

    Parameters
    ----------
    run_dir : str or Path
        A run directory (``rig.toml``, ``records/``, optional ``baseline/``).
    out_dir : str or Path, optional
        Where results go (default ``RUN_DIR/results``).
    settings : ProcessSettings or mapping, optional
        Processing settings (defaults when omitted).
    only : str or iterable of str, optional
        Outputs to produce, among :data:`rubexp.pipeline.settings.OUTPUTS`; the product graph
        computes nothing else. Default: all.
    force : bool
        Redo even when the provenance shows the same inputs and settings.
    report : bool, optional
        Also write the report (``results/report/``); default False.

    Returns
    -------
    RunResult
        The summary; ``status`` is ``"failed"`` only when the run as a whole could not be
        processed (its records' failures are counted in ``n_failed``).

    Raises
    ------
    RubexpError
        For bad arguments (unknown output, bad settings).
    """
    t0 = time.perf_counter()
    run_path = Path(run_dir)
    if not isinstance(settings, ProcessSettings):
        settings = ProcessSettings.from_dict(settings or {})
    outputs = resolve_outputs(only)
    out = _default_out(run_path, out_dir)
    settings_hash = settings.settings_hash()
    try:
        per_file, input_hash = _hash_inputs(run_path)
        # inputs hashed once: the same hashes decide the skip and go into the provenance
        if not force and _matches(out, input_hash, settings_hash, outputs):
            prov = read_json(out / "provenance.json") or {}
            return RunResult(str(run_path), str(out), "skipped",
                             n_records=int(prov.get("n_records", 0)),
                             n_failed=int(prov.get("n_failed", 0)),
                             failures=tuple(tuple(x) for x in prov.get("failures", [])),
                             message="up to date", results_csv=str(out / "results.csv"),
                             input_hash=input_hash, settings_hash=settings_hash,
                             elapsed_s=time.perf_counter() - t0)
        from rubexp.io import read_run

        run = read_run(run_path)
    except RubexpError as exc:
        return RunResult(str(run_path), str(out), "failed", message=str(exc),
                         settings_hash=settings_hash, elapsed_s=time.perf_counter() - t0)

    run_ctx = Context("run", {"rig": run.rig, "settings": settings,
                              "baseline": list(run.baseline)})
    failures: list[tuple[str, str]] = [(str(p), str(e)) for p, e in run.failures]
    rows: list[dict[str, Any]] = []
    arrays: dict[str, dict[str, np.ndarray]] = {}
    cache_dir = out / "cache"
    for rec in run.records:
        name = Path(rec.source).name
        rel = str(Path(rec.source).resolve().relative_to(run_path.resolve()))
        key = per_file.get(rel, "")
        cache_file = cache_dir / f"{Path(name).stem}.pkl"
        cached = None if force else _load_cache(cache_file, key, settings_hash, outputs)
        if cached is not None:
            rows.extend(cached[0])
            arrays.update(cached[1])
            continue
        rctx = Context("record", {"raw_record": rec}, parent=run_ctx)
        try:
            r_rows, r_arrays = _record_rows(rctx, rec, name, outputs)
        except RubexpError as exc:
            failures.append((rec.source, str(exc)))
            continue
        except Exception as exc:  # noqa: BLE001 - one bad record never stops the run
            failures.append((rec.source, f"{type(exc).__name__}: {exc}"))
            continue
        rows.extend(r_rows)
        arrays.update(r_arrays)
        _save_cache(cache_file, key, settings_hash, outputs, r_rows, r_arrays)

    run_attrs: dict[str, Any] = {"rig": run.rig.name}
    warnings: list[tuple[str, str]] = []
    if "eccentricity" in outputs:
        ecc = run_ctx.get("eccentricity")
        failures.extend(ecc.failures)
        warnings.extend(ecc.warnings)
        run_attrs["eccentricity"] = _ecc_dict(ecc)
    df = results_frame(rows)
    write_results(out, df, arrays, run_attrs)
    n_failed = len(failures)
    prov = {
        "rubexp_version": rubexp.__version__,
        "settings": settings.to_dict(),
        "settings_hash": settings_hash,
        "outputs": list(outputs),
        "products": sorted(set(run_ctx.computed)),
        "inputs": per_file,
        "input_hash": input_hash,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "n_records": len(run.records) + len(run.failures),
        "n_failed": n_failed,
        "failures": failures,
        "warnings": warnings,
        "rig": run.rig.name,
        **run_attrs,
    }
    write_json(out / "provenance.json", prov)
    result = RunResult(str(run_path), str(out), "processed", n_records=prov["n_records"],
                       n_failed=n_failed, failures=tuple(failures), warnings=tuple(warnings),
                       message=f"{len(rows)} rows, {n_failed} failed",
                       results_csv=str(out / "results.csv"), input_hash=input_hash,
                       settings_hash=settings_hash, elapsed_s=time.perf_counter() - t0,
                       computed=tuple(run_ctx.computed))
    if report:
        import dataclasses

        from rubexp.report.summary import make_report

        make_report(run_path, out_dir=out, processed=result)
        result = dataclasses.replace(result, elapsed_s=time.perf_counter() - t0)
    return result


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
        })
    return d


def _load_cache(path: Path, key: str, settings_hash: str, outputs: tuple[str, ...]
                ) -> tuple[list[dict[str, Any]], dict[str, dict[str, np.ndarray]]] | None:
    if not key or not path.exists():
        return None
    try:
        with open(path, "rb") as f:
            c = pickle.load(f)  # noqa: S301 - our own cache file
    except Exception:  # noqa: BLE001 - a broken cache is recomputed
        return None
    want = {o for o in outputs if o != "eccentricity"}
    if (c.get("version") != _CACHE_VERSION or c.get("key") != key
            or c.get("settings_hash") != settings_hash or not want <= set(c.get("outputs", ()))
            or c.get("rubexp_version") != rubexp.__version__):
        return None
    return c["rows"], c["arrays"]


def _save_cache(path: Path, key: str, settings_hash: str, outputs: tuple[str, ...],
                rows: list[dict[str, Any]], arrays: dict[str, dict[str, np.ndarray]]) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        pickle.dump({"version": _CACHE_VERSION, "rubexp_version": rubexp.__version__,
                     "key": key, "settings_hash": settings_hash,
                     "outputs": [o for o in outputs if o != "eccentricity"], "rows": rows,
                     "arrays": arrays}, f, protocol=pickle.HIGHEST_PROTOCOL)


"""Cheap stand-ins for ``process_run`` used by the batch and executor tests (no tests here).

They live in their own module so that spawned pool workers and Dask workers can import them by
name (the tests put this folder on ``PYTHONPATH`` for Dask). :func:`fake_process` follows the
``process_run`` contract the batch relies on: results written atomically (``results.csv``
first, ``provenance.json`` last), a run skipped when its provenance shows the same input and
settings hashes (unless ``force``), and a small picklable result.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

# Settings keys that steer the fake (a real ProcessSettings would refuse them).
CONTROL_KEYS = ("crash_on", "raise_on", "sleep_s", "calls_log", "fail_record_on")


@dataclass(frozen=True)
class FakeRunResult:
    """Has the attributes of ``rubexp.pipeline.process.RunResult``."""

    run_dir: str
    out_dir: str
    status: str
    n_records: int
    n_failed: int
    failures: tuple[tuple[str, str], ...]
    message: str
    results_csv: str | None
    input_hash: str
    settings_hash: str
    elapsed_s: float


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def input_hashes(run_dir: Path) -> dict[str, str]:
    """sha256 of rig.toml and every record, by path relative to the run."""
    files = [run_dir / "rig.toml"] + sorted((run_dir / "records").iterdir())
    return {f.relative_to(run_dir).as_posix(): hashlib.sha256(f.read_bytes()).hexdigest()
            for f in files if f.is_file()}


def settings_hash(settings: dict[str, Any] | None) -> str:
    """Stable hash of the settings that change results (control keys excluded)."""
    plain = {k: v for k, v in (settings or {}).items() if k not in CONTROL_KEYS}
    return hashlib.sha256(json.dumps(plain, sort_keys=True).encode()).hexdigest()


def fake_process(
    run_dir: str, *, out_dir: str | None = None, settings: dict[str, Any] | None = None,
    only: tuple[str, ...] | None = None, force: bool = False, report: Any = None,
) -> FakeRunResult:
    """Process a run the cheap way: one results row per record, derived from its bytes."""
    t0 = time.perf_counter()
    s = dict(settings or {})
    run = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else run / "results"
    inputs = input_hashes(run)
    in_hash = hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()
    set_hash = settings_hash(s)
    prov = out / "provenance.json"
    if not force and prov.is_file():
        old = json.loads(prov.read_text(encoding="utf-8"))
        if old["input_hash"] == in_hash and old["settings_hash"] == set_hash:
            return FakeRunResult(str(run), str(out), "skipped", old["n_records"], 0, (),
                                 "up to date", str(out / "results.csv"), in_hash, set_hash,
                                 time.perf_counter() - t0)
    if s.get("calls_log"):
        with open(s["calls_log"], "a", encoding="utf-8") as fh:
            fh.write(run.name + "\n")
    if s.get("crash_on") and s["crash_on"] == run.name:
        os._exit(3)  # simulate a segfaulting worker
    if s.get("raise_on") and s["raise_on"] == run.name:
        raise RuntimeError(f"boom on {run.name}")
    if s.get("sleep_s"):
        time.sleep(float(s["sleep_s"]))
    gain = float(s.get("gain", 1.0))
    records = sorted(k for k in inputs if k.startswith("records/"))
    failures = []
    lines = ["record,window,speed_hz,whirl_hz,sweep_direction,nominal_speed_hz"]
    for i, rec in enumerate(records):
        if s.get("fail_record_on") == run.name and i == 0:
            failures.append((rec, "truncated record"))
            continue
        digest = int(inputs[rec][:8], 16)
        speed = gain * (1.0 + digest % 1000 / 10.0)
        lines.append(f"{Path(rec).name},0,{speed!r},{-0.3 * speed!r},up,{float(i)!r}")
    out.mkdir(parents=True, exist_ok=True)
    _atomic_write(out / "results.csv", "\n".join(lines) + "\n")
    _atomic_write(prov, json.dumps({"input_hash": in_hash, "settings_hash": set_hash,
                                    "inputs": inputs, "n_records": len(records)}))
    return FakeRunResult(str(run), str(out), "processed", len(records), len(failures),
                         tuple(failures), "", str(out / "results.csv"), in_hash, set_hash,
                         time.perf_counter() - t0)


def make_campaign(root: Path, n_runs: int = 5, n_records: int = 3) -> list[Path]:
    """A campaign of tiny run directories under ``root`` (records are opaque bytes).

    Runs are spread over two rig folders; a stray ``results/`` folder holding a rig.toml and
    a hidden folder must not be taken for runs.
    """
    from rubexp.rig import bundled_rig, rig_to_toml

    runs = []
    for i in range(n_runs):
        rig = "choi1994-case1" if i % 2 == 0 else "choi1994-case2"
        run = root / rig / f"run_{i:03d}"
        (run / "records").mkdir(parents=True)
        (run / "rig.toml").write_text(rig_to_toml(bundled_rig(rig)), encoding="utf-8")
        for j in range(n_records):
            (run / "records" / f"rec_{j:03d}.h5").write_bytes(f"{i}-{j}".encode() * 7)
        runs.append(run)
    decoy = root / "choi1994-case1" / "results" / "old"
    (decoy / "records").mkdir(parents=True)
    (decoy / "rig.toml").write_text("name = 'x'\n", encoding="utf-8")
    (root / ".hidden" / "records").mkdir(parents=True)
    (root / ".hidden" / "rig.toml").write_text("name = 'x'\n", encoding="utf-8")
    return runs


@dataclass(frozen=True)
class CrashingBackend:
    """A record backend that kills the pool worker reading it (``os._exit``, as a segfault
    in a reader would); in the test process itself it raises instead."""

    def read_channel(self, name: str) -> Any:
        import multiprocessing

        if multiprocessing.parent_process() is not None:
            os._exit(3)
        raise RuntimeError("CrashingBackend read in the test process")

    def read_truth(self) -> None:
        return None

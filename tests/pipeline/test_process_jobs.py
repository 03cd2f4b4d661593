"""``process_run(jobs=N)``: records on a local pool give the results of processing them one
after the other, to the byte; a record that kills its worker fails alone; cached records
and a script without a ``__main__`` guard work on the pool too.

On the code before (no ``jobs``; one record after the other in the calling process) each of
these would have failed: ``jobs`` was not an argument, and there was no pool to test.
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import pytest
from test_batch_fakes import CrashingBackend

from rubexp.pipeline.assemble import RunPlan
from rubexp.pipeline.process import assemble_run, plan_run, process_run
from rubexp.results import RESULT_FILES, read_json

HERE = Path(__file__).resolve().parent


def _bytes(out: Path) -> dict[str, bytes]:
    return {n: (out / n).read_bytes() for n in RESULT_FILES}


@pytest.fixture(scope="module")
def tiny(case1_run_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A private copy of the small case-1 run (6 records, 2 baselines)."""
    dst = tmp_path_factory.mktemp("jobs") / "run"
    shutil.copytree(case1_run_dir, dst, ignore=shutil.ignore_patterns("results"))
    return dst


@pytest.fixture(scope="module")
def serial_set(tiny: Path) -> dict[str, bytes]:
    res = process_run(tiny, out_dir=tiny / "serial", jobs=1)
    assert res.status == "processed" and res.ok, res.message
    return _bytes(tiny / "serial")


def test_a_pool_gives_the_bytes_of_one_record_after_the_other(
        tiny: Path, serial_set: dict[str, bytes]) -> None:
    seen: list[tuple[int, int, str]] = []
    res = process_run(tiny, out_dir=tiny / "pool", jobs=2,
                      progress=lambda i, n, name: seen.append((i, n, name)))
    assert res.status == "processed" and res.ok, res.message
    assert _bytes(tiny / "pool") == serial_set
    serial, pool = (read_json(tiny / d / "provenance.json") for d in ("serial", "pool"))
    assert serial is not None and pool is not None
    assert pool["products"] == serial["products"] and pool["files"] == serial["files"]
    # progress in record order, once per record, whatever order the workers finished in
    assert [(i, n) for i, n, _ in seen] == [(i, 6) for i in range(1, 7)]
    assert [name for *_, name in seen] == list(res.table["record"])


def test_changed_records_on_a_pool_and_cached_ones_give_the_same_bytes(
        tiny: Path, tmp_path: Path) -> None:
    """The first record changed: it is computed on the pool, the five after it come from the
    cache (read when their turn comes); the set is that of a forced serial run."""
    run = tmp_path / "run"
    shutil.copytree(tiny, run, ignore=shutil.ignore_patterns("serial", "pool", "results"))
    assert process_run(run, jobs=2).ok
    first = sorted((run / "records").iterdir())[0]
    with h5py.File(first, "a") as f:  # new bytes, same samples: recomputed, same results
        f.attrs["description"] = "edited"
    again = process_run(run, jobs=2)
    assert again.status == "processed" and again.n_cached == 5, again.message
    forced = process_run(run, out_dir=tmp_path / "forced", force=True, jobs=1)
    assert forced.n_cached == 0
    assert _bytes(run / "results") == _bytes(tmp_path / "forced")


def test_a_record_that_kills_its_worker_fails_alone(tiny: Path) -> None:
    plan = plan_run(tiny, out_dir=tiny / "crash", force=True)
    assert isinstance(plan, RunPlan)
    bad = dataclasses.replace(plan.records[2], backend=CrashingBackend())
    plan = dataclasses.replace(plan, records=(*plan.records[:2], bad, *plan.records[3:]))
    res = assemble_run(plan, jobs=2)
    assert res.status == "processed"
    assert res.failures == ((bad.source, "the worker process died while processing this "
                                         "record (crash, os._exit or kill)"),)
    assert len(res.table) == 5 and bad.source.split("/")[-1] not in set(res.table["record"])


def test_the_eccentricity_fitted_while_the_records_open_is_the_serial_one(
        tiny: Path, serial_set: dict[str, bytes]) -> None:
    from rubexp.pipeline.process import EarlyEccentricity

    with EarlyEccentricity(enabled=True) as early:
        plan = plan_run(tiny, out_dir=tiny / "early", jobs=2, early=early)
        assert isinstance(plan, RunPlan) and early.submitted and plan.baseline
        res = assemble_run(plan, jobs=2, early=early)
    assert res.status == "processed" and res.ok
    assert _bytes(tiny / "early") == serial_set
    with EarlyEccentricity(enabled=False) as off:  # disabled: computed with the records
        plan = plan_run(tiny, out_dir=tiny / "early_off", jobs=2, early=off)
        assert isinstance(plan, RunPlan) and not off.submitted


def test_an_eccentricity_fit_that_kills_its_worker_fails_alone(tiny: Path) -> None:
    from rubexp.pipeline.process import EarlyEccentricity

    plan = plan_run(tiny, out_dir=tiny / "ecc_crash", force=True)
    assert isinstance(plan, RunPlan) and plan.baseline
    bad = dataclasses.replace(plan.baseline[0], backend=CrashingBackend())
    with EarlyEccentricity(enabled=True) as early:  # four baselines: the fit reads them
        early.submit(plan.rig, plan.settings, (bad, *plan.baseline, plan.baseline[-1]))
        res = assemble_run(plan, jobs=2, early=early)
    assert res.status == "processed" and len(res.table) == 6
    assert any("eccentricity: the worker process died" in msg for _, msg in res.failures), \
        res.failures


_SCRIPT = """
import sys
from rubexp.pipeline.process import process_run
res = process_run(sys.argv[1], out_dir=sys.argv[2], jobs=2)
print(res.status, len(res.table))
"""


def test_a_script_without_a_main_guard_is_not_run_again_by_the_workers(
        tiny: Path, tmp_path: Path) -> None:
    """multiprocessing runs the caller's main script again in every worker it starts unless
    told not to: without the guard each worker would have processed the run itself."""
    script = tmp_path / "unguarded.py"
    script.write_text(_SCRIPT, encoding="utf-8")
    proc = subprocess.run([sys.executable, str(script), str(tiny), str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=300,
                          cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split("\n") == ["processed 6", ""], proc.stdout
    assert "Traceback" not in proc.stderr


def test_the_early_fit_is_used_once_the_pool_server_is_up(monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    import time

    from rubexp.pipeline import executors, process

    monkeypatch.setattr(executors, "_SERVER_SINCE", [])
    assert not process._server_ready()  # no server yet: the records are opened first
    monkeypatch.setattr(executors, "_SERVER_SINCE", [time.monotonic()])
    assert not process._server_ready()  # still importing its preload
    monkeypatch.setattr(executors, "_SERVER_SINCE", [time.monotonic() - 10.0])
    assert process._server_ready()


def test_contact_arrays_a_worker_packed_are_kept_as_numbers() -> None:
    """Whatever their size, the contact arrays the regime reassessment is handed are numbers
    (today's are at most 8 values, never packed; a packed one gave a 0-d object array)."""
    import numpy as np

    from rubexp.pipeline.assemble import _keep_contacts
    from rubexp.results.packed import PackedArray, pack_array

    lows = np.linspace(0.9e-3, 1.0e-3, 3000)
    packed = pack_array(lows)
    assert isinstance(packed, PackedArray)
    kept: dict[str, dict[str, np.ndarray]] = {}
    _keep_contacts({"r.h5/window_000": {"contact_noise": np.array([1e-6, 2e-6]),
                                        "contact_block_low_m": packed,
                                        "orbit": pack_array(lows + 0j)}}, kept)
    got = kept["r.h5/window_000"]
    assert set(got) == {"contact_noise", "contact_block_low_m"}
    assert got["contact_block_low_m"].dtype == np.float32
    np.testing.assert_allclose(got["contact_block_low_m"], lows, rtol=1e-6)

"""Benchmark of batch reprocessing (``rubexp bench batch``): pool speed-up and Dask overhead.

0. Unequal runs: the case-1 sample (74 records) and the first 8 records of the case-2 sample
   (simulated runs of the same sizes when the samples are missing), with 1 and with 2
   workers, on the local pool, on a Dask LocalCluster the batch starts (its start-up timed
   too; its workers fork from the pool's server, started first as ``--dask-local`` starts
   it) and on an existing Dask cluster (``--scheduler``: started and warmed up before).
   Records are the unit of work, so the long run no longer holds one worker while the
   other idles. Target: 2 workers >= 1.7x one, pool and Dask; beside it the machine's own
   parallel ceiling in the same run (:mod:`rubexp.bench._ceiling`).
1. The sample campaign (``data_samples/choi1994-case1`` and ``-case2`` when present, else the
   same two cases simulated here, stepped up and down) and scaled-up copies of it (hard-linked
   run directories, so every copy has its own ``results/``) are processed with ``force=True``
   serially and on a local process pool (spawn, and forkserver with rubexp preloaded): wall
   time, time per run and the pool's speed-up over serial.
2. The per-run overhead of each executor, from a no-op processing function: the slope of wall
   time against run count between a small and a large batch, so that the fixed cost of
   starting the pool or cluster cancels; the fixed cost is the intercept.

Wall times on a shared machine are noisy: each figure is the best of ``repeats``.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rubexp.bench._ceiling import parallel_ceiling
from rubexp.pipeline.batch import discover_runs, run_batch
from rubexp.pipeline.executors import ExecutorSpec, default_jobs

__all__ = ["run", "noop_process"]

_REPO_SAMPLES = Path(__file__).resolve().parents[2] / "data_samples"


def noop_process(run_dir: str, *, out_dir: str | None = None, settings: Any = None,
                 only: Any = None, force: bool = False, report: Any = None) -> None:
    """A processing function that does nothing: what is left is the executor's overhead."""
    return None


def _sample_runs(work: Path) -> list[Path]:
    runs = [p for p in (_REPO_SAMPLES / "choi1994-case1", _REPO_SAMPLES / "choi1994-case2")
            if p.is_dir()]
    if len(runs) == 2:
        return runs
    from rubexp.sim.sweeps import simulate_run

    return [simulate_run(case, work / "samples" / case, speeds_hz=(6.0, 10.0, 14.0, 18.0),
                         sweep="both", duration_s=2.0, settle_s=1.0, sample_rate_hz=5000.0,
                         seed=1, baseline_speeds_hz=(8.0, 16.0))
            for case in ("choi1994-case1", "choi1994-case2")]


def _link_tree(src: Path, dst: Path) -> None:
    """Copy a run directory as hard links (a copy where links are not possible)."""
    for dirpath, dirnames, filenames in os.walk(src):
        dirnames[:] = [d for d in dirnames if d != "results"]
        rel = Path(dirpath).relative_to(src)
        (dst / rel).mkdir(parents=True, exist_ok=True)
        for f in filenames:
            try:
                os.link(Path(dirpath) / f, dst / rel / f)
            except OSError:
                shutil.copy2(Path(dirpath) / f, dst / rel / f)


def _scaled_campaign(samples: Sequence[Path], n_runs: int, root: Path) -> Path:
    if root.exists():
        return root
    for i in range(n_runs):
        src = samples[i % len(samples)]
        _link_tree(src, root / f"copy_{i // len(samples):03d}" / src.name)
    return root


def _time(root: Path, spec: ExecutorSpec, repeats: int, **kw: Any) -> tuple[float, Any]:
    best, res = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = run_batch(root, executor=spec, force=True, campaign=False, **kw)
        best = min(best, time.perf_counter() - t0)
    assert res is not None, "no batch ran"
    assert not res.failed, res.table()
    return best, res


def _unequal_campaign(work: Path) -> Path:
    """One run of all of the case-1 sample's records and one of 8 of case-2's."""
    from rubexp.bench.process import make_sweep_run

    samples = _sample_runs(work)
    root = work / "unequal"
    make_sweep_run(samples[0], root / "long", None, baseline=True)
    n_short = min(8, sum(1 for _ in (samples[1] / "records").iterdir()))
    make_sweep_run(samples[1], root / "short", n_short, baseline=True)
    return root


def unequal_rows(root: Path, repeats: int = 2, dask: bool = True
                 ) -> list[tuple[str, float, float]]:
    """Table 0: ``(executor, wall with 1 worker, wall with 2 workers)`` for the unequal
    campaign under ``root`` (best of ``repeats``, force, no campaign table)."""
    rows = []
    if dask:
        # the pool's server as `rubexp batch --dask-local` starts it, with distributed
        # imported: its LocalCluster's workers fork from it (started here without, by the
        # local pool's rows, each Dask worker would import distributed itself, 0.3-0.5 s)
        from rubexp.pipeline.executors import prestart_pool

        prestart_pool(("distributed",))
    warm = ExecutorSpec(jobs=2)
    _time(root, warm, 1, only=("speed",))  # the pool's server and imports out of the timing
    one, _ = _time(root, ExecutorSpec(jobs=1), repeats)
    two, _ = _time(root, ExecutorSpec(jobs=2), repeats)
    rows.append(("local pool", one, two))
    if dask:
        one, _ = _time(root, ExecutorSpec(kind="dask", jobs=1), repeats)
        two, _ = _time(root, ExecutorSpec(kind="dask", jobs=2), repeats)
        rows.append(("dask LocalCluster (start-up timed)", one, two))
        import logging

        import distributed

        walls = []
        for n in (1, 2):
            # CRITICAL: a worker's heartbeat racing the scheduler's close at the end logs an
            # ERROR with a traceback (seen once in the middle of this table)
            with distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                          dashboard_address=None, memory_limit="2GiB",
                                          silence_logs=logging.CRITICAL) as cluster:
                spec = ExecutorSpec(kind="dask", scheduler=cluster.scheduler_address)
                _time(root, spec, 1, only=("speed",))  # the workers' imports
                walls.append(_time(root, spec, repeats)[0])
        rows.append(("dask cluster (--scheduler, warm)", walls[0], walls[1]))
    return rows


def format_unequal(rows: Sequence[tuple[str, float, float]], label: str,
                   ceiling: float | None = None) -> str:
    """Table 0 as text, with the verdict on 1.7x; ``ceiling``: the machine's parallel
    ceiling on 2 workers measured in the same run
    (:func:`~rubexp.bench._ceiling.parallel_ceiling`)."""
    out = [f"Table 0: unequal runs ({label}), force, best of 2",
           f"{'executor':<36} {'1 worker s':>10} {'2 workers s':>11} {'speed-up':>9}"]
    for name, one, two in rows:
        verdict = "MET" if one / two >= 1.7 else "NOT met"
        out.append(f"{name:<36} {one:>10.2f} {two:>11.2f} {one / two:>8.2f}x  "
                   f"(target 1.7x: {verdict})")
    if ceiling is not None:
        out.append(f"{'machine ceiling (reference task)':<36} {'':>10} {'':>11} "
                   f"{ceiling:>8.2f}x  (a perfectly parallel numpy task, this run)")
    return "\n".join(out)


def run(sizes: Sequence[int] = (2,), repeats: int = 1,
        overhead_sizes: tuple[int, int] = (20, 200), dask: bool = True) -> str:
    """Run the benchmark and return its tables.

    Parameters
    ----------
    sizes : sequence of int
        Campaign sizes (runs) for the speed-up table; 2 is the sample campaign itself. A run
        of the sample campaign (74 records) takes about 10 s to process on one core, so 200
        runs with real processing take about half an hour serially: pass ``sizes=(2, 20,
        200)`` for that; the 200-run overhead rows below use no-op processing.
    repeats : int
        Best of this many batches per figure.
    overhead_sizes : (int, int)
        The small and large batch of the overhead fit.
    dask : bool
        Include Dask LocalCluster rows (needs ``rubexp[dask]``).
    """
    jobs = default_jobs()
    specs = [("serial", ExecutorSpec(kind="serial")),
             (f"pool x{jobs} spawn", ExecutorSpec(jobs=jobs, mp_context="spawn")),
             (f"pool x{jobs} forkserver", ExecutorSpec(jobs=jobs, mp_context="forkserver"))]
    if dask:
        specs.append((f"dask local x{jobs}", ExecutorSpec(kind="dask", jobs=jobs)))
    out = [f"batch benchmark: {jobs} CPUs available, best of {repeats}, force=True",
           ""]
    with tempfile.TemporaryDirectory(prefix="rubexp-bench-batch-") as tmp:
        work = Path(tmp)
        unequal = _unequal_campaign(work)
        n_long = sum(1 for _ in (unequal / "long" / "records").iterdir())
        n_short = sum(1 for _ in (unequal / "short" / "records").iterdir())
        out += [format_unequal(unequal_rows(unequal, dask=dask),
                               f"{n_long} + {n_short} records", ceiling=parallel_ceiling(2)),
                ""]
        samples = _sample_runs(work)
        n_rec = sum(len(list((s / "records").iterdir())) for s in samples)
        out.append(f"sample campaign: {len(samples)} runs, {n_rec} records "
                   f"({', '.join(s.name for s in samples)})")
        out.append("")
        out.append("runs  executor                 wall_s   s/run  speed-up")
        out.append("----  -----------------------  -------  ------  --------")
        for n in sizes:
            root = work / f"camp{n}"
            if n == len(samples):
                root.mkdir()
                for s in samples:
                    _link_tree(s, root / s.name)
            else:
                _scaled_campaign(samples, n, root)
            assert len(discover_runs(root)) == n
            serial_s = None
            for label, spec in specs:
                wall, _ = _time(root, spec, repeats)
                serial_s = wall if serial_s is None else serial_s
                out.append(f"{n:>4}  {label:<23}  {wall:7.2f}  {wall / n:6.3f}  "
                           f"{serial_s / wall:8.2f}")
        out.append("")
        lo, hi = overhead_sizes
        out.append(f"executor overhead (no-op processing; slope between {lo} and {hi} runs)")
        out.append("executor                 fixed_s  ms/run")
        out.append("-----------------------  -------  ------")
        roots = {n: _scaled_campaign(samples, n, work / f"camp{n}") for n in (lo, hi)}
        for label, spec in specs:
            t_lo, _ = _time(roots[lo], spec, repeats, process_fn=noop_process)
            t_hi, _ = _time(roots[hi], spec, repeats, process_fn=noop_process)
            per = (t_hi - t_lo) / (hi - lo)
            out.append(f"{label:<23}  {t_lo - per * lo:7.2f}  {1e3 * per:6.2f}")
    return "\n".join(out)


if __name__ == "__main__":
    print(run())

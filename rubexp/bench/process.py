"""Benchmark of processing (``rubexp bench process``): end-to-end cost, and time against error.

Table 1: wall time of a 40-record sweep (the first 40 records of ``data_samples/choi1994-case1``,
else a simulated sweep), every row in one process after a warm-up run, best of 3, fresh output
per repeat, ``force=True``: (a) the baseline ``read_run`` + every channel in SI + one
``numpy.fft.fft`` per channel; (b) the full :func:`~rubexp.pipeline.process.process_run`;
(c) ``only="whirl"``; (d) ``only="regime"``; (e) the full run again without ``force`` (up to
date); (f) the full run with ``baseline/`` (eccentricity fit). Table 1b: (a)-(e) again in a
child process whose BLAS runs on one thread.

Table 2: time against error on simulated case-1 and case-2 run-ups (3-17 Hz, the paper's
backward-whirl triggers, ``truth_detail="full"``), 4 s records cut to their last 0.5-4 s so
that processing sees genuinely shorter records. The whirl is scored against the median true
whirl (records mostly in partial rub left out); the 0-peak runouts
(:func:`~rubexp.analysis.features.orbit_runout`) against those of the true orbits passed
through the measurement's amplitude response (analog Butterworth of the acquisition, then the
zero-phase one of ingestion: ``|H|^3``) and, for the rotor, the raw true orbit. 2a: length x
``spectrum_window`` (pipeline); 2b: length, runouts (pipeline); 2c: peak interpolation at the
signal level (not a pipeline setting): ``dominant(peak_method=m)`` on the pipeline's rotor
orbit within +-3 bins of the line the pipeline picked. ``*`` marks the defaults.
"""

from __future__ import annotations

import math
import shutil
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rubexp._validate import RubexpError, SettingsError
from rubexp.bench._accuracy_tables import table2 as _table2
from rubexp.bench._accuracy_tables import tail_run

__all__ = ["ThroughputRow", "make_sweep_run", "throughput_rows", "format_throughput",
           "tail_run", "run", "N_SWEEP_RECORDS", "TARGET_RATIO"]

_SAMPLES = Path(__file__).resolve().parents[2] / "data_samples"
#: Records in the Table 1 sweep.
N_SWEEP_RECORDS = 40
#: The issue's target: full pipeline within this factor of the read + FFT baseline.
TARGET_RATIO = 4.0
#: Best of this many repeats per Table 1 row.
REPEATS = 3

BASELINE_JOB = "(a) read_run + si + 1 FFT/channel"
FULL_JOB = "(b) process_run (full)"
WHIRL_JOB = "(c) process_run --only whirl"
REGIME_JOB = "(d) process_run --only regime"
AGAIN_JOB = "(e) full again, no force (up to date)"
WITH_BASELINE_JOB = "(f) full + baseline/ (eccentricity fit)"


# --- Table 1: end-to-end cost -----------------------------------------------------------
@dataclass(frozen=True)
class ThroughputRow:
    """One Table 1 row: ``job``, its best wall time ``wall_s`` (s), ``ratio`` to the
    baseline's, ``records_per_s`` of the sweep, and the last repeat's status ``note``."""

    job: str
    wall_s: float
    ratio: float
    records_per_s: float
    note: str = ""


def make_sweep_run(source_run: str | Path, dst: str | Path, n_records: int, *,
                   baseline: bool = False) -> Path:
    """A run directory with ``rig.toml`` and the first ``n_records`` records of ``source_run``.

    Records are hard-linked where possible (copied otherwise); ``baseline/`` comes along when
    ``baseline`` is True. ``dst`` must not exist.
    """
    src, out = Path(source_run), Path(dst)
    files = sorted(p for p in (src / "records").iterdir()
                   if p.is_file() and not p.name.startswith("."))[:n_records]
    if len(files) < n_records:
        raise SettingsError(f"only {len(files)} records", source=src / "records",
                            field="n_records", expected=f"at least {n_records}")
    (out / "records").mkdir(parents=True)
    shutil.copy2(src / "rig.toml", out / "rig.toml")
    pairs = [(p, out / "records" / p.name) for p in files]
    if baseline and (src / "baseline").is_dir():
        (out / "baseline").mkdir()
        pairs += [(p, out / "baseline" / p.name) for p in sorted((src / "baseline").iterdir())
                  if p.is_file() and not p.name.startswith(".")]
    for a, b in pairs:
        try:
            b.hardlink_to(a)
        except OSError:
            shutil.copy2(a, b)
    return out


def _read_and_fft(run_dir: Path) -> str:
    from rubexp.io import read_run

    run = read_run(run_dir)
    for rec in run.records:
        for name in rec.channels:
            np.fft.fft(rec.si(name))
    return f"{len(run.records)} records"


def _process(run_dir: Path, out_dir: Path, *, only: str | None = None, force: bool = True
             ) -> str:
    from rubexp.pipeline.process import process_run

    res = process_run(run_dir, out_dir=out_dir, only=only, force=force)
    if res.status == "failed":
        raise RubexpError(f"processing failed: {res.message}", source=run_dir)
    return res.status + (f", {res.n_failed} failed" if res.n_failed else "")


def throughput_rows(run_dir: str | Path, work_dir: str | Path, *, repeats: int = REPEATS,
                    baseline_run_dir: str | Path | None = None) -> list[ThroughputRow]:
    """Table 1: best-of-``repeats`` wall times of the baseline and the pipeline's jobs.

    Parameters
    ----------
    run_dir : str or Path
        The sweep to process (no ``baseline/``).
    work_dir : str or Path
        Scratch space for the output directories (a fresh one per job and repeat).
    repeats : int
        Repeats per job; the jobs take turns within each repeat, so that a slow spell of a
        shared machine does not fall on one job only.
    baseline_run_dir : str or Path, optional
        The same sweep with ``baseline/``: adds row (f).

    Returns
    -------
    list of ThroughputRow
        Rows (a)-(e), and (f) when asked; ``ratio`` is 1 for (a).
    """
    run_path, work = Path(run_dir), Path(work_dir)
    n = sum(1 for p in (run_path / "records").iterdir() if p.is_file())
    jobs: dict[str, Callable[[Path], tuple[str, float]]] = {}

    def timed(fn: Callable[[], str]) -> tuple[str, float]:
        t0 = time.perf_counter()
        note = fn()
        return note, time.perf_counter() - t0

    def again(out: Path) -> tuple[str, float]:
        _process(run_path, out, force=True)  # untimed: makes the output up to date
        return timed(lambda: _process(run_path, out, force=False))

    jobs[BASELINE_JOB] = lambda out: timed(lambda: _read_and_fft(run_path))
    jobs[FULL_JOB] = lambda out: timed(lambda: _process(run_path, out))
    jobs[WHIRL_JOB] = lambda out: timed(lambda: _process(run_path, out, only="whirl"))
    jobs[REGIME_JOB] = lambda out: timed(lambda: _process(run_path, out, only="regime"))
    jobs[AGAIN_JOB] = again
    if baseline_run_dir is not None:
        bl = Path(baseline_run_dir)
        jobs[WITH_BASELINE_JOB] = lambda out: timed(lambda: _process(bl, out))
    best = {job: math.inf for job in jobs}
    notes = {job: "" for job in jobs}
    for k in range(max(int(repeats), 1)):
        for i, (job, fn) in enumerate(jobs.items()):
            note, wall = fn(work / f"out_{i}_{k}")
            best[job] = min(best[job], wall)
            notes[job] = note
    base = best[BASELINE_JOB]
    return [ThroughputRow(job, best[job], best[job] / base, n / best[job], notes[job])
            for job in jobs]


def format_throughput(rows: Sequence[ThroughputRow], n_records: int, source: str, *,
                      repeats: int = REPEATS, title: str = "") -> str:
    """Table 1 as text, with the verdict on the 4x target and on ``--only whirl``."""
    by = {r.job: r for r in rows}
    lines = [f"Table 1{title}: end-to-end time of a {n_records}-record sweep ({source}), best of "
             f"{repeats}, force=True, fresh output per repeat",
             f"{'job':<42} {'wall s':>8} {'x base':>7} {'rec/s':>8}  note"]
    lines += [f"{r.job:<42} {r.wall_s:>8.3f} {r.ratio:>7.2f} {r.records_per_s:>8.1f}  {r.note}"
              for r in rows]
    full, whirl = by[FULL_JOB], by[WHIRL_JOB]
    met = "MET" if full.ratio <= TARGET_RATIO else "NOT met"
    lines += ["", f"Target full <= {TARGET_RATIO:g}x baseline: {met} ({full.ratio:.2f}x). "
              f"--only whirl costs {whirl.wall_s / full.wall_s:.0%} of the full run "
              f"({whirl.ratio:.2f}x baseline)."]
    return "\n".join(lines)


#: Environment of the single-threaded-BLAS child (Table 1b).
_ONE_THREAD_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _child_rows(sweep: str, work: str) -> None:
    """Entry point of the Table 1b child process: rows (a)-(e) as JSON on stdout."""
    import dataclasses
    import json

    warm = Path(work) / "warm"
    _process(warm, Path(work) / "warm_out_child")
    rows = throughput_rows(sweep, Path(work) / "t1b")
    print(json.dumps([dataclasses.asdict(r) for r in rows]))


def _single_thread_rows(sweep: Path, work: Path) -> list[ThroughputRow]:
    """Rows (a)-(e) measured in a child process whose BLAS runs on one thread."""
    import json
    import os
    import subprocess
    import sys

    code = ("from rubexp.bench.process import _child_rows; "
            f"_child_rows({str(sweep)!r}, {str(work)!r})")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, **_ONE_THREAD_ENV}, check=False)
    if proc.returncode != 0:
        raise RubexpError(f"child benchmark failed: {proc.stderr.strip()[-500:]}",
                          field="table 1b")
    return [ThroughputRow(**d) for d in json.loads(proc.stdout.strip().splitlines()[-1])]


def _sweep_source(work: Path) -> tuple[Path, str]:
    sample = _SAMPLES / "choi1994-case1"
    if (sample / "records").is_dir():
        return sample, "data_samples/choi1994-case1, first 40 records"
    from rubexp.rig import load_rig
    from rubexp.sim.sweeps import paper_triggers, simulate_run, speed_range

    rig = load_rig("choi1994-case1")
    speeds = speed_range(2.0, 2.0 + 0.5 * (N_SWEEP_RECORDS // 2 - 1), 0.5)
    out = simulate_run(rig, work / "sweep_source", speeds_hz=speeds, sweep="both",
                       sample_rate_hz=4800.0, seed=5, baseline_speeds_hz=(4.0, 6.0, 16.0, 18.0),
                       **paper_triggers(rig))
    return out, "simulated case-1 sweep, 2 s records at 4.8 kHz"


def _table1(work: Path) -> str:
    source, label = _sweep_source(work)
    sweep = make_sweep_run(source, work / "sweep", N_SWEEP_RECORDS)
    with_bl = (make_sweep_run(source, work / "sweep_bl", N_SWEEP_RECORDS, baseline=True)
               if (source / "baseline").is_dir() else None)
    warm = make_sweep_run(source, work / "warm", 2, baseline=with_bl is not None)
    _process(warm, work / "warm_out")  # imports, caches and compiled kernels out of the timing
    rows = throughput_rows(sweep, work / "t1", baseline_run_dir=with_bl)
    one = _single_thread_rows(sweep, work)
    return "\n\n".join([
        format_throughput(rows, N_SWEEP_RECORDS, label),
        format_throughput(one, N_SWEEP_RECORDS, label,
                          title="b (child process, BLAS on one thread: "
                                + " ".join(f"{k}=1" for k in _ONE_THREAD_ENV) + ")")])


# --- Table 2: time against error --------------------------------------------------------
def run() -> str:
    """Run both tables and return them as text (under two minutes on two cores)."""
    with tempfile.TemporaryDirectory(prefix="rubexp-bench-process-") as tmp:
        work = Path(tmp)
        t0 = time.perf_counter()
        t1 = _table1(work)
        t_mid = time.perf_counter()
        t2 = _table2(work)
        t_end = time.perf_counter()
    return (f"{t1}\n\n{t2}\nbenchmark wall time {t_end - t0:.0f} s (table 1: {t_mid - t0:.0f} s, "
            f"table 2: {t_end - t_mid:.0f} s)")


if __name__ == "__main__":  # pragma: no cover
    print(run())

"""Benchmark of processing (``rubexp bench process``): the main job against reading the data.

Table 1: the README's main job, ``process_run`` of the whole case-1 sample (74 records and
11 baseline records; a simulated sweep of the same shape when the sample is missing), against
the floor measured in the same run: ``read_run`` + every channel of every record and baseline
record in SI + one ``numpy.fft.fft`` per channel. Every row is timed in this process after a
warm-up (imports, the pool's server, compiled kernels, the font cache), best of 3, the jobs
taking turns within each repeat, ``force=True`` and a fresh output per repeat: (a) the
floor; (b) ``jobs=1``; (c) ``jobs=N`` (the CPUs available); (d) (c) with the report drawn;
(e) ``--only whirl``; (f) the run again without ``force`` (up to date). Targets: (c) within
5x the floor, (b) / (c) at least 1.7 on two cores, shown beside the machine's own parallel
ceiling measured after the rows (:mod:`rubexp.bench._ceiling`).

Table 1b: the main job as whole commands (:mod:`rubexp.bench._commands`), each in alternating
pairs with the floor as a command, median of 4 pairs: ``rubexp process RUN --force`` with
its default report (target 8x), ``--no-report`` (5x), a rerun with nothing to do (1.5x), and
``--jobs 1`` over ``--jobs N`` (at least 1.7): what a user waits for, imports, the start of
the pool and the end of every process it started included. ``python -m rubexp.bench.process
commands`` runs this table alone.

Table 1c: where the time of (b) goes (:mod:`rubexp.bench._profile`): each product's self time
and each step around them.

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
import sys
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
           "tail_run", "run", "TARGET_RATIO", "TARGET_SPEEDUP", "commands"]

_SAMPLES = Path(__file__).resolve().parents[2] / "data_samples"
#: The issue's targets: the main job within this factor of the read + FFT floor, and the
#: speed-up of N jobs over one on two cores.
TARGET_RATIO = 5.0
TARGET_SPEEDUP = 1.7
#: Best of this many repeats per Table 1 row.
REPEATS = 3

BASELINE_JOB = "(a) floor: read_run + si + 1 FFT/channel"
SERIAL_JOB = "(b) process_run jobs=1"
FULL_JOB = "(c) process_run jobs=N"
REPORT_JOB = "(d) (c) + the report drawn"
WHIRL_JOB = "(e) (c) --only whirl"
AGAIN_JOB = "(f) (c) again, no force (up to date)"


# --- Table 1: end-to-end cost -----------------------------------------------------------
@dataclass(frozen=True)
class ThroughputRow:
    """One Table 1 row: ``job``, its best wall time ``wall_s`` (s), ``ratio`` to the
    floor's, ``records_per_s`` of the run, and the last repeat's status ``note``."""

    job: str
    wall_s: float
    ratio: float
    records_per_s: float
    note: str = ""


def make_sweep_run(source_run: str | Path, dst: str | Path, n_records: int | None = None, *,
                   baseline: bool = False) -> Path:
    """A run directory with ``rig.toml`` and the first ``n_records`` records of
    ``source_run`` (all when None).

    Records are hard-linked where possible (copied otherwise); ``baseline/`` comes along when
    ``baseline`` is True. ``dst`` must not exist.
    """
    src, out = Path(source_run), Path(dst)
    files = sorted(p for p in (src / "records").iterdir()
                   if p.is_file() and not p.name.startswith("."))
    n = len(files) if n_records is None else n_records
    if len(files) < n:
        raise SettingsError(f"only {len(files)} records", source=src / "records",
                            field="n_records", expected=f"at least {n}")
    (out / "records").mkdir(parents=True)
    shutil.copy2(src / "rig.toml", out / "rig.toml")
    pairs = [(p, out / "records" / p.name) for p in files[:n]]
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
    for rec in (*run.records, *run.baseline):
        for name in rec.channels:
            np.fft.fft(rec.si(name))
    return f"{len(run.records)} + {len(run.baseline)} records"


def _process(run_dir: Path, out_dir: Path, *, only: str | None = None, force: bool = True,
             jobs: int | None = None, report: bool = False) -> str:
    from rubexp.pipeline.process import process_run

    res = process_run(run_dir, out_dir=out_dir, only=only, force=force, jobs=jobs,
                      report=report)
    if res.status == "failed" or res.failures:
        raise RubexpError(f"processing failed: {res.message} {res.failures}", source=run_dir)
    return res.status


def throughput_rows(run_dir: str | Path, work_dir: str | Path, *, repeats: int = REPEATS,
                    jobs: int | None = None, report: bool = True) -> list[ThroughputRow]:
    """Table 1: best-of-``repeats`` wall times of the floor and the pipeline's jobs.

    Parameters
    ----------
    run_dir : str or Path
        The run to process.
    work_dir : str or Path
        Scratch space for the output directories (a fresh one per job and repeat).
    repeats : int
        Repeats per job; the jobs take turns within each repeat, so that a slow spell of a
        shared machine does not fall on one job only.
    jobs : int, optional
        N of rows (c)-(f) (default: the CPUs available).
    report : bool
        Include row (d), the report drawn.

    Returns
    -------
    list of ThroughputRow
        Rows (a)-(f); ``ratio`` is 1 for (a).
    """
    from rubexp.pipeline.executors import default_jobs

    run_path, work = Path(run_dir), Path(work_dir)
    n_jobs = jobs or default_jobs()
    n = sum(1 for p in (run_path / "records").iterdir() if p.is_file())
    table: dict[str, Callable[[Path], tuple[str, float]]] = {}

    def timed(fn: Callable[[], str]) -> tuple[str, float]:
        t0 = time.perf_counter()
        note = fn()
        return note, time.perf_counter() - t0

    def again(out: Path) -> tuple[str, float]:
        _process(run_path, out, jobs=n_jobs)  # untimed: makes the output up to date
        return timed(lambda: _process(run_path, out, force=False, jobs=n_jobs))

    table[BASELINE_JOB] = lambda out: timed(lambda: _read_and_fft(run_path))
    table[SERIAL_JOB] = lambda out: timed(lambda: _process(run_path, out, jobs=1))
    table[FULL_JOB] = lambda out: timed(lambda: _process(run_path, out, jobs=n_jobs))
    if report:
        table[REPORT_JOB] = lambda out: timed(lambda: _process(run_path, out, jobs=n_jobs,
                                                               report=True))
    table[WHIRL_JOB] = lambda out: timed(lambda: _process(run_path, out, only="whirl",
                                                          jobs=n_jobs))
    table[AGAIN_JOB] = again
    best = {job: math.inf for job in table}
    notes = {job: "" for job in table}
    for k in range(max(int(repeats), 1)):
        for i, (job, fn) in enumerate(table.items()):
            note, wall = fn(work / f"out_{i}_{k}")
            best[job] = min(best[job], wall)
            notes[job] = note
    base = best[BASELINE_JOB]
    return [ThroughputRow(job, best[job], best[job] / base, n / best[job], notes[job])
            for job in table]


def format_throughput(rows: Sequence[ThroughputRow], n_records: int, source: str, *,
                      repeats: int = REPEATS, jobs: int | None = None, title: str = "",
                      ceiling: float | None = None) -> str:
    """Table 1 as text, with the verdicts on the 5x floor and the N-job speed-up;
    ``ceiling``: the machine's parallel ceiling measured in the same run
    (:func:`~rubexp.bench._ceiling.parallel_ceiling`)."""
    from rubexp.pipeline.executors import default_jobs

    by = {r.job: r for r in rows}
    n_jobs = jobs or default_jobs()
    lines = [f"Table 1{title}: the main job on {source} ({n_records} records), best of "
             f"{repeats}, force=True, fresh output per repeat, N = {n_jobs}",
             f"{'job':<42} {'wall s':>8} {'x floor':>8} {'rec/s':>8}  note"]
    lines += [f"{r.job:<42} {r.wall_s:>8.3f} {r.ratio:>8.2f} {r.records_per_s:>8.1f}  {r.note}"
              for r in rows]
    full, serial = by[FULL_JOB], by[SERIAL_JOB]
    met = "MET" if full.ratio <= TARGET_RATIO else "NOT met"
    speedup = serial.wall_s / full.wall_s
    lines += ["", f"Target (c) <= {TARGET_RATIO:g}x the floor: {met} ({full.ratio:.2f}x); "
              f"jobs=1 alone: {serial.ratio:.2f}x."]
    lines.append(f"Speed-up (b) / (c) with {n_jobs} jobs: {speedup:.2f}x"
                 + (f" (target >= {TARGET_SPEEDUP:g} on 2 cores: "
                    f"{'MET' if speedup >= TARGET_SPEEDUP else 'NOT met'})"
                    if n_jobs >= 2 else " (one CPU: no pool)"))
    if ceiling is not None and n_jobs >= 2:
        lines.append(f"Machine ceiling in this run: a perfectly parallel reference task "
                     f"(numpy FFTs, no I/O) {ceiling:.2f}x on {n_jobs} workers; (b) / (c) is "
                     f"{100 * speedup / ceiling:.0f} % of it.")
    if REPORT_JOB in by:
        rep = by[REPORT_JOB]
        lines.append(f"With the report drawn: {rep.ratio:.2f}x the floor "
                     f"({rep.wall_s - full.wall_s:.2f} s of drawing).")
    return "\n".join(lines)


def _sweep_source(work: Path) -> tuple[Path, str]:
    sample = _SAMPLES / "choi1994-case1"
    if (sample / "records").is_dir():
        return sample, "data_samples/choi1994-case1 with its baseline"
    from rubexp.rig import load_rig
    from rubexp.sim.sweeps import paper_triggers, simulate_run, speed_range

    rig = load_rig("choi1994-case1")
    out = simulate_run(rig, work / "sweep_source", speeds_hz=speed_range(2.0, 20.0, 0.5),
                       sweep="both", sample_rate_hz=4800.0, seed=5, **paper_triggers(rig))
    return out, "a simulated case-1 sweep (2-20 Hz up and down) with its baseline"


def _table1(work: Path) -> str:
    from rubexp.bench._ceiling import parallel_ceiling
    from rubexp.bench._profile import format_profile, profile_run
    from rubexp.pipeline.executors import default_jobs

    source, label = _sweep_source(work)
    sweep = make_sweep_run(source, work / "sweep", baseline=True)
    n = sum(1 for _ in (sweep / "records").iterdir())
    warm = make_sweep_run(source, work / "warm", 4, baseline=True)
    # imports, the pool's server, compiled kernels and the font cache out of the timing
    _process(warm, work / "warm_out", jobs=default_jobs(), report=True)
    rows = throughput_rows(sweep, work / "t1")
    ceiling = parallel_ceiling(default_jobs())
    t1b = _commands_table(sweep, work / "t1b", label)
    wall, prof = profile_run(sweep, work / "profiled")
    return "\n\n".join([format_throughput(rows, n, label, ceiling=ceiling), t1b,
                        format_profile(wall, prof, "Table 1c: where the time of (b) goes "
                                       "(self times; products of the graph by name)")])


def _commands_table(sweep: Path, work: Path, label: str) -> str:
    import os

    from rubexp.bench._commands import command_rows, format_command_rows, machine_line
    from rubexp.pipeline.executors import default_jobs

    load = os.getloadavg()
    rows = command_rows(sweep, work, jobs=default_jobs())
    return f"{format_command_rows(rows, label, default_jobs())}\n{machine_line(load)}"


def commands() -> str:
    """Table 1b alone (``python -m rubexp.bench.process commands``), on the case-1 sample
    with its baseline, the machine's parallel ceiling measured after it."""
    from rubexp.bench._ceiling import parallel_ceiling
    from rubexp.pipeline.executors import default_jobs

    with tempfile.TemporaryDirectory(prefix="rubexp-bench-commands-") as tmp:
        work = Path(tmp)
        source, label = _sweep_source(work)
        sweep = make_sweep_run(source, work / "sweep", baseline=True)
        table = _commands_table(sweep, work / "t1b", label)
    ceiling = parallel_ceiling(default_jobs())
    return f"{table}\nMachine ceiling after it: {ceiling:.2f}x on {default_jobs()} workers."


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
    print(commands() if sys.argv[1:] == ["commands"] else run())

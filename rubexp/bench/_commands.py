"""The main job as whole commands against the floor command, in alternating pairs.

What a user waits for is a command: Python starting, the imports, the pool's server, the
work, and every process it started gone (the command returns after its forkserver has
exited). Each row runs its command and the floor command (a fresh ``python -c`` that opens
the run with :func:`rubexp.io.read_run`, reads every channel of every record and baseline
record in SI and takes one ``numpy.fft.fft`` of each) one after the other, ``pairs`` times,
the order swapped from one pair to the next and the rows taking turns within each round, so
that a busy spell of a shared machine falls on both commands of a pair. A row's ratio is the
median of its pairs' ratios; the spread (min-max) and every pair's ratio are shown with it.

Rows: the main job forced with its default report (PNG figures and ``summary.html``), the
same with ``--no-report``, a rerun with nothing to do (the report included), and ``--jobs
1`` against ``--jobs N`` (both ``--no-report``), whose ratio is the speed-up.
"""

from __future__ import annotations

import importlib.util
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from rubexp._validate import RubexpError

__all__ = ["CommandRow", "command_rows", "format_command_rows", "FLOOR_CODE", "TARGETS",
           "PAIRS", "bytecode_share", "machine_line"]

#: The floor command's program (``python -c FLOOR_CODE RUN_DIR``).
FLOOR_CODE = """\
import sys
import numpy as np
from rubexp.io import read_run
run = read_run(sys.argv[1])
for rec in (*run.records, *run.baseline):
    for name in rec.channels:
        np.fft.fft(rec.si(name))
"""
#: Pairs per row (the issue: a median of at least 4).
PAIRS = 4

REPORT_ROW = "process --force (default report: PNG + summary.html)"
NO_REPORT_ROW = "process --force --no-report"
RERUN_ROW = "process, nothing to do (report included)"
JOBS_ROW = "process --force --no-report: --jobs 1 over --jobs N"
#: Each row's target: (at most the floor's ratio, or for the jobs row at least the speed-up).
TARGETS: dict[str, tuple[str, float]] = {
    REPORT_ROW: ("<=", 8.0), NO_REPORT_ROW: ("<=", 5.0), RERUN_ROW: ("<=", 1.5),
    JOBS_ROW: (">=", 1.7),
}


@dataclass(frozen=True)
class CommandRow:
    """One row: the command's wall times (s) and those of the command it was paired with
    (the floor; for the jobs row ``--jobs N``), pair by pair."""

    job: str
    walls_s: tuple[float, ...]
    paired_s: tuple[float, ...]

    @property
    def ratios(self) -> tuple[float, ...]:
        """Each pair's ratio, command over its partner."""
        return tuple(w / f for w, f in zip(self.walls_s, self.paired_s, strict=True))

    @property
    def ratio(self) -> float:
        """The median of the pairs' ratios."""
        return float(statistics.median(self.ratios))


def _timed(argv: Sequence[str]) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run(list(argv), capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RubexpError(f"{' '.join(argv[3:])} failed: {proc.stderr.strip()[-500:]}",
                          field="command rows")
    return wall


def _rubexp(*args: str) -> list[str]:
    return [sys.executable, "-c", "from rubexp.cli import main; main()", *args]


def command_rows(run_dir: str | Path, work: str | Path, *, jobs: int, pairs: int = PAIRS,
                 rows: Sequence[str] = tuple(TARGETS), first_pair: int = 0
                 ) -> list[CommandRow]:
    """Time ``rows`` (of :data:`TARGETS`) as commands on ``run_dir``, ``pairs`` alternating
    pairs each, outputs under ``work``; ``jobs``: N; ``first_pair``: the number of the first
    pair (an odd one starts with the partner), for pairs timed in rounds apart."""
    run, out = str(run_dir), Path(work)
    floor = [sys.executable, "-c", FLOOR_CODE, run]
    n = str(jobs)
    commands = {
        REPORT_ROW: (_rubexp("process", run, "--out", str(out / "report"), "--force", "-q",
                             "--jobs", n), floor),
        NO_REPORT_ROW: (_rubexp("process", run, "--out", str(out / "no_report"), "--force",
                                "--no-report", "-q", "--jobs", n), floor),
        RERUN_ROW: (_rubexp("process", run, "--out", str(out / "rerun"), "-q", "--jobs", n),
                    floor),
        JOBS_ROW: (_rubexp("process", run, "--out", str(out / "jobs1"), "--force",
                           "--no-report", "-q", "--jobs", "1"),
                   _rubexp("process", run, "--out", str(out / "jobsN"), "--force",
                           "--no-report", "-q", "--jobs", n)),
    }
    if RERUN_ROW in rows:
        _timed(commands[RERUN_ROW][0])  # untimed: makes that output (and its report) current
    walls: dict[str, list[float]] = {r: [] for r in rows}
    partners: dict[str, list[float]] = {r: [] for r in rows}
    for k in range(first_pair, first_pair + max(int(pairs), 1)):
        for r in rows:
            cmd, partner = commands[r]
            if k % 2 == 0:
                w = _timed(cmd)
                p = _timed(partner)
            else:
                p = _timed(partner)
                w = _timed(cmd)
            walls[r].append(w)
            partners[r].append(p)
    return [CommandRow(r, tuple(walls[r]), tuple(partners[r])) for r in rows]


def bytecode_share(root: str | Path | None = None) -> float:
    """The share of rubexp's modules (those under ``root``: default the package's folder)
    whose compiled bytecode (``__pycache__/*.pyc``) is
    current: 1 for an installed package (pip compiles it), 0 for a source tree run with
    ``PYTHONDONTWRITEBYTECODE`` set, where every process compiles each module it imports
    again (a quarter of a second of the parent's start and as much of the pool's server's
    here, which the figures then include)."""
    import rubexp

    folder = Path(rubexp.__file__).parent if root is None else Path(root)
    sources = sorted(folder.rglob("*.py"))
    fresh = 0
    for src in sources:
        pyc = Path(importlib.util.cache_from_source(str(src)))
        try:
            head = pyc.read_bytes()[:16]
            st = src.stat()
        except OSError:
            continue
        if head[:4] != importlib.util.MAGIC_NUMBER:
            continue
        flags = int.from_bytes(head[4:8], "little")
        if flags & 1:  # hash-based (PEP 552): current when the source's hash is its own
            fresh += head[8:16] == importlib.util.source_hash(src.read_bytes())
        else:  # the source's time and size, as the import system checks them
            fresh += (int.from_bytes(head[8:12], "little") == int(st.st_mtime) & 0xFFFFFFFF
                      and int.from_bytes(head[12:16], "little") == st.st_size & 0xFFFFFFFF)
    return fresh / len(sources) if sources else 0.0


def machine_line(load_before: tuple[float, float, float]) -> str:
    """How the table was measured: the load averages before and after, and rubexp's bytecode
    (:func:`bytecode_share`)."""
    after = os.getloadavg()
    return (f"Load average (1/5/15 min) before {'/'.join(f'{x:.2f}' for x in load_before)}, "
            f"after {'/'.join(f'{x:.2f}' for x in after)}; rubexp modules with current "
            f"bytecode: {100 * bytecode_share():.0f} %.")


def format_command_rows(rows: Sequence[CommandRow], source: str, jobs: int) -> str:
    """The command rows as a table, with each row's target and verdict."""
    lines = [f"Table 1b: the main job as commands on {source}, N = {jobs}; each row "
             f"{len(rows[0].walls_s) if rows else 0} alternating pairs with the floor "
             "command (read_run + SI + 1 FFT per channel, a fresh process); ratio = median "
             "of the pairs",
             f"{'command':<52} {'wall s':>7} {'floor s':>7} {'ratio':>6} {'min-max':>11}"
             "  target   pairs"]
    for r in rows:
        op, bar = TARGETS.get(r.job, ("", float("nan")))
        ratio = r.ratio
        met = (ratio <= bar) if op == "<=" else (ratio >= bar)
        lo, hi = min(r.ratios), max(r.ratios)
        partner = "jobs N" if r.job == JOBS_ROW else "floor"
        lines.append(
            f"{r.job:<52} {statistics.median(r.walls_s):>7.3f} "
            f"{statistics.median(r.paired_s):>7.3f} {ratio:>6.2f} {lo:>5.2f}-{hi:<5.2f}"
            f"  {op}{bar:g} {'MET' if met else 'NOT met'}  "
            + " ".join(f"{x:.2f}" for x in r.ratios)
            + (f"  (partner: {partner})" if partner != "floor" else ""))
    return "\n".join(lines)

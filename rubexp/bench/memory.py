"""Benchmark of memory (``rubexp bench memory``): peak memory against record length.

One steady backward-rolling record of each length (10 s, 60 s, 600 s and 1 h at 4.8 kHz: the
sample's rate; :mod:`rubexp.bench._long_record` writes them block by block) is processed in a
child process of its own (``process_run``, ``jobs=1``, ``force``, no report), which reports
its peak resident memory (``ru_maxrss``, the high-water mark of the whole process: Python,
numpy, scipy, h5py and pandas included), its wall time and what it found. Records longer than
``segment_s`` (60 s) are analysed in segments read as slices of the file, so the peak follows
the segment; what still grows with the record is its rows and stored arrays (a window's
spectra and orbits, in single precision, about 1.6 MB a minute of record). Target: the
600 s record's peak within 1.5x the 60 s one's.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rubexp._validate import RubexpError

__all__ = ["MemoryRow", "measure", "memory_rows", "format_memory", "run", "LENGTHS_S",
           "TARGET_RATIO"]

#: Record lengths of the table (s).
LENGTHS_S: tuple[float, ...] = (10.0, 60.0, 600.0, 3600.0)
#: The issue's target: peak(600 s) / peak(60 s).
TARGET_RATIO = 1.5

_CHILD = r"""
import json, resource, sys, time
from rubexp.pipeline.process import process_run
t0 = time.perf_counter()
res = process_run(sys.argv[1], force=True, jobs=1)
wall = time.perf_counter() - t0
t = res.table
print(json.dumps({"rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "wall_s": wall, "status": res.status, "failures": len(res.failures),
                  "windows": len(t), "regimes": sorted(set(t["regime"])) if len(t) else [],
                  "whirl_hz": float(t["whirl_hz"].median()) if len(t) else None,
                  "speed_hz": float(t["speed_hz"].median()) if len(t) else None}))
"""


@dataclass(frozen=True)
class MemoryRow:
    """One row: record length (s), peak memory (MB), wall time (s), windows and findings."""

    length_s: float
    peak_mb: float
    wall_s: float
    windows: int
    regimes: tuple[str, ...]
    whirl_hz: float
    speed_hz: float
    write_s: float


def measure(run_dir: Path) -> dict[str, Any]:
    """Process ``run_dir`` in a child process; its peak memory, wall time and findings."""
    proc = subprocess.run([sys.executable, "-c", _CHILD, str(run_dir)], capture_output=True,
                          text=True, check=False)
    if proc.returncode != 0:
        raise RubexpError(f"child failed: {proc.stderr.strip()[-800:]}", source=run_dir)
    out: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    if out["status"] != "processed" or out["failures"]:
        raise RubexpError(f"processing failed: {out}", source=run_dir)
    return out


def memory_rows(work: Path, lengths_s: Sequence[float] = LENGTHS_S, *,
                speed_hz: float = 16.0) -> list[MemoryRow]:
    """Write and measure one record of each length (each deleted once measured)."""
    import shutil

    from rubexp.bench._long_record import write_long_run
    from rubexp.rig import load_rig

    rig = load_rig("choi1994-case1")
    rows = []
    for length in lengths_s:
        run = work / f"long_{int(length)}s"
        t0 = time.perf_counter()
        write_long_run(rig, run, length, speed_hz=speed_hz)
        write_s = time.perf_counter() - t0
        m = measure(run)
        rows.append(MemoryRow(length, float(m["rss_mb"]), float(m["wall_s"]),
                              int(m["windows"]), tuple(m["regimes"]), float(m["whirl_hz"]),
                              float(m["speed_hz"]), write_s))
        shutil.rmtree(run, ignore_errors=True)
    return rows


def format_memory(rows: Sequence[MemoryRow], speed_hz: float = 16.0) -> str:
    """The table, with the verdict on the 600 s / 60 s target."""
    lines = [f"Peak memory against record length: one steady backward-rolling record at "
             f"{speed_hz:g} Hz, 4.8 kHz, processed alone in a child process (jobs=1, force, "
             "no report)",
             f"{'length':>8} {'peak MB':>8} {'wall s':>7} {'s/min':>6} {'windows':>8}  found"]
    for r in rows:
        found = f"{', '.join(r.regimes)}, whirl {r.whirl_hz:.2f} Hz at {r.speed_hz:.3f} Hz"
        lines.append(f"{r.length_s:>7g}s {r.peak_mb:>8.0f} {r.wall_s:>7.2f} "
                     f"{60 * r.wall_s / r.length_s:>6.2f} {r.windows:>8}  {found}")
    by = {r.length_s: r for r in rows}
    if 60.0 in by and 600.0 in by:
        ratio = by[600.0].peak_mb / by[60.0].peak_mb
        lines += ["", f"Target peak(600 s) <= {TARGET_RATIO:g} x peak(60 s): "
                  f"{'MET' if ratio <= TARGET_RATIO else 'NOT met'} ({ratio:.2f}x)"]
    return "\n".join(lines)


def run(lengths_s: Sequence[float] = LENGTHS_S) -> str:
    """Run the table (about 2 minutes, most of it the hour-long record)."""
    with tempfile.TemporaryDirectory(prefix="rubexp-bench-memory-") as tmp:
        t0 = time.perf_counter()
        rows = memory_rows(Path(tmp), lengths_s)
        return format_memory(rows) + f"\nbenchmark wall time {time.perf_counter() - t0:.0f} s"


if __name__ == "__main__":  # pragma: no cover
    print(run())

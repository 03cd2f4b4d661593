"""The size of a simulated run, judged before anything is simulated or allocated.

:func:`~rubexp.sim.sweeps.simulate_run` calls :func:`check_run_budget` first: from the number
of records, their lengths and rates it estimates

- the peak memory of one record: the integrator's output and the arrays of the sensor chain at
  the integrator's rate (:data:`BYTES_PER_MOTION_SAMPLE`), plus those at the record rate
  (:data:`BYTES_PER_RECORD_SAMPLE`), plus the run's plan (:data:`BYTES_PER_PLANNED_RECORD`);
- the output: every record's stored samples, uncompressed (:func:`disk_bytes_per_sample`;
  compression only makes it smaller), plus a fixed overhead per file;

and refuses with a :class:`~rubexp._validate.SettingsError` when the memory exceeds what the
machine has available (:func:`available_memory_bytes`) or the output exceeds the free space
(or the free inodes) where the run is written. The error's ``field`` is the argument to change
(``duration_s``, ``min_revolutions``, ``sample_rate_hz``, ``output_rate_hz`` or ``speeds_hz``):
the first of them whose default would make the run fit, so a command line can name its option.

The estimate is O(1) in the number of speeds for a :class:`~rubexp.sim.plan.SpeedGrid` above
:data:`EXACT_RECORD_LIMIT` records (it then uses a lower bound: every record at least
``duration_s`` long), so ``--speeds 2:200000:0.001`` is refused without building 10^8 speeds.
"""

from __future__ import annotations

import math
import os
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from rubexp._validate import SettingsError
from rubexp.sim.plan import FILTER_WARMUP_S, SpeedGrid, speed_bounds_hz

__all__ = ["DEFAULT_DURATION_S", "DEFAULT_SAMPLE_RATE_HZ", "DEFAULT_OUTPUT_RATE_HZ",
           "BYTES_PER_MOTION_SAMPLE", "BYTES_PER_RECORD_SAMPLE", "BYTES_PER_PLANNED_RECORD",
           "EXACT_RECORD_LIMIT", "RunSize", "RunEstimate", "estimate_run",
           "disk_bytes_per_sample", "available_memory_bytes", "free_disk", "check_run_budget",
           "format_bytes"]

#: simulate_run's defaults (a field is blamed only when its default would make the run fit).
DEFAULT_DURATION_S = 2.0
DEFAULT_SAMPLE_RATE_HZ = 5000.0
DEFAULT_OUTPUT_RATE_HZ = 10000.0
#: Peak memory per integrator output sample of one record. Measured 331 B (peak RSS of a
#: 60 s record at 10 kHz, any layout and truth detail): the state twice (the kernel's output of
#: a segment and the run's array, 64 B each), the contact outputs (48 B), the Motion (170 B) and
#: the temporaries of labels and sensor chain; 400 B leaves 20 % for other numpy builds.
BYTES_PER_MOTION_SAMPLE = 400
#: ... per record sample: stored channels and truth, and the chain's float64 arrays at the
#: record rate (resampled volts, gear pulses), a bound.
BYTES_PER_RECORD_SAMPLE = 160
#: The plan of one record in memory (its StepPlan, seed stream and names; measured ~650 B).
BYTES_PER_PLANNED_RECORD = 1024
#: Fixed size of a record file beside its samples (attributes, settings JSON, HDF5 headers).
BYTES_PER_FILE = 64 * 1024
#: Above this many records of a SpeedGrid the estimate is a lower bound (O(1) in the grid).
EXACT_RECORD_LIMIT = 1_000_000
#: Bytes of text per value in CSV: an int16 with its comma, a float (time, float32 truth).
_CSV_INT_CHARS = 7
_CSV_FLOAT_CHARS = 20
#: Truth arrays per sample: (bytes stored binary, number of float columns, other columns).
_TRUTH = {"compact": (18, 4, 2), "full": (38, 9, 2)}


@dataclass(frozen=True)
class RunSize:
    """What a run's size depends on (the arguments of ``simulate_run`` that can be blamed)."""

    speeds_hz: Sequence[float]
    n_directions: int
    ramp: bool
    baseline_speeds_hz: Sequence[float]
    duration_s: float
    min_revolutions: float
    sample_rate_hz: float
    output_rate_hz: float
    format: str
    truth_detail: str


@dataclass(frozen=True)
class RunEstimate:
    """Estimated size of a run.

    Attributes
    ----------
    n_records, n_files : int
        Records (stator and baseline) and the files they take.
    longest_record_s : float
        The longest recorded length.
    record_memory_bytes : float
        Peak memory of simulating and measuring the longest record.
    plan_memory_bytes : float
        Memory of the run's plan.
    output_bytes : float
        The run directory, uncompressed.
    exact : bool
        False when the estimate is a lower bound (a huge speed grid).
    """

    n_records: int
    n_files: int
    longest_record_s: float
    record_memory_bytes: float
    plan_memory_bytes: float
    output_bytes: float
    exact: bool

    @property
    def memory_bytes(self) -> float:
        """Peak memory of the run: its plan and the largest record."""
        return self.record_memory_bytes + self.plan_memory_bytes


def disk_bytes_per_sample(format: str, n_channels: int, truth_detail: str) -> float:
    """Stored bytes per sample of a record, uncompressed: int16 channels and the truth."""
    binary, n_float, n_other = _TRUTH[truth_detail]
    if format == "csv":  # time column + channels, then the truth sidecar
        return (_CSV_FLOAT_CHARS + _CSV_INT_CHARS * n_channels
                + _CSV_FLOAT_CHARS * n_float + 6 * n_other)
    return 2 * n_channels + binary


def _durations(speeds: np.ndarray, duration_s: float, min_revolutions: float) -> np.ndarray:
    if min_revolutions <= 0:
        return np.full(speeds.shape, duration_s)
    return np.maximum(duration_s, np.ceil(min_revolutions / speeds * 10) / 10)


def estimate_run(size: RunSize) -> RunEstimate:
    """Estimate records, memory and output of a run (see the module notes)."""
    n_speeds = len(size.speeds_hz)
    lo, _ = speed_bounds_hz(size.speeds_hz) if n_speeds else (math.inf, math.inf)
    if size.ramp:
        stator_durs = np.full(size.n_directions, size.duration_s)
        exact = True
    elif n_speeds * size.n_directions > EXACT_RECORD_LIMIT and isinstance(size.speeds_hz,
                                                                         SpeedGrid):
        # a lower bound: the lowest speed's record once, every other at least duration_s
        first = _durations(np.array([lo]), size.duration_s, size.min_revolutions)
        stator_durs = first
        exact = False
    else:
        speeds = np.asarray(size.speeds_hz, dtype=float)
        stator_durs = np.tile(_durations(speeds, size.duration_s, size.min_revolutions),
                              size.n_directions)
        exact = True
    n_stator = size.n_directions * (1 if size.ramp else n_speeds)
    bl = np.asarray(size.baseline_speeds_hz, dtype=float)
    bl_durs = _durations(bl, size.duration_s, size.min_revolutions) if bl.size else bl
    longest = float(max(np.max(stator_durs, initial=0.0), np.max(bl_durs, initial=0.0)))
    n_motion = (FILTER_WARMUP_S + longest) * size.output_rate_hz
    record_mem = (BYTES_PER_MOTION_SAMPLE * n_motion
                  + BYTES_PER_RECORD_SAMPLE * longest * size.sample_rate_hz)
    n_records = n_stator + bl.size
    per_s_stator = size.sample_rate_hz * disk_bytes_per_sample(size.format, 5,
                                                               size.truth_detail)
    per_s_bl = size.sample_rate_hz * disk_bytes_per_sample(size.format, 3, size.truth_detail)
    stator_s = float(np.sum(stator_durs)) + (n_stator - stator_durs.size) * size.duration_s
    files_per_record = 3 if size.format == "csv" else 1
    n_files = files_per_record * n_records
    output = (stator_s * per_s_stator + float(np.sum(bl_durs)) * per_s_bl
              + BYTES_PER_FILE * n_files)
    return RunEstimate(n_records=int(n_records), n_files=int(n_files), longest_record_s=longest,
                       record_memory_bytes=record_mem,
                       plan_memory_bytes=BYTES_PER_PLANNED_RECORD * n_records,
                       output_bytes=output, exact=exact)


def available_memory_bytes() -> float | None:
    """Memory this process can still take: Linux's ``MemAvailable`` (free plus reclaimable
    cache), else ``os.sysconf`` free pages; the cgroup (v2) limit when lower; None if unknown."""
    avail: float | None = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = float(line.split()[1]) * 1024
                break
    except (OSError, ValueError, IndexError):
        avail = None
    if avail is None:
        try:
            avail = float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            avail = None
    try:
        cg = Path("/sys/fs/cgroup")
        limit = (cg / "memory.max").read_text().strip()
        if limit != "max":
            room = float(limit) - float((cg / "memory.current").read_text().strip())
            avail = room if avail is None else min(avail, room)
    except (OSError, ValueError):
        pass
    return avail


def free_disk(path: Path) -> tuple[Path, float, float | None]:
    """``(existing folder, free bytes, free inodes or None)`` where ``path`` would be written."""
    p = Path(path).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    if not p.is_dir():
        p = p.parent
    free = float(shutil.disk_usage(p).free)
    inodes: float | None = None
    try:
        st = os.statvfs(p)
        inodes = float(st.f_favail) if st.f_files > 0 else None
    except (OSError, AttributeError):
        inodes = None
    return p, free, inodes


def format_bytes(n: float) -> str:
    """``n`` bytes as a short text (``3.4 GB``)."""
    for unit, f in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= f:
            return f"{n / f:.3g} {unit}"
    return f"{n:.0f} B"


def _blame(size: RunSize, fits: Callable[[RunSize], bool]) -> str:
    """The first argument whose default alone would make the run fit (``fits(size)``)."""
    if size.duration_s > DEFAULT_DURATION_S and fits(replace(size, duration_s=DEFAULT_DURATION_S)):
        return "duration_s"
    if size.min_revolutions > 0 and fits(replace(size, min_revolutions=0.0)):
        return "min_revolutions"
    default_out = max(DEFAULT_OUTPUT_RATE_HZ, size.sample_rate_hz)
    if size.output_rate_hz > default_out and fits(replace(size, output_rate_hz=default_out)):
        return "output_rate_hz"
    if size.sample_rate_hz > DEFAULT_SAMPLE_RATE_HZ and fits(replace(
            size, sample_rate_hz=DEFAULT_SAMPLE_RATE_HZ,
            output_rate_hz=min(size.output_rate_hz,
                               max(DEFAULT_OUTPUT_RATE_HZ, DEFAULT_SAMPLE_RATE_HZ)))):
        return "sample_rate_hz"
    return "duration_s" if len(size.speeds_hz) <= 1 else "speeds_hz"


def check_run_budget(size: RunSize, out_dir: Path, *, memory_bytes: float | None = None,
                     disk: tuple[Path, float, float | None] | None = None) -> RunEstimate:
    """Refuse a run too large for this machine's memory or for the disk at ``out_dir``.

    Parameters
    ----------
    size : RunSize
    out_dir : Path
        Where the run will be written (the free space of its nearest existing folder counts).
    memory_bytes, disk : optional
        Available memory and ``(folder, free bytes, free inodes)``; measured when None.

    Returns
    -------
    RunEstimate
        The estimate of a run that fits.

    Raises
    ------
    SettingsError
        With ``field`` the argument to change (see the module notes).
    """
    mem = available_memory_bytes() if memory_bytes is None else memory_bytes
    folder, free, inodes = free_disk(out_dir) if disk is None else disk
    est = estimate_run(size)
    bound = "at least " if not est.exact else ""

    def mem_fits(s: RunSize) -> bool:
        return mem is None or estimate_run(s).memory_bytes <= mem

    def disk_fits(s: RunSize) -> bool:
        e = estimate_run(s)
        return e.output_bytes <= free and (inodes is None or e.n_files <= inodes)

    if mem is not None and not mem_fits(size):
        field = ("speeds_hz" if est.plan_memory_bytes > est.record_memory_bytes
                 else _blame(size, mem_fits))
        raise SettingsError(
            f"the run needs {bound}{format_bytes(est.memory_bytes)} of memory "
            f"({est.n_records} records, the longest {est.longest_record_s:.4g} s "
            f"integrated at {size.output_rate_hz:.6g} Hz: "
            f"{format_bytes(est.record_memory_bytes)}), {format_bytes(mem)} available",
            field=field, expected="a run whose largest record fits in memory: shorter or "
                                  "fewer records")
    if not disk_fits(size):
        field = _blame(size, disk_fits)
        room = (f"{format_bytes(free)} free" if inodes is None or est.n_files <= inodes
                else f"{inodes:.0f} free inodes for {est.n_files} files")
        raise SettingsError(
            f"the run would write {bound}{format_bytes(est.output_bytes)} "
            f"({est.n_records} records at {size.sample_rate_hz:.6g} Hz, the longest "
            f"{est.longest_record_s:.4g} s), {room} at {folder}", field=field,
            expected="fewer, shorter or slower-sampled records, or another OUT_DIR")
    return est

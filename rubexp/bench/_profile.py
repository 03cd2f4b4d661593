"""Where the time of ``process_run`` goes: self time of each product and of each step around them.

:func:`profile_run` processes a run once (``force``, ``jobs=1``, so that everything happens in
this process) with timers wrapped around the products of the graph and the steps of the
pipeline (opening the run, fingerprints, reading the channels, SI and low-pass, the window
loop, the results set, the cache, the run-level steps). A timer's self time leaves out the
timers it encloses, so the rows add up to the wall time (the rest is "other"). The wrappers
are put back afterwards. Timers cost about a microsecond a call: a few milliseconds a run.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import time
from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["ProfileRow", "profile_run", "format_profile", "STEPS"]

#: (label, module, attribute path) of the steps timed besides the products.
STEPS: tuple[tuple[str, str, str], ...] = (
    ("open the run (metadata of every record)", "rubexp.io", "read_run"),
    ("fingerprints (hash every input file)", "rubexp.pipeline.process", "fingerprint_run"),
    ("read channels from HDF5", "rubexp.io.hdf5", "HDF5Backend.read_channel"),
    ("read channels from HDF5", "rubexp.io.hdf5", "HDF5Backend.read_slice"),
    ("SI, quality flags, matching low-pass", "rubexp.io.ingest", "PreparedBackend.read_channel"),
    ("window loop (rows, flags)", "rubexp.pipeline.record_work", "_window_rows"),
    ("per-record cache (read, write)", "rubexp.pipeline.assemble", "load_cached"),
    ("per-record cache (read, write)", "rubexp.pipeline.assemble", "RunAssembler._save_cache"),
    ("results.h5 (windows)", "rubexp.results", "ResultsWriter.add_windows"),
    ("results set (table, csv, json, swap)", "rubexp.results", "ResultsWriter.commit"),
    ("run's regime pass", "rubexp.pipeline.regime_pass", "reassess_regimes"),
    ("measured transitions", "rubexp.pipeline.assemble", "_transitions"),
)


@dataclass(frozen=True)
class ProfileRow:
    """One row: what, its self time (s), its share of the wall time, and calls."""

    what: str
    self_s: float
    share: float
    calls: int


class _Timer:
    def __init__(self) -> None:
        self.self_s: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._stack: list[float] = []

    def wrap(self, label: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            self._stack.append(0.0)
            try:
                return fn(*args, **kwargs)
            finally:
                dt = time.perf_counter() - t0
                inner = self._stack.pop()
                self.self_s[label] += dt - inner
                self.calls[label] += 1
                if self._stack:
                    self._stack[-1] += dt
        return timed


@contextlib.contextmanager
def _timers(timer: _Timer, steps: Sequence[tuple[str, str, str]]) -> Iterator[None]:
    from rubexp.pipeline import graph

    saved_products = dict(graph.PRODUCTS)
    undo: list[tuple[Any, str, Any]] = []
    try:
        for name, p in saved_products.items():
            graph.PRODUCTS[name] = dataclasses.replace(
                p, compute=timer.wrap(f"product {name}", p.compute))
        for label, module, attr in steps:
            owner: Any = importlib.import_module(module)
            *path, last = attr.split(".")
            for part in path:
                owner = getattr(owner, part)
            fn = getattr(owner, last, None)
            if fn is None:
                continue
            undo.append((owner, last, fn))
            setattr(owner, last, timer.wrap(label, fn))
        yield
    finally:
        for owner, last, fn in reversed(undo):
            setattr(owner, last, fn)
        graph.PRODUCTS.clear()
        graph.PRODUCTS.update(saved_products)


def profile_run(run_dir: str | Path, out_dir: str | Path,
                steps: Sequence[tuple[str, str, str]] = STEPS) -> tuple[float, list[ProfileRow]]:
    """Process ``run_dir`` once into ``out_dir`` (forced, in this process) under the timers;
    returns the wall time and the rows, largest first, with "other" last."""
    from rubexp.pipeline.process import process_run

    timer = _Timer()
    with _timers(timer, steps):
        t0 = time.perf_counter()
        res = process_run(run_dir, out_dir=out_dir, force=True, jobs=1)
        wall = time.perf_counter() - t0
    if res.status != "processed":
        raise RuntimeError(f"profiled run failed: {res.message}")
    rows = [ProfileRow(k, v, v / wall, timer.calls[k]) for k, v in timer.self_s.items()]
    rows.sort(key=lambda r: -r.self_s)
    rest = wall - sum(r.self_s for r in rows)
    return wall, rows + [ProfileRow("other (plan, assembly, Python around)", rest,
                                    rest / wall, 1)]


def format_profile(wall: float, rows: Sequence[ProfileRow], title: str, top: int = 18) -> str:
    """The profile as a table: the ``top`` rows, the rest summed into one."""
    shown = [r for r in rows if not r.what.startswith("other")][:top]
    rest = [r for r in rows if r not in shown]
    lines = [title, f"{'where the time goes':<44} {'self s':>7} {'share':>6} {'calls':>6}"]
    lines += [f"{r.what:<44} {r.self_s:>7.3f} {r.share:>6.1%} {r.calls:>6}" for r in shown]
    if rest:
        s = sum(r.self_s for r in rest)
        lines.append(f"{'everything else':<44} {s:>7.3f} {s / wall:>6.1%} {'':>6}")
    lines.append(f"{'wall (one process, jobs=1)':<44} {wall:>7.3f} {1:>6.0%}")
    return "\n".join(lines)

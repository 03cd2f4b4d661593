"""The machine's own parallel ceiling, measured in the same run as a speed-up.

A speed-up target (1.7x on 2 workers) means something only against what the machine gives
at that moment: on a shared machine two busy vCPUs are often not two cores' worth (a
perfectly parallel numpy loop measured here gave 1.62x and 1.88x a minute apart).
:func:`parallel_ceiling` times a CPU-bound reference task that shares nothing (FFTs of a
fixed array, no I/O, no BLAS threads, nothing sent back but a float) serially in this
process and on the local pool the pipeline uses, and returns the ratio: the speed-up a
perfectly parallel job would have had. The tables print it beside their own.
"""

from __future__ import annotations

import time

import numpy as np

__all__ = ["reference_task", "parallel_ceiling"]

#: FFTs per reference task: about 0.2 s of one core here.
_FFTS = 4000
#: Points per FFT: its arrays (64 kB) stay below glibc's mmap threshold (128 kB), so that
#: the task costs the same in a fresh worker as in a warm process. With 65 536 points every
#: FFT's 1 MB result was mapped afresh in the workers (1000 page faults each, twice the
#: arithmetic) while the warm benchmark process reused its heap: the "ceiling" read 0.96x.
_POINTS = 4096


def reference_task(seed: int) -> float:
    """CPU-bound work of a fixed size that shares nothing: ``_FFTS`` FFTs of ``_POINTS``."""
    x = np.random.default_rng(seed).standard_normal(_POINTS)
    total = 0.0
    for _ in range(_FFTS):
        total += float(np.abs(np.fft.fft(x)).sum())
    return total


def parallel_ceiling(jobs: int, *, tasks_per_worker: int = 2, repeats: int = 2) -> float:
    """Serial time over parallel time of ``jobs * tasks_per_worker`` reference tasks on a
    local pool of ``jobs`` workers (its start-up not timed), best of ``repeats`` each, the
    two taking turns. 1.0 when ``jobs`` < 2."""
    from rubexp.pipeline.executors import ExecutorSpec, open_executor

    if jobs < 2:
        return 1.0
    n = int(jobs) * int(tasks_per_worker)
    serial = parallel = float("inf")
    with open_executor(ExecutorSpec(kind="process", jobs=int(jobs), import_main=False)) as h:
        list(h.executor.map(reference_task, range(jobs)))  # the workers started and warm
        reference_task(0)  # and this process (numpy's FFT plans)
        for _ in range(repeats):
            t0 = time.perf_counter()
            for i in range(n):
                reference_task(i)
            serial = min(serial, time.perf_counter() - t0)
            t0 = time.perf_counter()
            list(h.executor.map(reference_task, range(n)))
            parallel = min(parallel, time.perf_counter() - t0)
    return serial / parallel

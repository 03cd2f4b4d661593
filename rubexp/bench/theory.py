"""Benchmark: steady full rub (Eq. 4-7) over 10^6 whirl speeds."""

from __future__ import annotations

import time

import numpy as np

__all__ = ["run"]


def run(n_whirl: int = 1_000_000, repeats: int = 5) -> str:
    """Time :func:`rubexp.theory.full_rub` on ``n_whirl`` whirl speeds; returns a table."""
    from rubexp.rig import load_rig
    from rubexp.theory import full_rub, transitions

    rows = ["rig             n_whirl    best_s   median_s   ns/whirl",
            "--------------  -------  --------  ---------  ---------"]
    for name in ("choi1994-case1", "choi1994-case2"):
        rig = load_rig(name)
        w = np.linspace(-100.0, 100.0, n_whirl)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fr = full_rub(rig, w)
            times.append(time.perf_counter() - t0)
        assert np.isfinite(fr.normal_force_n).all()
        best, med = min(times), float(np.median(times))
        per = 1e9 * best / n_whirl
        rows.append(f"{name:<14}  {n_whirl:>7}  {best:8.3f}  {med:9.3f}  {per:9.1f}")
    t0 = time.perf_counter()
    transitions(load_rig("choi1994-case1"))
    rows.append(f"transitions(choi1994-case1): {time.perf_counter() - t0:.3f} s")
    return "\n".join(rows)


if __name__ == "__main__":
    print(run())

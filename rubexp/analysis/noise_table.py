"""The scale-free grid of :func:`rubexp.analysis.noise_floor.settled_bound_m`, tabulated.

Each grid point is a Monte-Carlo bound (400 or more realisations of integrated white noise):
5 to 300 ms for the windows of a case-1 sweep, 3 s for the longest. Computed on demand,
every process paid for the points its records needed - and every worker of a pool paid again
for the same points (0.55 s of each worker's 2.4 s on the case-1 sample). The grid is a fixed
function of the module's constants, so it is computed once, when rubexp is built, and
shipped as ``rubexp/data/noise_unit_bounds.json`` (exact decimal floats: a value read back
is the value computed).

The file records what the values depend on (:data:`PARAMETERS`); a file whose parameters
differ from the code's is not used (the points are then computed as before), so a change of
the simulation cannot be hidden by a stale table. Regenerate with
``python -m rubexp.analysis.noise_table`` (about 4 minutes on two cores);
``tests/analysis/test_noise_table.py`` checks sampled points against a fresh computation.
"""

from __future__ import annotations

import functools
import json
import math
from importlib import resources
from pathlib import Path
from typing import Any

__all__ = ["PARAMETERS", "K_PERIODS", "K_BANDS", "lookup", "tabulate", "write_table"]

#: What a grid point's value depends on besides its indices (must match the code's).
PARAMETERS: dict[str, Any] = {
    "grid_step": 1.08,
    "settled_periods": 3.0,
    "quantile": 0.99,
    "confidence": 0.95,
    "seed": 12,
    "realisations": "400 * max(1, 4 / periods)",
    "version": 1,
}
#: Window lengths tabulated: ``GRID_STEP ** k`` high-pass periods (0.21 to 510).
K_PERIODS = range(-20, 82)
#: Bands tabulated: ``-1`` (20 high-passes) and ``min(20, 2 GRID_STEP ** k)`` for ``k >= 0``.
K_BANDS = range(-1, 31)

_FILE = "noise_unit_bounds.json"


def _code_parameters() -> dict[str, Any]:
    from rubexp.analysis import noise_floor as nf

    return {**PARAMETERS, "grid_step": nf.GRID_STEP, "settled_periods": nf.SETTLED_PERIODS}


@functools.lru_cache(maxsize=1)
def _table() -> dict[tuple[int, int], float]:
    try:
        text = resources.files("rubexp.data").joinpath(_FILE).read_text(encoding="utf-8")
        doc = json.loads(text)
    except (OSError, ValueError):
        return {}
    if not isinstance(doc, dict) or doc.get("parameters") != _code_parameters():
        return {}
    out: dict[tuple[int, int], float] = {}
    for k_band, row in doc.get("values", {}).items():
        for k_periods, v in zip(K_PERIODS, row, strict=False):
            if isinstance(v, (int, float)) and math.isfinite(v):
                out[(k_periods, int(k_band))] = float(v)
    return out


def lookup(k_periods: int, k_band: int) -> float | None:
    """The tabulated unit bound of grid point ``(k_periods, k_band)``, or None."""
    return _table().get((int(k_periods), int(k_band)))


def tabulate(jobs: int = 1) -> dict[str, list[float]]:
    """Every grid point computed afresh (``jobs`` processes), by band then window length."""
    from rubexp.analysis.noise_floor import compute_unit_bound

    points = [(k, b) for b in K_BANDS for k in K_PERIODS]
    if jobs > 1:
        from concurrent.futures import ProcessPoolExecutor

        # the longest windows first, so that the pool ends together
        order = sorted(points, key=lambda p: -p[0])
        with ProcessPoolExecutor(jobs) as pool:
            values = pool.map(compute_unit_bound, *zip(*order, strict=True), chunksize=4)
            got = dict(zip(order, values, strict=True))
    else:
        got = {p: compute_unit_bound(*p) for p in points}
    return {str(b): [got[(k, b)] for k in K_PERIODS] for b in K_BANDS}


def write_table(path: str | Path, jobs: int = 1) -> Path:
    """Compute the grid and write it (atomically) as the package's table file."""
    from rubexp.atomic import atomic_path

    doc = {"about": "rubexp.analysis.noise_table: unit noise-runout bounds, "
                    "values[k_band][k_periods - K_PERIODS.start]",
           "parameters": _code_parameters(),
           "k_periods": [K_PERIODS.start, K_PERIODS.stop - 1],
           "k_bands": [K_BANDS.start, K_BANDS.stop - 1],
           "values": tabulate(jobs)}
    out = Path(path)
    with atomic_path(out) as tmp:
        tmp.write_text(json.dumps(doc, indent=0) + "\n", encoding="utf-8")
    return out


if __name__ == "__main__":  # pragma: no cover
    import os

    target = Path(__file__).resolve().parents[1] / "data" / _FILE
    print(write_table(target, jobs=len(os.sched_getaffinity(0))))

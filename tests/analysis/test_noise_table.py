"""The shipped grid of unit noise-runout bounds (rubexp.analysis.noise_table).

The table must hold what the code computes: sampled points are recomputed and compared
(relative 1e-12: the same seeded simulation; only a different FFT library's rounding could
move the last digits), the grid must cover every point ``settled_bound_m`` can ask for, and a
table made with other parameters must be ignored rather than trusted.
"""

from __future__ import annotations

import math

import pytest

from rubexp.analysis import noise_floor as nf
from rubexp.analysis import noise_table as nt

# cheap points (short windows, every band kind): a few ms each
SAMPLED = [(-20, -1), (-9, -1), (0, -1), (17, -1), (33, -1), (-3, 0), (5, 7), (12, 15),
           (25, 30), (40, 3)]


def test_the_table_is_used_and_matches_the_parameters():
    assert nt._table(), "the shipped table was not loaded (missing, unreadable or stale)"
    assert len(nt._table()) == len(nt.K_PERIODS) * len(nt.K_BANDS)


@pytest.mark.parametrize("point", SAMPLED)
def test_sampled_points_equal_a_fresh_computation(point):
    got = nt.lookup(*point)
    assert got is not None
    assert got == pytest.approx(nf.compute_unit_bound(*point), rel=1e-12)


def test_the_grid_covers_every_point_settled_bound_asks_for():
    # window lengths of 0.2 to 500 high-pass periods, bands of 2 to 20 high-passes and more
    for periods in (0.22, 0.5, 1.0, 7.3, 80.0, 499.0):
        x = math.floor(math.log(periods) / math.log(nf.GRID_STEP))
        assert nt.K_PERIODS.start <= x and x + 1 < nt.K_PERIODS.stop
    y = math.floor(math.log(19.999 / 2.0) / math.log(nf.GRID_STEP))
    assert y + 1 < nt.K_BANDS.stop


def test_a_table_of_other_parameters_is_ignored(monkeypatch):
    nt._table.cache_clear()
    try:
        monkeypatch.setitem(nt.PARAMETERS, "seed", 13)
        assert nt._table() == {}
        assert nt.lookup(0, -1) is None
    finally:
        monkeypatch.undo()
        nt._table.cache_clear()
    assert nt.lookup(0, -1) is not None


def test_settled_bound_is_the_same_from_the_table_or_computed(monkeypatch):
    from_table = nf.settled_bound_m(2.0, 1.3, 40.0, density=2.0)
    nf._unit_bound.cache_clear()
    monkeypatch.setattr(nt, "lookup", lambda k, b: None)
    try:
        computed = nf.settled_bound_m(2.0, 1.3, 40.0, density=2.0)
    finally:
        nf._unit_bound.cache_clear()
    assert from_table == pytest.approx(computed, rel=1e-12)

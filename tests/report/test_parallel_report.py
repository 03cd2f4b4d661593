"""Figures drawn on a pool are the figures drawn here, to the byte.

``make_report(map_fn=...)`` has each figure drawn by a worker from the results set on disk
(:func:`rubexp.report.summary.draw_saved`); ``rubexp process`` does so with its jobs. The PDFs
carry no creation date, so a report's bytes depend on its inputs only.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import rubexp
from rubexp.pipeline.task_pool import pool_map
from rubexp.report.summary import MANIFEST, REPORT_DIR, make_report


@pytest.fixture(scope="module")
def small_results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = rubexp.simulate_run("choi1994-case1", tmp_path_factory.mktemp("par") / "run",
                              speeds_hz=[3.0, 5.0, 12.0], sweep="up", baseline=False, seed=2)
    res = rubexp.process_run(run, jobs=1)
    assert res.status == "processed" and res.n_failed == 0
    return Path(res.out_dir)


def _files(out: Path) -> dict[str, object]:
    man = json.loads((out / REPORT_DIR / MANIFEST).read_text())
    return dict(man["files"])


def test_a_report_drawn_on_a_pool_is_the_serial_one_to_the_byte(small_results: Path) -> None:
    res = rubexp.read_results(small_results)
    serial = make_report(res, redraw=True)
    a = _files(small_results)
    again = make_report(res, redraw=True)
    assert _files(small_results) == a  # the same inputs, the same bytes (no PDF dates)
    told: list[tuple[int, int, str]] = []  # the pool's progress, as each figure ends
    pooled = make_report(res, redraw=True, map_fn=pool_map(
        2, on_done=lambda k, n, job: told.append((k, n, job[0]))))
    assert set(pooled.figures) == set(serial.figures) and len(pooled.figures) >= 4
    n = len(told)
    assert [k for k, _, _ in told] == list(range(1, n + 1)) and {t for _, t, _ in told} == {n}
    assert n >= 4 and {name for _, _, name in told} <= set(pooled.figures)
    assert _files(small_results) == a
    assert pooled.notes == serial.notes == again.notes


def test_a_report_drawn_here_tells_each_figure(small_results: Path) -> None:
    res = rubexp.read_results(small_results)
    told: list[tuple[int, int, str]] = []
    rep = make_report(res, redraw=True, progress=lambda k, n, name: told.append((k, n, name)))
    n = len(told)
    assert n >= 4 and told == [(k, n, told[k - 1][2]) for k in range(1, n + 1)]
    assert {name for _, _, name in told} <= set(rep.figures)


def test_pool_map_runs_short_lists_here() -> None:
    calls: list[int] = []
    run = pool_map(4)
    assert run(calls.append, [1]) == [None] and calls == [1]  # a local function: here
    assert pool_map(1)(abs, [-1, -2, 3]) == [1, 2, 3]
    assert pool_map(2)(abs, [-1, -2, 3]) == [1, 2, 3]  # on two workers
    for jobs in (1, 2):
        told: list[tuple[int, int, int]] = []
        got = pool_map(jobs, on_done=lambda k, n, x, log=told: log.append((k, n, x)))(
            abs, [-1, -2, 3])
        assert got == [1, 2, 3] and [k for k, _, _ in told] == [1, 2, 3]
        assert {x for _, _, x in told} == {-1, -2, 3} and {n for _, n, _ in told} == {3}


def _log_or_die(item: tuple[int, int, str]) -> int:
    """Log ``value pid``; item 2 kills the pool worker that runs it (not the test process),
    once every other item is logged and half a second has passed (their results delivered,
    so that which items the broken pool had finished is known)."""
    import os
    import time

    value, parent_pid, log = item
    with open(log, "a", encoding="utf-8") as fh:
        fh.write(f"{value} {os.getpid()}\n")
    if value == 2 and os.getpid() != parent_pid:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and len(Path(log).read_text().splitlines()) < 6:
            time.sleep(0.02)
        time.sleep(0.5)
        os._exit(3)  # a worker dying as in a segfault or the OOM killer
    return value * 10


def test_pool_map_redoes_here_only_what_a_dead_worker_left(tmp_path: Path) -> None:
    """A worker dies on item 2 after the others are done: the answer is still whole and in
    order, item 2 alone is done again in this process, no item a worker finished is."""
    import os

    log = tmp_path / "calls.txt"
    items = [(i, os.getpid(), str(log)) for i in range(6)]
    assert pool_map(2)(_log_or_die, items) == [0, 10, 20, 30, 40, 50]
    calls = [tuple(map(int, ln.split())) for ln in log.read_text().splitlines()]
    here = [v for v, pid in calls if pid == os.getpid()]
    assert here == [2]  # the old map redid all six here
    assert sorted(v for v, pid in calls if pid != os.getpid()) == [0, 1, 2, 3, 4, 5]


def test_workers_are_given_every_figure_costliest_first() -> None:
    from rubexp.report.summary import DRAW_ORDER
    from rubexp.vocabulary import FIGURES

    assert sorted(DRAW_ORDER) == sorted(FIGURES)
    given: list[str] = []

    def record_map(fn, items):  # the order the pool would hand the figures out in
        items = list(items)
        given.extend(job[0] for job in items)
        return [fn(job) for job in items]

    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        run = rubexp.simulate_run("choi1994-case1", Path(tmp) / "run", speeds_hz=[5.0, 12.0],
                                  sweep="up", baseline=False, seed=3)
        res = rubexp.process_run(run, jobs=1)
        make_report(res, redraw=True, map_fn=record_map)
    assert given == sorted(given, key=DRAW_ORDER.index) and len(given) >= 4


def test_a_worker_reads_a_results_set_again_only_when_it_changed(small_results: Path) -> None:
    from rubexp.report import summary

    first = summary._read_once(str(small_results))
    assert summary._read_once(str(small_results)) is first
    prov = small_results / "provenance.json"
    text = prov.read_text()
    try:
        prov.write_text(text + " ")  # a rewritten file (size and time change): read again
        assert summary._read_once(str(small_results)) is not first
    finally:
        prov.write_text(text)
        summary._LAST_READ.clear()


def test_window_arrays_read_selectively_are_those_of_the_full_read(small_results: Path
                                                                   ) -> None:
    from rubexp.report.fig_spectra import read_window_arrays
    from rubexp.results import WindowStore

    res = rubexp.read_results(small_results)
    store = res.arrays
    assert isinstance(store, WindowStore)
    full = {k: dict(store[k]) for k in store}  # the plain Mapping path, every array
    assert "no such window" not in store and next(iter(store)) in store
    for prefixes, kinds in ((("rotor",), ("spectrum",)), (("rotor", "stator", "relative"),
                                                          ("orbit",))):
        fast = read_window_arrays(store, res.table, prefixes=prefixes, kinds=kinds)
        plain = read_window_arrays(full, res.table, prefixes=prefixes, kinds=kinds)
        assert [w.key for w in fast] == [w.key for w in plain] and len(fast) == len(res.table)
        for a, b in zip(fast, plain, strict=True):
            assert sorted(a.arrays) == sorted(b.arrays) and a.arrays
            assert all(k.split("_")[0] in prefixes or k == "orbit_sample_rate_hz"
                       for k in a.arrays)
            for k in a.arrays:
                assert np.array_equal(a.arrays[k], b.arrays[k])
            assert a.values == pytest.approx(b.values, nan_ok=True)


def test_a_figure_is_drawn_with_the_collector_paused_and_it_is_restored_after() -> None:
    import gc

    from rubexp.report.fig_common import paused_gc

    assert gc.isenabled()
    with paused_gc():
        assert not gc.isenabled()
    assert gc.isenabled()
    with pytest.raises(ZeroDivisionError), paused_gc():
        1 / 0  # noqa: B018 - an error while drawing
    assert gc.isenabled()
    gc.disable()  # a caller that had it off keeps it off
    try:
        with paused_gc():
            pass
        assert not gc.isenabled()
    finally:
        gc.enable()


def test_make_report_draws_its_figures_with_the_collector_paused(
        small_results: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import gc

    from rubexp.report import summary

    seen: list[bool] = []
    real = summary.save_figure

    def spy(*args: object, **kwargs: object) -> object:
        seen.append(gc.isenabled())
        return real(*args, **kwargs)

    monkeypatch.setattr(summary, "save_figure", spy)
    make_report(rubexp.read_results(small_results), figures=["whirl", "bode"], redraw=True)
    assert seen == [False, False]
    assert gc.isenabled()


def test_process_tells_the_report_figures_after_the_records(small_results: Path) -> None:
    """``rubexp process``'s progress goes on while the report draws (it took seconds with no
    word): the records' count, all done, with the figure and how many of them."""
    told: list[tuple[int, int, str]] = []
    res = rubexp.process_run(small_results.parent, force=True, jobs=1, report=True,
                             progress=lambda k, n, item: told.append((k, n, item)))
    assert res.ok
    figures = [item for _, _, item in told if item.startswith("report: ")]
    assert len(figures) >= 4 and figures[-1].endswith(f"({len(figures)} of {len(figures)} "
                                                      "figures)")
    assert all((k, n) == (res.n_records, res.n_records) for k, n, item in told
               if item.startswith("report: "))

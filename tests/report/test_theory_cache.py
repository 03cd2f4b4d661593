"""The theory page is drawn once per rig and shared between reports (issue 11)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from rubexp.report import summary, theory_cache


@pytest.fixture(scope="module")
def full_results(case1_run_dir: Path, tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    from rubexp.pipeline.process import process_run

    return process_run(case1_run_dir, out_dir=tmp_path_factory.mktemp("tc") / "results",
                       report=False)


def _drawn(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    seen: list[str] = []
    real = summary.draw_figure

    def counting(name, inputs):  # noqa: ANN001, ANN202
        seen.append(name)
        return real(name, inputs)

    monkeypatch.setattr(summary, "draw_figure", counting)
    return seen


def test_a_second_report_of_the_same_rig_copies_the_theory_page(
        full_results, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:  # noqa: ANN001
    """Two reports of the same results in fresh folders, forced: the theory page is drawn
    for the first only; the second's files are the first's bytes; a damaged cache entry is
    drawn again, never copied."""
    monkeypatch.setenv("RUBEXP_CACHE_DIR", str(tmp_path / "cache"))
    seen = _drawn(monkeypatch)
    first = summary.make_report(full_results, ["theory"], dpi=40, redraw=True)
    page = Path(first.figures["theory"][0]).read_bytes()
    assert seen == ["theory"]
    shutil.rmtree(Path(first.report_dir))
    second = summary.make_report(full_results, ["theory"], dpi=40, redraw=True)
    assert seen == ["theory"] and Path(second.figures["theory"][0]).read_bytes() == page
    for p in (tmp_path / "cache" / "figures").glob("*.png"):
        p.write_bytes(b"damaged")
    shutil.rmtree(Path(second.report_dir))
    summary.make_report(full_results, ["theory"], dpi=40, redraw=True)
    assert seen == ["theory", "theory"]


def test_the_cache_can_be_turned_off(full_results, tmp_path: Path,
                                     monkeypatch: pytest.MonkeyPatch) -> None:  # noqa: ANN001
    monkeypatch.setenv("RUBEXP_CACHE_DIR", "off")
    assert theory_cache.cache_dir() is None
    seen = _drawn(monkeypatch)
    for _ in range(2):
        summary.make_report(full_results, ["theory"], dpi=40, redraw=True)
    assert seen == ["theory", "theory"]


def test_the_theory_key_follows_the_eccentricity_the_theory_uses(full_results) -> None:  # noqa: ANN001
    """The page is drawn with the measured eccentricity: another measured value is another
    page (the key was the rig file's before)."""
    import dataclasses

    rig = summary.run_rig(full_results)
    ecc = dict(full_results.eccentricity or {})
    if not isinstance(ecc.get("eccentricity_mm"), float):
        pytest.skip("no measured eccentricity in these results")
    other = dataclasses.replace(full_results, run_level={
        **full_results.run_level,
        "eccentricity": {**ecc, "eccentricity_mm": ecc["eccentricity_mm"] * 1.1}})
    assert summary._figure_key("theory", full_results, rig, 40) != summary._figure_key(
        "theory", other, rig, 40)


def test_the_fit_figures_are_kept_when_only_the_rub_records_change(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A rub record removed from a run: its results change, its eccentricity fit does not
    (the stator-free baseline is the same), so the Bode and polar plots on disk are kept,
    byte for byte, while the figures of the records are drawn again; a figure drawn by other
    code is not kept."""
    import rubexp
    from rubexp.pipeline.process import process_run

    run = rubexp.simulate_run("choi1994-case1", tmp_path / "run", speeds_hz=[3.0, 9.0, 14.0],
                              sweep="up", baseline=True, seed=5)
    first = process_run(run, report=True, jobs=1)
    assert first.status == "processed" and first.eccentricity
    report = Path(first.out_dir) / summary.REPORT_DIR
    bode = (report / "bode.png").read_bytes()
    seen = _drawn(monkeypatch)
    rub = sorted((run / "records").iterdir())
    rub[-1].unlink()
    again = process_run(run, report=True, jobs=1)
    assert again.status == "processed" and again.table.shape[0] < first.table.shape[0]
    assert again.run_level.get("eccentricity") == first.run_level.get("eccentricity")
    assert "whirl" in seen and "cascade" in seen
    assert "bode" not in seen and "polar" not in seen
    assert (report / "bode.png").read_bytes() == bode
    assert summary.report_staleness(again) is None
    monkeypatch.setattr(summary, "code_id", lambda: "other code")
    assert summary.report_staleness(again) == "figure whirl not drawn from these results"

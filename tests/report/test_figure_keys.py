"""A figure is drawn again when what it is drawn from changed, and only then (issue 11).

The figures drawn from the results table alone (whirl, runout, forces) are handed only their
columns (:data:`rubexp.report.figures.FIGURE_COLUMNS`) and keyed by them, so that a change
to another column keeps them; the others are keyed by the whole results set, the Bode and
polar plots by the eccentricity fit, the theory page by its rig.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from rubexp.report import summary
from rubexp.report.fig_common import report_style
from rubexp.report.figures import FIGURE_COLUMNS, draw_figure


@pytest.fixture(scope="module")
def results(case1_run_dir: Path, tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    from rubexp.pipeline.process import process_run

    res = process_run(case1_run_dir, out_dir=tmp_path_factory.mktemp("keys") / "results",
                      report=False)
    assert res.ok and {"normal_force_n", "whirl_hz", "stator_runout_mm"} <= set(res.table)
    return res


def _png(fig) -> bytes:  # noqa: ANN001
    with report_style():
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=50)
    return buf.getvalue()


@pytest.mark.parametrize("name", sorted(FIGURE_COLUMNS))
def test_a_figure_handed_its_columns_is_the_figure_of_the_whole_table(results,  # noqa: ANN001
                                                                       name: str) -> None:
    """Drawn from its columns alone (as the report does) and from the whole table, to the
    byte: a column the figure reads and does not declare would be missing and change it."""
    from rubexp.report.fig_forces import plot_forces
    from rubexp.report.fig_runout import plot_runout
    from rubexp.report.fig_whirl import plot_whirl

    rig, ecc_m, _ = summary._theory_rig(results, summary.run_rig(results))
    inputs = summary._inputs(results, rig, ecc_m, ())
    whole = {"whirl": lambda t: plot_whirl(t, rig, friction_coefficient=(
                 inputs.friction or {}).get("estimate")),
             "runout": lambda t: plot_runout(t, rig, eccentricity_m=ecc_m,
                                             friction_coefficient=(inputs.friction or {})
                                             .get("estimate")),
             "forces": lambda t: plot_forces(t, rig, eccentricity_m=ecc_m,
                                             friction=inputs.friction)}[name](results.table)
    assert _png(draw_figure(name, inputs).figure) == _png(whole.figure)


def test_the_keys_follow_the_columns_each_figure_is_drawn_from(results) -> None:  # noqa: ANN001
    rig = summary.run_rig(results)

    def keys(res) -> dict[str, str]:  # noqa: ANN001
        return {n: summary._figure_key(n, res, rig, 150.0) for n in
                ("whirl", "runout", "forces", "cascade", "bode", "theory")}

    base = keys(results)
    forces = results.table.copy()
    forces["normal_force_n"] = forces["normal_force_n"] * 1.5
    k = keys(results.replace(table=forces))
    assert k["forces"] != base["forces"]
    assert {n: k[n] for n in k if n != "forces"} == {n: base[n] for n in k if n != "forces"}
    whirl = results.table.copy()
    whirl["whirl_hz"] = whirl["whirl_hz"] + 0.01
    k = keys(results.replace(table=whirl))
    assert all(k[n] != base[n] for n in ("whirl", "runout", "forces"))
    assert k["bode"] == base["bode"]


def test_a_change_to_the_forces_columns_redraws_the_forces_figure_only(
        results, monkeypatch: pytest.MonkeyPatch) -> None:  # noqa: ANN001
    summary.make_report(results, redraw=True, dpi=50)
    report = Path(results.out_dir) / summary.REPORT_DIR
    before = {p.name: p.read_bytes() for p in report.glob("*.png")}
    seen: list[str] = []
    real = summary.draw_figure
    monkeypatch.setattr(summary, "draw_figure",
                        lambda name, inputs: seen.append(name) or real(name, inputs))
    table = results.table.copy()
    table["friction_ratio"] = np.where(np.isfinite(table["friction_ratio"]),
                                       table["friction_ratio"] * 0.9, np.nan)
    changed = results.replace(table=table)
    summary.make_report(changed, dpi=50)
    assert seen == ["forces"]
    after = {p.name: p.read_bytes() for p in report.glob("*.png")}
    assert {n for n in before if after[n] != before[n]} == {"forces.png"}
    assert summary.report_staleness(changed, dpi=50) is None
    summary.make_report(changed, dpi=50)  # nothing changed since: nothing drawn
    assert seen == ["forces"]

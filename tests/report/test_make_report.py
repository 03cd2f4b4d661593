"""make_report and ``rubexp report`` end to end on a small simulated run.

The run is simulated once per session (case 1, two steady speeds up and down, 1.2 s records
at 3 kHz, two baselines: a few seconds to simulate and to process), so these tests are slow.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from rubexp import theory
from rubexp.rig import load_rig

pytestmark = pytest.mark.slow


@pytest.fixture(scope="session")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from rubexp.sim.sweeps import simulate_run

    out = tmp_path_factory.mktemp("report") / "run"
    # 8 revolutions at 8 Hz need 1 s after settling: 1.2 s records are about the shortest usable
    return simulate_run("choi1994-case1", out, speeds_hz=(8.0, 12.0), sweep="both",
                        duration_s=1.2, settle_s=0.5, sample_rate_hz=3000.0, noise=1.0, seed=7,
                        baseline_speeds_hz=(6.0, 16.0))


@pytest.fixture(scope="session")
def full_results(small_run: Path, tmp_path_factory: pytest.TempPathFactory):
    from rubexp.pipeline.process import process_run

    out = tmp_path_factory.mktemp("full") / "results"
    return process_run(small_run, out_dir=out)


@pytest.fixture(scope="session")
def full_report(full_results):
    from rubexp.report.summary import make_report

    return make_report(full_results, dpi=40, keep_figures=True)


def test_every_figure_is_written_in_png_and_no_pdf_unasked(full_report) -> None:
    assert full_report.status == "written"
    assert set(full_report.figures) == {"whirl", "runout", "forces", "cascade", "orbits",
                                        "bode", "polar", "theory"}
    for files in full_report.figures.values():
        assert len(files) == 1
        assert Path(files[0]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = Path(full_report.report_dir)
    assert report.name == "report"
    assert not list(report.glob("*.pdf"))
    assert ".pdf" not in (report / "summary.html").read_text()


def test_pdfs_on_request_and_dropped_when_no_longer_asked(full_results, tmp_path: Path
                                                         ) -> None:
    from rubexp.report.summary import make_report, report_staleness

    out = tmp_path / "results"
    shutil.copytree(full_results.out_dir, out, ignore=shutil.ignore_patterns("report"))
    res = full_results.replace(out_dir=str(out))
    figs = ["whirl", "bode"]
    png_only = make_report(res, figs, dpi=40)
    report = out / "report"
    pngs = {n: Path(f[0]).read_bytes() for n, f in png_only.figures.items()}
    assert report_staleness(res, figs, dpi=40) is None
    assert report_staleness(res, figs, dpi=40, formats=("png", "pdf")) is not None
    both = make_report(res, figs, dpi=40, formats=("png", "pdf"))
    for name, files in both.figures.items():
        png, pdf = map(Path, files)
        assert png.read_bytes() == pngs[name]  # the PDF asked for changes no PNG
        assert pdf.read_bytes()[:5] == b"%PDF-"
        assert f"href='{name}.pdf'" in (report / "summary.html").read_text()
    man = json.loads((report / "manifest.json").read_text())
    assert {"whirl.pdf", "bode.pdf"} <= set(man["files"])
    assert report_staleness(res, figs, dpi=40, formats=("png", "pdf")) is None
    kept = make_report(res, figs, dpi=40)  # fresh PNGs: nothing drawn, the PDFs stay listed
    assert kept.figures == {} and (report / "whirl.pdf").is_file()
    redrawn = make_report(res, figs, dpi=40, redraw=True)  # a PNG-only drawing: no old PDF
    assert set(redrawn.figures) == set(figs) and not list(report.glob("*.pdf"))
    assert "whirl.pdf" not in json.loads((report / "manifest.json").read_text())["files"]
    assert report_staleness(res, figs, dpi=40) is None


def test_report_formats_are_validated() -> None:
    from rubexp._validate import SettingsError
    from rubexp.report.style import report_formats

    assert report_formats(None) == report_formats(True) == ("png",)
    assert report_formats(["pdf"]) == report_formats("png,pdf") == ("png", "pdf")
    with pytest.raises(SettingsError, match="svg"):
        report_formats(["svg"])


def test_plotted_data_equals_the_results(full_report) -> None:
    from rubexp.results import read_results

    out = Path(full_report.report_dir).parent
    df = read_results(out).table
    whirl = full_report.figure_data["whirl"]
    ok = np.isfinite(df["speed_hz"]) & np.isfinite(df["whirl_hz"])
    # the figure plots the results table as the loader reads it back: exact equality
    np.testing.assert_array_equal(whirl.measured["speed_hz"], df.loc[ok, "speed_hz"])
    np.testing.assert_array_equal(whirl.measured["whirl_hz"], df.loc[ok, "whirl_hz"])
    np.testing.assert_array_equal(whirl.measured["regime"], df.loc[ok, "regime"])
    runout = full_report.figure_data["runout"]
    ok = np.isfinite(df["speed_hz"]) & np.isfinite(df["rotor_runout_mm"])
    np.testing.assert_array_equal(runout.measured["rotor_runout_mm"],
                                  df.loc[ok, "rotor_runout_mm"])
    cascade = full_report.figure_data["cascade"]
    with h5py.File(out / "results.h5") as f:
        for _, row in df.iterrows():
            key = f"{row['record']}/window_{row['window']}"
            g = f["records"][key]
            freq = g["rotor_spectrum_freq_hz"][()]
            # stored in single precision; the figure converts to double before scaling
            amp = g["rotor_spectrum_amplitude_m"][()].astype(float) * 1e3
            xy = cascade.measured[key]
            sel = np.isin(freq, xy[:, 0])
            np.testing.assert_array_equal(xy[:, 0], freq[sel])
            np.testing.assert_array_equal(xy[:, 1], amp[sel])
    orbits = full_report.figure_data["orbits"]
    assert orbits.measured  # one per regime found
    regimes = set(df["regime"].dropna())
    assert len({k.split("/")[0] for k in orbits.measured}) == len(regimes)


def test_theory_lines_use_the_runs_eccentricity(full_report, full_results) -> None:
    out = Path(full_report.report_dir).parent
    prov = json.loads((out / "provenance.json").read_text())
    e = prov["eccentricity"]["eccentricity_mm"] * 1e-3
    rig = load_rig(full_results.run_dir)
    free = full_report.figure_data["runout"].theory["rotor_free"]
    np.testing.assert_allclose(free[:, 1], np.abs(theory.jeffcott_response(
        rig, free[:, 0], eccentricity_m=e)) * 1e3, rtol=1e-12)


def test_summary_page(full_report, full_results) -> None:
    page = Path(full_report.summary_html).read_text()
    assert "choi1994-case1" in page
    # each figure shown from its PNG beside the page, the PNG's hash as the query (a
    # browser never shows one cached from other results); nothing embedded, the page small
    assert "data:image" not in page
    report = Path(full_report.report_dir)
    for name in full_report.figures:
        digest = hashlib.sha256((report / f"{name}.png").read_bytes()).hexdigest()
        assert f"src='{name}.png?v={digest[:16]}'" in page, name
    assert len(page.encode()) < 100_000  # 2.7 MB with the figures embedded
    assert "measured against predicted" in page
    out = Path(full_report.report_dir).parent
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["settings_hash"] in page
    t = pd.read_csv(full_report.transitions_csv).set_index("key")
    pred = theory.transitions(load_rig(full_results.run_dir)).to_dict()
    assert t.loc["w_rs_plus_hz", "predicted_hz"] == pytest.approx(pred["w_rs_plus_hz"])
    assert t.loc["backward_rolling_from_hz", "predicted_hz"] == pytest.approx(
        pred["backward_rolling_from_hz"])


def test_whirl_figure_computes_only_the_whirl_products(small_run: Path, tmp_path: Path) -> None:
    from rubexp.pipeline.report_run import report_run

    run = tmp_path / "run"
    shutil.copytree(small_run, run, ignore=shutil.ignore_patterns("results"))
    done = report_run(run, figures=["whirl"], dpi=40)
    r = done.report
    assert set(r.figures) == {"whirl"}
    assert "processed with the default settings" in done.processed_note
    prov = json.loads((run / "results" / "provenance.json").read_text())
    for products in (set(done.results.computed), set(prov["products"])):
        assert "whirl" in products
        assert "eccentricity" not in products and "spectra" not in products
        # the regimes drawn are checked against the stator's sense (rubexp.analysis.spin),
        # read off the stator's spectrum at the rotor's line: no other spectrum is computed
        assert "stator_sense" in products
        assert not any("spectrum" in p and p not in ("rotor_spectrum", "stator_spectrum")
                       for p in products)
    assert sorted(p.name for p in (run / "results" / "report").glob("*.p*")) == [
        "whirl.png"]


def test_cli(small_run: Path, tmp_path: Path) -> None:
    from rubexp.cli import main

    runner = CliRunner()
    out = tmp_path / "res"
    res = runner.invoke(main, ["report", str(small_run), "--out", str(out), "--figure",
                               "theory", "-q"])
    assert res.exit_code == 0, res.output
    assert (out / "report" / "theory.png").is_file()
    assert not (out / "report" / "theory.pdf").exists()
    res = runner.invoke(main, ["report", str(small_run), "--out", str(out), "--figure",
                               "theory", "--pdf", "-q"])
    assert res.exit_code == 0, res.output
    assert (out / "report" / "theory.pdf").read_bytes()[:5] == b"%PDF-"
    bad = runner.invoke(main, ["report", str(small_run), "--out", str(out), "--figure",
                               "nyquist"])
    assert bad.exit_code == 2 and "nyquist" in bad.output
    missing = runner.invoke(main, ["report", str(tmp_path / "nope")])
    assert missing.exit_code == 2
    rec = runner.invoke(main, ["report", str(small_run), "--out", str(out), "--figure",
                               "orbits", "--records", "no_such_record"])
    assert rec.exit_code == 2 and "no_such_record" in rec.output


def test_forces_figure_and_friction_from_the_results(full_report, full_results) -> None:
    """The forces figure draws the results' columns; the summary states the run's friction
    coefficient as run.json holds it, the transitions' bracket explained."""
    from rubexp.report.summary_html import WITHIN_BRACKET_NOTE, friction_text
    from rubexp.results import read_results

    out = Path(full_report.report_dir).parent
    df = read_results(out).table
    forces = full_report.figure_data["forces"]
    ok = np.isfinite(df["speed_hz"]) & np.isfinite(df["normal_force_n"])
    np.testing.assert_array_equal(forces.measured["normal_force_n"], df.loc[ok, "normal_force_n"])
    fc = json.loads((out / "run.json").read_text())["friction_coefficient"]
    page = Path(full_report.summary_html).read_text()
    import html

    assert html.escape(friction_text(fc, load_rig(full_results.run_dir).friction_coefficient)) \
        in page
    assert WITHIN_BRACKET_NOTE in page and "prediction within the bracket" in page
    measured = json.loads((out / "run.json").read_text())["transitions"]["w_rs_plus_hz"]
    if measured is not None:  # slipping seen: its whirl beside the two predictions
        w_f = theory.slipping_whirl_friction_hz(load_rig(full_results.run_dir))
        assert f"Slipping whirl measured at -{measured:.2f} Hz" in page
        assert f"{w_f:.2f} Hz" in page
    # two baselines are too few for a Jeffcott fit: the Bently figures say so
    assert any("no baseline" in n for n in full_report.notes)


def test_summary_table_keeps_every_low_confidence_window_under_its_cap() -> None:
    from rubexp.report.summary_html import MAX_TABLE_ROWS, table_rows

    assert table_rows([False, True] * 10) == list(range(20))  # under the cap: all
    low = [i % 7 == 0 for i in range(5000)]
    rows = table_rows(low)
    assert len(rows) == MAX_TABLE_ROWS and rows == sorted(rows)
    assert {i for i in range(5000) if low[i]} <= set(rows)  # every low one listed
    assert table_rows([True] * 3000) == list(range(MAX_TABLE_ROWS))

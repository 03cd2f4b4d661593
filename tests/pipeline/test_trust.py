"""Issue 9: results are never stale, lost or silently wrong (one test per reported failure).

Each test here failed on the code before the results object (commit 8cf0b01):

1. a rig edit left the per-record cache in use (it was keyed on the record file only);
2. ``rubexp report`` reprocessed with the default settings and threw away ``--set`` results;
3. ``flag_lowpass_applied`` was true for every record (a text search in the provenance);
4. an empty ``records/`` or ``--only ""`` gave "processed (0 rows)" and exit 0;
5. a baseline left out of the eccentricity fit was told nowhere a user looks;
6. a pickled cache file was executed;
8. a report cut short by a kill was never completed ("up to date").

(Point 7, one bad record stopping a run, is in tests/pipeline/test_process.py.)
"""

from __future__ import annotations

import pickle
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from rubexp.cli import main
from rubexp.pipeline.process import process_run
from rubexp.results import read_results


@pytest.fixture
def run_dir(case1_run_dir: Path, tmp_path: Path) -> Path:
    """A private copy of the small simulated case-1 run (4, 8, 12 Hz up and down)."""
    out = tmp_path / "run"
    shutil.copytree(case1_run_dir, out, ignore=shutil.ignore_patterns("results"))
    return out


def _edit_rig(run: Path, table: str, key: str, value: object) -> None:
    from rubexp.rig import dumps_toml

    data = tomllib.loads((run / "rig.toml").read_text())
    data.setdefault(table, {})[key] = value
    (run / "rig.toml").write_text(dumps_toml(data))


# (table, key, new value): every key of rig.toml, required and optional
_RIG_EDITS = [
    ("rotor", "mass_kg", 0.6), ("rotor", "natural_frequency_hz", 12.5),
    ("rotor", "loss_factor", 0.03), ("rotor", "contact_radius_mm", 3.0),
    ("rotor", "eccentricity_mm", 0.4), ("stator", "mass_kg", 0.9),
    ("stator", "natural_frequency_hz", 24.0), ("stator", "loss_factor", 0.07),
    ("clearance", "radial_mm", 0.5), ("gear", "teeth", 59),
    ("acquisition", "lowpass_hz", 90.0), ("acquisition", "spin", "y_to_x"),
    ("acquisition", "lowpass_order", 6), ("contact", "friction_coefficient", 0.25),
]


def test_every_rig_key_edit_recomputes_the_products(run_dir: Path) -> None:
    first = process_run(run_dir, only="speed")
    assert first.status == "processed" and first.n_cached == 0
    again = process_run(run_dir, only="speed")
    assert again.status == "skipped"
    for table, key, value in _RIG_EDITS:
        _edit_rig(run_dir, table, key, value)
        res = process_run(run_dir, only="speed")
        assert res.status == "processed", (table, key)
        assert res.n_cached == 0, f"{table}.{key}: cached products reused after a rig edit"
        assert "rig" in str(res.provenance["reason"]), res.provenance["reason"]
    # a comment is not an edit of the parsed rig: nothing recomputed
    with open(run_dir / "rig.toml", "a") as f:
        f.write("# a comment\n")
    assert process_run(run_dir, only="speed").status == "skipped"


def test_radial_clearance_edit_changes_the_regimes(run_dir: Path) -> None:
    """The issue's own example: C 1.035 -> 0.5 mm must not leave the old regimes in place."""
    before = process_run(run_dir, only="regime").table["regime"].tolist()
    _edit_rig(run_dir, "clearance", "radial_mm", 0.5)
    after = process_run(run_dir, only="regime")
    assert after.status == "processed" and after.n_cached == 0
    fresh_dir = run_dir.parent / "fresh"
    shutil.copytree(run_dir, fresh_dir, ignore=shutil.ignore_patterns("results"))
    fresh = process_run(fresh_dir, only="regime").table["regime"].tolist()
    assert after.table["regime"].tolist() == fresh
    assert before != fresh  # the edit matters on this run, so the test can fail


def test_baseline_and_record_edits_are_part_of_the_fingerprint(run_dir: Path) -> None:
    process_run(run_dir, only="speed")
    base = sorted((run_dir / "baseline").iterdir())[0]
    shutil.copy(base, base.with_name("zz_extra_baseline.h5"))
    res = process_run(run_dir, only="speed")
    assert res.status == "processed" and res.n_cached == 0
    assert "baseline" in res.provenance["reason"]
    # a CSV record's metadata sidecar is part of its record
    csv_run = run_dir.parent / "csv"
    shutil.copytree(run_dir, csv_run, ignore=shutil.ignore_patterns("results", "records"))
    (csv_run / "records").mkdir()
    from rubexp import io
    from rubexp.record import Record

    h5 = io.read(sorted((run_dir / "records").glob("*.h5"))[0])
    rec = Record.from_arrays({k: h5.raw(k) for k in h5.channels},
                             {k: i.units for k, i in h5.channels.items()}, h5.sample_rate_hz,
                             scale={k: i.scale for k, i in h5.channels.items()},
                             offset={k: i.offset for k, i in h5.channels.items()},
                             nominal_speed_hz=h5.nominal_speed_hz)
    io.write(rec, csv_run / "records" / "r.csv")
    first = process_run(csv_run, only="speed")
    assert first.status == "processed"
    toml = csv_run / "records" / "r.toml"
    toml.write_text(toml.read_text() + "\n# touched\n")
    res = process_run(csv_run, only="speed")
    assert res.status == "processed" and res.n_cached == 0


def test_loader_gives_the_same_object_back(run_dir: Path) -> None:
    made = process_run(run_dir)
    back = read_results(run_dir)
    assert back.status == "loaded"
    pd.testing.assert_frame_equal(made.table, back.table)
    assert made.run_level == back.run_level
    assert made.provenance == back.provenance
    assert made.failures == back.failures and made.warnings == back.warnings
    assert list(made.arrays) == list(back.arrays) and len(back.arrays) == len(made.table)
    key = next(iter(back.arrays))
    for name, arr in made.arrays[key].items():
        np.testing.assert_array_equal(arr, back.arrays[key][name])
    assert back.eccentricity == made.eccentricity and back.transitions == made.transitions


def test_report_keeps_the_settings_results_were_made_with(run_dir: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(main, ["process", str(run_dir), "--set", "clearance_tolerance=0.05",
                               "--no-report", "-q"])
    assert res.exit_code == 0, res.output
    out = run_dir / "results"
    h5 = (out / "results.h5").read_bytes()
    rep = runner.invoke(main, ["report", str(run_dir), "--figure", "whirl", "-q"])
    assert rep.exit_code == 0, rep.output
    back = read_results(run_dir)
    assert back.settings["clearance_tolerance"] == 0.05
    assert (out / "results.h5").read_bytes() == h5  # not reprocessed, not shrunk
    assert (out / "report" / "whirl.png").is_file()
    # results missing: the report processes with the recorded settings, and says so
    shutil.rmtree(out / "report")
    (out / "results.csv").write_text("damaged\n")
    rep = runner.invoke(main, ["report", str(run_dir), "--figure", "whirl"])
    assert rep.exit_code == 0, rep.output
    assert "processed with the settings recorded" in rep.output
    assert read_results(run_dir).settings["clearance_tolerance"] == 0.05


def test_lowpass_flag_is_state_not_text(run_dir: Path) -> None:
    res = process_run(run_dir, only="speed")
    assert res.table["flag_lowpass_applied"].all()  # 4 kHz records, 100 Hz low-pass
    # a low-pass at the Nyquist edge: ingestion applies nothing, and says so
    _edit_rig(run_dir, "acquisition", "lowpass_hz", 1950.0)
    res = process_run(run_dir, only="speed")
    assert not res.table["flag_lowpass_applied"].any()


def test_empty_records_and_empty_only_are_not_success(run_dir: Path) -> None:
    runner = CliRunner()
    empty = run_dir.parent / "empty"
    shutil.copytree(run_dir, empty, ignore=shutil.ignore_patterns("results", "records"))
    (empty / "records").mkdir()
    res = process_run(empty)
    assert res.status == "failed" and "no records" in res.message
    cli = runner.invoke(main, ["process", str(empty)])
    assert cli.exit_code == 1 and "no records" in cli.output
    cli = runner.invoke(main, ["process", str(run_dir), "--only", ""])
    assert cli.exit_code == 2 and "--only" in cli.output
    assert not (run_dir / "results").exists()


def test_warnings_reach_the_terminal_and_the_summary(tmp_path: Path) -> None:
    from rubexp.sim.sensors import SensorSettings
    from rubexp.sim.sweeps import simulate_run

    # a perfect gear has no tooth signature: baselines cannot be put in one phase reference
    # (each gives its amplitudes only, and five amplitudes alone cannot be fitted)
    run = simulate_run("choi1994-case1", tmp_path / "run", speeds_hz=(8.0,), sweep="up",
                       duration_s=1.0, min_revolutions=8.0, settle_s=0.3, sample_rate_hz=4000.0,
                       seed=3, baseline_speeds_hz=(5.0, 7.0, 9.0, 15.0, 17.0),
                       baseline_settle_s=1.0,
                       sensor_settings=SensorSettings(gear_tooth_error_rms_rad=0.0))
    res = CliRunner().invoke(main, ["process", str(run)])
    assert res.exit_code == 0, res.output
    warned = [line for line in res.output.splitlines() if line.startswith("warning:")]
    assert any("amplitude only in the eccentricity fit" in w for w in warned), res.output
    page = (run / "results" / "report" / "summary.html").read_text()
    assert "amplitude only in the eccentricity fit" in page and "warning(s)" in page


def test_a_crafted_cache_file_is_never_executed(run_dir: Path, tmp_path: Path) -> None:
    marker = tmp_path / "pwned"

    class Exploit:
        def __reduce__(self) -> tuple[object, tuple[str]]:
            import os

            return (os.system, (f"touch {marker}",))

    process_run(run_dir, only="whirl")
    cache = run_dir / "results" / "cache"
    entries = sorted(cache.glob("*.npz"))
    assert entries
    # the old layout's pickle, a pickled object inside an npz, a foreign and a broken entry
    (cache / f"{entries[0].stem}.pkl").write_bytes(pickle.dumps(Exploit()))
    np.savez(entries[0], meta=np.array([Exploit()], dtype=object))
    shutil.copy(entries[1], entries[2])  # another record's entry under this name
    entries[3].write_bytes(entries[3].read_bytes()[:100])
    (run_dir / "results" / "provenance.json").unlink()  # make it process: cache consulted
    res = process_run(run_dir, only="whirl")
    assert res.status == "processed"
    assert not marker.exists()
    assert res.n_cached == len(entries) - 3  # the three bad entries were recomputed
    runner = CliRunner()
    (run_dir / "results" / "provenance.json").unlink()
    out = runner.invoke(main, ["batch", str(run_dir), "--serial", "--only", "whirl", "-q"])
    assert out.exit_code == 0, out.output
    assert not marker.exists()


def test_a_report_cut_short_is_drawn_again(run_dir: Path, monkeypatch: pytest.MonkeyPatch
                                           ) -> None:
    import rubexp.report.summary as summary

    real = summary.save_figure
    calls = {"n": 0}

    def dies_on_the_third(*args: object, **kwargs: object) -> object:
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt  # as a kill would end it: figures half written
        return real(*args, **kwargs)

    monkeypatch.setattr(summary, "save_figure", dies_on_the_third)
    with pytest.raises(KeyboardInterrupt):  # in this process (workers do not see the patch;
        process_run(run_dir, report=True, jobs=1)  # kills of a pool: tests/faults/test_kills)
    monkeypatch.setattr(summary, "save_figure", real)
    report = run_dir / "results" / "report"
    assert not (report / "manifest.json").exists()
    res = process_run(run_dir, report=True)
    assert res.status == "skipped"  # the results were whole: only the report is redone
    assert summary.report_staleness(res) is None
    from rubexp.vocabulary import FIGURES

    assert len(list(report.glob("*.png"))) == len(FIGURES) and (report / "summary.html").is_file()
    # a damaged figure is found and drawn again too
    (report / "whirl.png").write_bytes(b"")
    assert summary.report_staleness(res) is not None
    process_run(run_dir, report=True)
    assert summary.report_staleness(res) is None

"""process_run and `rubexp process`: products on demand, reuse, bad records, exit codes."""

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

from rubexp.cli import main
from rubexp.pipeline.process import is_up_to_date, process_run
from rubexp.pipeline.settings import ProcessSettings
from rubexp.results import RESULT_COLUMNS


@pytest.fixture
def run_dir(case1_run_dir: Path, tmp_path: Path) -> Path:
    """A private copy of the small simulated case-1 run (4, 8, 12 Hz up and down)."""
    out = tmp_path / "run"
    shutil.copytree(case1_run_dir, out, ignore=shutil.ignore_patterns("results"))
    return out


def _tree_hashes(d: Path) -> dict[str, str]:
    return {str(p.relative_to(d)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(d.rglob("*")) if p.is_file() and "results" not in p.parts}


def test_full_run_writes_contract_outputs(run_dir: Path) -> None:
    before = _tree_hashes(run_dir)
    res = process_run(run_dir)
    assert res.status == "processed" and res.n_failed == 0, res.failures
    out = run_dir / "results"
    df = pd.read_csv(out / "results.csv")
    assert list(df.columns[: len(RESULT_COLUMNS)]) == list(RESULT_COLUMNS)
    assert len(df) == 6  # 3 speeds up and down, one window each
    assert df["regime"].isin(["no_rub", "partial_rub", "forward_whirl", "backward_rolling",
                              "backward_slipping"]).all()
    assert df[["speed_hz", "whirl_hz", "rotor_runout_mm", "stator_runout_mm",
               "relative_runout_mm", "confidence"]].notna().all().all()
    prov = json.loads((out / "provenance.json").read_text())
    for key in ("rubexp_version", "settings", "settings_hash", "inputs", "fingerprint",
                "fingerprint_parts", "products", "created_utc", "files"):
        assert key in prov
    # every record and baseline file hashed; the rig by its parsed values
    assert set(prov["inputs"]) == set(before) - {"rig.toml"}
    assert set(prov["fingerprint_parts"]) == {"rig", "baseline", "settings", "version", "code",
                                              "records"}
    with h5py.File(out / "results.h5") as f:
        assert f.attrs["rubexp_format"] == "results"
        assert set(f["table"].keys()) >= set(RESULT_COLUMNS)
        rec0 = df["record"].iloc[0]
        g = f["records"][rec0]["window_0"]
        assert "rotor_spectrum_amplitude_m" in g and "relative_orbit_m" in g
    # inputs are never modified, no temporary files are left behind
    assert _tree_hashes(run_dir) == before
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]


def test_only_whirl_computes_nothing_else(run_dir: Path) -> None:
    res = process_run(run_dir, only="whirl")
    assert res.n_failed == 0
    computed = set(res.computed)
    assert "rotor_spectrum" in computed and "whirl" in computed
    assert "relative_lines" in computed  # the whirl is the motion across the clearance
    for heavy in ("eccentricity", "runout", "features", "regime", "spectra",
                  "stator_spectrum", "relative_spectrum"):
        assert heavy not in computed, heavy
    df = pd.read_csv(run_dir / "results" / "results.csv")
    assert df["whirl_hz"].notna().all()
    assert df["stator_runout_mm"].isna().all()


def test_incremental_skip_force_and_record_reuse(run_dir: Path) -> None:
    first = process_run(run_dir)
    assert first.status == "processed"
    assert is_up_to_date(run_dir)
    again = process_run(run_dir)
    assert again.status == "skipped"
    # a new record: only it is computed, the others come from the per-record cache
    rec = sorted((run_dir / "records").glob("*.h5"))[0]
    shutil.copy(rec, rec.with_name("zzz_copy.h5"))
    third = process_run(run_dir)
    assert third.status == "processed"
    # (the fixture's 2 baselines are fewer than the 4 a Jeffcott fit needs: none is read)
    assert len(list((run_dir / "baseline").glob("*.h5"))) < 4
    assert third.computed.count("rotor_orbit") == 1
    df = pd.read_csv(run_dir / "results" / "results.csv")
    a, b = df[df["record"] == rec.name].iloc[0], df[df["record"] == "zzz_copy.h5"].iloc[0]
    assert a["whirl_hz"] == pytest.approx(b["whirl_hz"])
    forced = process_run(run_dir, force=True)
    assert forced.status == "processed"
    assert forced.computed.count("rotor_orbit") > 2
    # a changed setting is a new fingerprint: processed again, nothing reused
    changed = process_run(run_dir, settings=ProcessSettings(clearance_tolerance=0.05))
    assert changed.status == "processed"
    assert changed.computed.count("rotor_orbit") == forced.computed.count("rotor_orbit")


def _write_bad_records(records: Path, good: Path) -> dict[str, str]:
    """Corrupt copies of a good record; returns {file name: text its error must hold}."""
    bad: dict[str, str] = {}
    data = good.read_bytes()
    (records / "truncated.h5").write_bytes(data[: len(data) // 2])
    bad["truncated.h5"] = "truncated.h5"
    (records / "empty.h5").write_bytes(b"")
    bad["empty.h5"] = "empty.h5"
    p = records / "missing_channel.h5"
    shutil.copy(good, p)
    with h5py.File(p, "r+") as f:
        del f["channels/prox_y"]  # one accelerometer or no gear degrades; no orbit fails
    bad["missing_channel.h5"] = "channels/prox_y"
    p = records / "nan_burst.h5"
    shutil.copy(good, p)
    with h5py.File(p, "r+") as f:
        d = f["channels/prox_x"]
        x = d[...].astype(np.float64)
        x[100:150] = np.nan
        attrs = dict(d.attrs)
        del f["channels/prox_x"]
        nd = f.create_dataset("channels/prox_x", data=x)
        nd.attrs.update(attrs)
    bad["nan_burst.h5"] = "channels/prox_x"
    p = records / "wrong_units.h5"
    shutil.copy(good, p)
    with h5py.File(p, "r+") as f:
        f["channels/acc_x"].attrs["units"] = "mm"
    bad["wrong_units.h5"] = "channels/acc_x"
    p = records / "too_short.h5"
    shutil.copy(good, p)
    with h5py.File(p, "r+") as f:
        for name in list(f["channels"]):
            d = f["channels"][name]
            x, attrs = d[:200], dict(d.attrs)
            del f["channels"][name]
            f["channels"].create_dataset(name, data=x).attrs.update(attrs)
        if "truth" in f:
            del f["truth"]
    bad["too_short.h5"] = "too short"
    # issue 9 point 7: each of these ended the whole run with a traceback
    (records / "header_only.csv").write_text("time_s,prox_x,prox_y,acc_x,acc_y,gear\n")
    (records / "header_only.toml").write_text(
        'sample_rate_hz = 4000.0\nstator_present = true\n[units]\nprox_x = "mm"\n'
        'prox_y = "mm"\nacc_x = "g"\nacc_y = "g"\ngear = "V"\n')
    bad["header_only.csv"] = "header_only.csv"
    (records / "bogus_dtype.csv").write_text(
        "time_s,prox_x,prox_y,acc_x,acc_y,gear\n0,0,0,0,0,0\n0.00025,0,0,0,0,0\n")
    (records / "bogus_dtype.toml").write_text(
        'sample_rate_hz = 4000.0\nstator_present = true\n[units]\nprox_x = "mm"\n'
        'prox_y = "mm"\nacc_x = "g"\nacc_y = "g"\ngear = "V"\n[dtype]\nprox_x = 7\n')
    bad["bogus_dtype.csv"] = "bogus_dtype"
    (records / "broken_link.h5").symlink_to(records.parent / "no_such_target.h5")
    bad["broken_link.h5"] = "broken_link.h5"
    return bad


def test_bad_records_are_reported_and_skipped(run_dir: Path) -> None:
    records = run_dir / "records"
    good_files = sorted(p.name for p in records.glob("*.h5"))
    bad = _write_bad_records(records, records / good_files[-1])
    before = _tree_hashes(run_dir)
    res = process_run(run_dir)
    assert res.status == "processed"
    assert res.n_failed == len(bad)
    msgs = {Path(src).name: msg for src, msg in res.failures}
    assert set(msgs) == set(bad)
    for name, needle in bad.items():
        assert Path(name).stem in msgs[name] and needle in msgs[name], msgs[name]
    df = pd.read_csv(run_dir / "results" / "results.csv")
    assert sorted(df["record"]) == good_files  # every good record processed
    assert _tree_hashes(run_dir) == before  # bad inputs are not touched either
    # a record linked from outside the run directory is read like any other
    outside = run_dir.parent / "elsewhere.h5"
    shutil.copy(records / good_files[0], outside)
    (records / "zz_linked.h5").symlink_to(outside)
    res = process_run(run_dir)
    assert res.status == "processed" and res.n_failed == len(bad)
    assert "zz_linked.h5" in set(res.table["record"])
    # the CLI says so with exit code 1 and one line per failure
    r = CliRunner().invoke(main, ["process", str(run_dir), "--no-report", "-q", "--force"])
    assert r.exit_code == 1
    assert sum("failed:" in line for line in r.output.splitlines()) == len(bad)


def test_cli_exit_codes(run_dir: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    ok = runner.invoke(main, ["process", str(run_dir), "--no-report"])
    assert ok.exit_code == 0, ok.output
    assert "backward" in ok.output or "rub" in ok.output  # the summary table
    assert runner.invoke(main, ["process", str(tmp_path / "nope")]).exit_code == 2
    r = runner.invoke(main, ["process", str(run_dir), "--only", "vibes"])
    assert r.exit_code == 2 and "only" in r.output
    r = runner.invoke(main, ["process", str(run_dir), "--set", "contact_margn=0.1"])
    assert r.exit_code == 2 and "contact_margn" in r.output
    out = tmp_path / "elsewhere"
    r = runner.invoke(main, ["process", str(run_dir), "--out", str(out), "--only", "speed,whirl",
                             "-q"])
    assert r.exit_code == 0 and (out / "results.csv").exists()


def test_bad_rig_fails_the_run_not_the_process(run_dir: Path) -> None:
    (run_dir / "rig.toml").write_text((run_dir / "rig.toml").read_text()
                                      .replace("mass_kg = 0.526", "mass_kg = -1.0"))
    res = process_run(run_dir)
    assert res.status == "failed"
    assert "rig.toml" in res.message and "rotor.mass_kg" in res.message


def test_unusable_gear_falls_back_to_the_orbit(run_dir: Path) -> None:
    from rubexp.signal.filters import lowpass_zero_phase

    rec = sorted((run_dir / "records").glob("*.h5"))[-1]
    with h5py.File(rec, "r+") as f:
        fs = float(f.attrs["sample_rate_hz"])
        d = f["channels/gear"]
        attrs = dict(d.attrs)
        x = d[...].astype(float) * attrs.get("scale", 1.0) + attrs.get("offset", 0.0)
        y = lowpass_zero_phase(x, fs, 100.0, 4)  # the gear channel wrongly low-passed
        del f["channels/gear"]
        f.create_dataset("channels/gear", data=y).attrs.update({"units": "V"})
    res = process_run(run_dir, only="speed")
    assert res.n_failed == 0
    df = pd.read_csv(run_dir / "results" / "results.csv").set_index("record")
    row = df.loc[rec.name]
    assert bool(row["flag_gear_unusable"]) and row["speed_source"] == "orbit_1x"
    assert "low-pass" in row["gear_reason"] or "aliased" in row["gear_reason"]
    assert row["speed_hz"] == pytest.approx(row["nominal_speed_hz"], rel=5e-3)


def test_clipped_record_is_flagged_and_not_trusted(run_dir: Path) -> None:
    rec = sorted((run_dir / "records").glob("*.h5"))[-1]
    with h5py.File(rec, "r+") as f:
        d = f["channels/prox_x"]
        x = d[...].astype(np.int64)
        top = int(np.quantile(x, 0.9))
        d[...] = np.where(x > top, 32767, x).astype(np.int16)  # an overloaded ADC
    res = process_run(run_dir)
    assert res.n_failed == 0
    df = pd.read_csv(run_dir / "results" / "results.csv", keep_default_na=False)
    row = df[df["record"] == rec.name].iloc[0]
    assert row["flag_clipped"] in (True, "True")
    assert "channels/prox_x" in row["quality"] and "clipped" not in row["record"]
    assert float(row["confidence"]) <= 0.5
    others = df[df["record"] != rec.name]
    assert not others["flag_clipped"].astype(str).eq("True").any()


@pytest.mark.slow
def test_report_keeps_the_run_settings(run_dir: Path) -> None:
    """process_run(report=True) with non-default settings: the report draws from that run and
    does not reprocess it with the defaults (which would overwrite its results)."""
    res = process_run(run_dir, settings=ProcessSettings(clearance_tolerance=0.05), report=True)
    assert res.status == "processed"
    prov = json.loads((run_dir / "results" / "provenance.json").read_text())
    assert prov["settings"]["clearance_tolerance"] == 0.05
    assert (run_dir / "results" / "report" / "summary.html").is_file()


def test_results_and_caches_made_by_other_code_are_not_reused(
        run_dir: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A checkout changes its code without changing its version: what the old code made is
    stale (the reason says "code"), and no record is taken from the per-record cache."""
    import rubexp._source

    first = process_run(run_dir, only="whirl")
    assert first.status == "processed"
    assert process_run(run_dir, only="whirl").status == "skipped"
    assert is_up_to_date(run_dir, only="whirl")
    monkeypatch.setattr(rubexp._source, "source_digest", lambda: "other code")
    assert not is_up_to_date(run_dir, only="whirl")
    again = process_run(run_dir, only="whirl")
    assert again.status == "processed" and again.n_cached == 0
    prov = json.loads((run_dir / "results" / "provenance.json").read_text())
    assert prov["fingerprint_parts"]["code"] == "other code"
    # the same code again: fresh, and its records cached
    assert process_run(run_dir, only="whirl").status == "skipped"

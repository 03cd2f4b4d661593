"""Bring your own data (issue 27): a lab's files, units and mistakes, without the CLI.

Each test names the bullet of the issue it covers; each failed before the change (the units
were refused, the channel names fixed, only the first error reported, ...).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rubexp import io
from rubexp._validate import RecordError, RigError
from rubexp.io.guide import format_guide, rig_template
from rubexp.io.preflight import check_run
from rubexp.record import Record
from rubexp.rig import bundled_rig, load_rig, rig_to_toml
from rubexp.sensors import parse_sensitivity, resolve_channel

ROOT = Path(__file__).resolve().parents[2]
N = 400
FS = 2000.0


def _rec(stator: bool = True) -> Record:
    t = np.arange(N) / FS
    ch = {"prox_x": 0.1 * np.cos(2 * np.pi * 10 * t), "prox_y": 0.1 * np.sin(2 * np.pi * 10 * t),
          "gear": 5.0 * (np.sin(2 * np.pi * 600 * t) > 0)}
    units = {"prox_x": "mm", "prox_y": "mm", "gear": "V"}
    if stator:
        ch |= {"acc_x": np.cos(2 * np.pi * 10 * t), "acc_y": np.sin(2 * np.pi * 10 * t)}
        units |= {"acc_x": "g", "acc_y": "g"}
    return Record.from_arrays(ch, units, FS, stator_present=stator)


def _run(tmp_path: Path, rig_extra: str = "") -> Path:
    run = tmp_path / "run"
    (run / "records").mkdir(parents=True)
    (run / "rig.toml").write_text(rig_to_toml(bundled_rig("choi1994-case1")) + rig_extra)
    return run


# --- "all mistakes at once, fast": every error of a file, did you mean --------------------
def test_rig_toml_lists_every_error_with_did_you_mean(tmp_path: Path) -> None:
    text = rig_to_toml(bundled_rig("choi1994-case1"))
    text = (text.replace("natural_frequency_hz = 11.7", "natual_frequency_hz = 11.7")
            .replace("radial_mm", "radial_mn").replace("[contact]", "[contakt]")
            .replace("loss_factor = 0.08", "loss_factor = -1.0"))
    text += '\n[units]\nprox_x = "V"\n\n[channels]\nprox_z = "DX1"\n'
    path = tmp_path / "rig.toml"
    path.write_text(text)
    with pytest.raises(RigError) as info:
        load_rig(path)
    fields = [e.field for e in info.value.errors]
    assert set(fields) == {"rotor.natual_frequency_hz", "clearance.radial_mn", "contakt",
                           "stator.loss_factor", "units.prox_x", "channels.prox_z"}, fields
    msg = str(info.value)
    assert len(msg.splitlines()) == len(fields)  # one line each, each naming the file
    assert all(line.startswith(str(path)) for line in msg.splitlines())
    assert "did you mean 'natural_frequency_hz'?" in msg and "did you mean 'radial_mm'?" in msg
    assert "did you mean 'contact'?" in msg and "did you mean 'prox_" in msg
    assert "sensitivity" in msg  # the volt channel names the key to add
    # the typo's key is not reported missing a second time
    assert "rotor.natural_frequency_hz: missing" not in msg


def test_check_run_lists_rig_and_folder_sidecar_errors_without_reading_records(
        tmp_path: Path) -> None:
    run = _run(tmp_path, '\n[units]\nacc_x = "g"\n')
    (run / "rig.toml").write_text((run / "rig.toml").read_text().replace("teeth", "teath"))
    (run / "records" / "sidecar.toml").write_text(
        'sample_rate = 2000.0\n[units]\nprox_x = "milz"\nprox_y = "V"\n')
    (run / "records" / "junk.h5").write_bytes(b"not a record")  # never opened
    with pytest.raises(RubexpErrorLike) as info:
        check_run(run)
    fields = {(Path(e.source or "").name, e.field) for e in info.value.errors}
    assert fields == {("rig.toml", "gear.teath"), ("sidecar.toml", "sample_rate"),
                      ("sidecar.toml", "channels/prox_x.units"),
                      ("sidecar.toml", "channels/prox_y.units")}, fields
    text = str(info.value)
    assert "did you mean 'sample_rate_hz'?" in text and "did you mean 'mil'?" in text


RubexpErrorLike = (RigError, RecordError)


# --- "channel names are fixed ... every CSV needs its own sidecar" --------------------------
def test_folder_sidecar_and_rig_channel_map(tmp_path: Path) -> None:
    run = _run(tmp_path, '\n[channels]\nprox_x = "DX1"\nprox_y = "DY1"\ngear = "TACH"\n'
                         'acc_x = "AX"\nacc_y = "AY"\n')
    rec = _rec()
    for i in range(3):
        p = run / "records" / f"r{i}.csv"
        io.write(rec, p)
        p.with_suffix(".toml").unlink()
        text = p.read_text().replace("prox_x", "DX1").replace("prox_y", "DY1")
        text = text.replace("gear", "TACH").replace("acc_x", "AX").replace("acc_y", "AY")
        p.write_text(text)
    (run / "records" / "sidecar.toml").write_text(
        f'sample_rate_hz = {FS}\n[units]\nprox_x = "mm"\nprox_y = "mm"\nacc_x = "g"\n'
        'acc_y = "g"\ngear = "V"\n')
    (run / "records" / "r1.toml").write_text("nominal_speed_hz = 10.0\n")  # overrides a key
    got = io.read_run(run)
    assert not got.failures, got.failures
    assert len(got.records) == 3 and got.records[0].nominal_speed_hz == 10.0
    for r in got.records:
        assert r.stator_present  # records/: stator in place by default
        np.testing.assert_array_equal(r.si("prox_y"), rec.si("prox_y"))
        np.testing.assert_array_equal(r.si("acc_x"), rec.si("acc_x"))


# --- "units um/µm, mil/mils and V with a sensitivity are refused" ---------------------------
@pytest.mark.parametrize(("unit", "factor_m"), [
    ("um", 1e-6), ("µm", 1e-6), ("μm", 1e-6), ("mil", 25.4e-6), ("mils", 25.4e-6),
    ("mm", 1e-3), ("m", 1.0)])
def test_displacement_units_in_a_sidecar(tmp_path: Path, unit: str, factor_m: float) -> None:
    path = io.write(_rec(), tmp_path / "r.csv")
    side = path.with_suffix(".toml")
    side.write_text(side.read_text().replace('prox_x = "mm"', f'prox_x = "{unit}"', 1))
    got = io.read(path)
    # stored * factor, to the rounding of the (at most three) multiplications either side,
    # each within half an ulp, 1.11e-16: 4 of them bound it
    np.testing.assert_allclose(got.si("prox_x"), _rec().data("prox_x") * factor_m,
                               rtol=4 * 1.11e-16)


def test_volt_channel_needs_a_sensitivity_naming_the_key(tmp_path: Path) -> None:
    path = io.write(_rec(), tmp_path / "r.csv")
    side = path.with_suffix(".toml")
    side.write_text(side.read_text().replace('acc_y = "g"', 'acc_y = "V"', 1))
    with pytest.raises(RecordError) as info:
        io.read(path)
    assert "sensitivity" in str(info.value) and "acc_y" in str(info.value)
    rig = load_rig(_run(tmp_path, '\n[sensitivity]\nacc_y = "100 mV/g"\n'))
    got = io.read(path, sensors=rig.sensors)
    # 1 V at 100 mV/g is 10 g
    np.testing.assert_allclose(got.si("acc_y"), _rec().data("acc_y") * 10 * 9.80665,
                               rtol=1e-15)


@settings(max_examples=60, deadline=None)
@given(value=st.floats(0.01, 1e4), unit=st.sampled_from(["mil", "um", "mm", "in"]),
       volt=st.sampled_from(["V", "mV"]))
def test_sensitivity_round_trip(value: float, unit: str, volt: str) -> None:
    """Stored volts through '<value> <volt>/<unit>' give value-per-unit back: one volt is
    1/value of the unit (the law of a sensitivity, in any unit spelling)."""
    sens = parse_sensitivity(f"{value!r} {volt}/{unit}", "displacement")
    canon, scale, offset = resolve_channel("prox_x", volt, 1.0, 0.0, sens,
                                           sensitivity_key="k")
    si_per_unit = {"mil": 25.4e-6, "um": 1e-6, "mm": 1e-3, "in": 25.4e-3}[unit]
    assert canon == "m" and offset == 0.0
    assert scale == pytest.approx(si_per_unit / value, rel=1e-12)


def test_sensitivity_text_errors() -> None:
    for bad in ("200 mV", "fast", "-3 V/mm", "200 mV/furlong"):
        with pytest.raises(ValueError):
            parse_sensitivity(bad, "displacement")
    assert parse_sensitivity("7.87 V/mm", "displacement").volts_per_si == pytest.approx(7870)


# --- "one missing accelerometer refuses the record; no gear column is refused" --------------
def test_one_accelerometer_and_no_gear_open(tmp_path: Path) -> None:
    rec = _rec()
    path = io.write(rec, tmp_path / "r.h5")
    import h5py

    with h5py.File(path, "r+") as f:
        del f["channels/acc_y"]
        del f["channels/gear"]
    got = io.read(path)
    assert set(got.channels) == {"prox_x", "prox_y", "acc_x"}


# --- "the input format is not documented" -----------------------------------------------------
def test_format_guide_is_the_generated_one() -> None:
    checked_in = (ROOT / "docs" / "formats.md").read_text(encoding="utf-8")
    assert checked_in == format_guide(), "run: python -m rubexp.io.guide > docs/formats.md"
    for key in ("rotor.natural_frequency_hz", "clearance.radial_mm", "acquisition.spin",
                "[channels]", "[sensitivity]", "sidecar.toml", "mils"):
        assert key in checked_in
    assert "docs/formats.md" in (ROOT / "README.md").read_text(encoding="utf-8")


def test_rig_template_lists_every_missing_key_and_fills_a_rig(tmp_path: Path) -> None:
    path = tmp_path / "rig.toml"
    path.write_text(rig_template())
    with pytest.raises(RigError) as info:
        load_rig(path)
    assert len(info.value.errors) == 12  # name and the 11 required keys, at once
    rig = bundled_rig("choi1994-case2")
    path.write_text(rig_template(rig))
    assert load_rig(path) == rig


def test_rig_units_and_sensitivity_apply_to_hdf5(tmp_path: Path) -> None:
    import h5py

    run = _run(tmp_path, '\n[sensitivity]\nacc_x = "500 mV/g"\n[units]\nprox_y = "mm"\n')
    path = io.write(_rec(), run / "records" / "r.h5")
    with h5py.File(path, "r+") as f:
        f["channels/acc_x"].attrs["units"] = "V"
    got = io.read_run(run)
    assert not got.failures, got.failures
    np.testing.assert_allclose(got.records[0].si("acc_x"), _rec().data("acc_x") * 2 * 9.80665,
                               rtol=1e-15)  # 1 V at 500 mV/g is 2 g
    with h5py.File(path, "r+") as f:
        f["channels/prox_y"].attrs["units"] = "um"  # says otherwise than rig.toml
    (fail,) = io.read_run(run).failures
    assert fail[1].field == "channels/prox_y.units" and "rig.toml" in str(fail[1])

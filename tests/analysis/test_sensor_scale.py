"""Sensor scales from the physics of rolling (rubexp.analysis.sensor_scale).

The run under test is the small simulated case-1 run, written as a DAQ in volts would write it
(proximeters at 7.87 V/mm, accelerometers at 100 mV/g) with its sidecar claiming ``um`` and
``g`` and no ``[scale]``: every proximeter number is then 1/127 of the true motion in um, every
accelerometer one 1/10 in g. Its rolling windows (at 12 Hz, whirling at -(a/C) Omega) must name
both pairs, their factors to 2 % (the estimates on the calibrated run lie within 0.2 % of 1:
the contact's deflection and the model's loss factors) and the keys to add; the same run in
its calibrated HDF5 must name none.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rubexp import io
from rubexp.analysis.sensor_scale import (
    SCALE_LIMIT,
    ScaleFinding,
    rolling_scales,
    scale_advice,
    scale_findings,
    scale_warnings,
)
from rubexp.rig import load_rig
from rubexp.sensors import SensorMap, sensor_map_from_tables

PROX_V_PER_MM, ACC_V_PER_G = 7.87, 0.1
ONLY = ["speed", "whirl", "runout", "regime"]


def _volts_run(src: Path, root: Path) -> Path:
    """``src`` as volts CSVs whose sidecars claim um and g, with no [scale]."""
    run = io.read_run(src)
    for folder, recs in (("records", run.records), ("baseline", run.baseline)):
        (root / folder).mkdir(parents=True)
        for rec in recs:
            cols = {"time_s": rec.time_s,
                    "prox_x": rec.si("prox_x") * 1e3 * PROX_V_PER_MM,
                    "prox_y": rec.si("prox_y") * 1e3 * PROX_V_PER_MM}
            if rec.stator_present:
                cols["acc_x"] = rec.si("acc_x") / 9.80665 * ACC_V_PER_G
                cols["acc_y"] = rec.si("acc_y") / 9.80665 * ACC_V_PER_G
            cols["gear"] = rec.si("gear")
            path = root / folder / (Path(rec.source).stem + ".csv")
            pd.DataFrame(cols).to_csv(path, index=False)
            path.with_suffix(".toml").write_text(
                f"nominal_speed_hz = {rec.nominal_speed_hz!r}\n")
        (root / folder / "sidecar.toml").write_text(
            f"sample_rate_hz = {recs[0].sample_rate_hz!r}\n[units]\nprox_x = \"um\"\n"
            "prox_y = \"um\"\nacc_x = \"g\"\nacc_y = \"g\"\ngear = \"V\"\n")
    shutil.copy(src / "rig.toml", root / "rig.toml")
    return root


@pytest.fixture(scope="module")
def volts_results(case1_run_dir: Path, tmp_path_factory: pytest.TempPathFactory):  # noqa: ANN201
    import rubexp

    root = _volts_run(case1_run_dir, tmp_path_factory.mktemp("volts") / "run")
    return rubexp.process_run(root, only=ONLY, jobs=1, report=False)


def test_volts_without_a_scale_name_the_keys_to_add(volts_results) -> None:  # noqa: ANN001
    res = volts_results
    assert res.ok, res.message
    found = {e["pair"]: e["factor"] for e in res.run_level["sensor_scale"]}
    # the volts read as um: 7.87 V/mm = 0.00787 V/um; as g: 0.1 V/g
    assert found["proximeters"] == pytest.approx(PROX_V_PER_MM * 1e-3, rel=0.02)
    assert found["accelerometers"] == pytest.approx(ACC_V_PER_G, rel=0.02)
    texts = [w for _, w in res.warnings]
    assert texts[0].startswith("SENSOR SCALE: prox_x, prox_y")  # first, where people look
    assert any('[sensitivity] prox_x = "7.87 V/mm"' in t for t in texts), texts[:2]
    assert any('[sensitivity] acc_x = "100 mV/g"' in t for t in texts), texts[:2]
    assert all("no [units] or [sensitivity]" in t for t in texts if "SENSOR SCALE" in t)
    # the verdict's check: no window of a run read at a multiple of its motion is trusted
    table = res.table
    assert table["flag_sensor_scale_off"].all()
    assert (table["confidence"] == 0.0).all()
    log = res.decision_log
    assert set(log.loc[log["check"] == "sensor_scale", "outcome"]) == {"flag"}
    from rubexp.report.summary import make_report

    page = Path(make_report(res, ["whirl"]).summary_html or "").read_text(encoding="utf-8")
    assert ("<div class='fail' id='sensor-scale'><b>Sensor scale wrong</b>: prox_x, prox_y "
            f"read {found['proximeters']:.3g} x") in page  # at the top of the summary, in red


def test_calibrated_run_names_no_scale(case1_run_dir: Path, tmp_path: Path) -> None:
    import rubexp

    res = rubexp.process_run(case1_run_dir, out_dir=tmp_path / "out", only=ONLY, jobs=1,
                             report=False)
    assert res.ok
    assert "sensor_scale" not in res.run_level
    assert not res.table["flag_sensor_scale_off"].any()
    assert not any("SENSOR SCALE" in w for _, w in res.warnings)
    rig = load_rig(case1_run_dir)
    prox, acc, _ = rolling_scales(res.table.to_dict("records"), rig, 0.0206)
    assert len(prox) >= 2 and len(acc) >= 2  # the check had windows to judge
    np.testing.assert_allclose(prox + acc, 1.0, atol=0.02)


_ROW = {"record": "r", "speed_hz": 4.5, "rotor_free_line_hz": -13.911,
        "rotor_free_line_sigma_hz": 1e-4, "rotor_free_line_mm": 1.1536,
        "stator_sense_hz": -13.911, "stator_same_sense_mm": 0.119, "t_start_s": 0.0,
        "t_end_s": 2.0}


@pytest.mark.parametrize("kp,ka", [(1.0, 1.0), (25.4, 1.0), (1.0, 1 / 9.80665), (1e-3, 10.0)])
def test_each_pair_scaled_alone(kp: float, ka: float) -> None:
    """A factor on one pair moves that pair's estimate by it and not the other's."""
    rig = load_rig("choi1994-case1")
    row = {**_ROW, "rotor_free_line_mm": _ROW["rotor_free_line_mm"] * kp,
           "stator_same_sense_mm": _ROW["stator_same_sense_mm"] * ka}
    prox, acc, _ = rolling_scales([row], rig, 0.0206)
    assert prox[0] == pytest.approx(kp, rel=0.01) and acc[0] == pytest.approx(ka, rel=0.01)
    found = {f.pair for f in scale_findings([row, row], rig, 0.0206)}
    assert found == ({"proximeters"} if abs(np.log(kp)) > np.log(SCALE_LIMIT) else set()) | (
        {"accelerometers"} if abs(np.log(ka)) > np.log(SCALE_LIMIT) else set())


def test_no_rolling_whirl_judges_nothing() -> None:
    rig = load_rig("choi1994-case1")
    row = {**_ROW, "rotor_free_line_hz": -12.0, "stator_sense_hz": -12.0,
           "rotor_free_line_mm": 1e-3}  # a whirl off -(a/C) Omega: no rolling, no judgement
    assert rolling_scales([row], rig, 0.0206) == ([], [], [])


def test_advice_names_what_rig_toml_declares() -> None:
    f = ScaleFinding("proximeters", 0.1, "evidence")
    errors: list = []
    declared = sensor_map_from_tables(
        {"units": {"prox_x": "V", "prox_y": "V"},
         "sensitivity": {"prox_x": "200 mV/mil", "prox_y": "200 mV/mil"}}, "rig.toml", errors)
    assert not errors
    assert 'check [sensitivity] prox_x = "200 mV/mil"' in scale_advice(
        f, declared, {"prox_x": ("m", 1.0)})
    assert "check the records' [scale] prox_x = 0.5" in scale_advice(
        f, SensorMap(), {"prox_x": ("mm", 0.5)})
    # mm read as um: the factor is the unit's ratio, named beside the volts
    text = scale_advice(ScaleFinding("proximeters", 1e-3, "e"), SensorMap(),
                        {"prox_x": ("um", 1.0)})
    assert '[units] prox_x = "V"' in text and 'or the files hold mm, not um' in text


class _Rec:
    def __init__(self, **units: str) -> None:
        from rubexp.record import ChannelInfo

        self.channels = {c: ChannelInfo(c, u) for c, u in units.items()}


def test_misjudged_windows_without_a_measured_scale_name_the_keys() -> None:
    """No rolling window and no eccentricity in rig.toml: nothing measures a scale, so
    windows flagged as moving as only a misjudged contact does get the keys to check."""
    import dataclasses

    rig = dataclasses.replace(load_rig("choi1994-case1"), eccentricity_m=None)
    rows = [{**_ROW, "rotor_free_line_hz": -12.0, "stator_sense_hz": -12.0}]
    recs = [_Rec(prox_x="um", prox_y="um", acc_x="g", acc_y="g", gear="V")]
    texts, entries = scale_warnings(rows, rig, 0.0206, recs, None, n_misjudged=5)
    assert entries == [] and len(texts) == 1
    assert texts[0].startswith("5 window(s) move as only a misjudged contact")
    assert '[units] prox_x = "V" with [sensitivity] prox_x = "200 mV/mil"' in texts[0]
    assert "prox_x as um" in texts[0] and "acc_x as g" in texts[0]
    assert scale_warnings(rows, rig, 0.0206, recs, None, n_misjudged=0) == ([], [])
    # the scales measured (two rolling windows at 1.0): no hint, whatever was flagged
    assert scale_warnings([_ROW, _ROW], rig, 0.0206, recs, None, n_misjudged=5) == ([], [])
    # declared in rig.toml: nothing to point at
    errors: list = []
    declared = sensor_map_from_tables(
        {"units": {c: u for c, u in (("prox_x", "mm"), ("prox_y", "mm"), ("acc_x", "g"),
                                     ("acc_y", "g"))}}, "rig.toml", errors)
    assert not errors
    rig2 = dataclasses.replace(rig, sensors=declared)
    assert scale_warnings(rows, rig2, 0.0206, recs, None, n_misjudged=5) == ([], [])

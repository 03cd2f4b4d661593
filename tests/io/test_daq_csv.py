"""A lab's own CSV files, as docs/formats.md tells a user to describe them, against HDF5.

The same simulated run is written twice: as rubexp writes it (HDF5, the record format's names
and units) and as another DAQ would (its own column names ``Time``, ``DX1`` ..., the x probe in
micrometres, the y probe in mils, one accelerometer in volts through a 100 mV/g sensitivity,
one folder ``sidecar.toml`` and a per-file ``.toml`` with the nominal speed only). Processed,
both give the same table: the conversions are exact definitions (1 mil = 25.4 um, 1 g =
9.80665 m/s^2), so the two differ only by the rounding of one multiplication per sample
(relative 1e-16), which the analysis amplifies by no more than its conditioning: 1e-9
relative is four orders of magnitude above that and six below any physical difference.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rubexp import io
from rubexp.record import Record

SENS_V_PER_G = 0.1  # 100 mV/g


def _daq_csv(rec: Record, path: Path) -> None:
    """``rec`` as a DAQ's CSV: its own names and units (see the module notes)."""
    cols = {"Time": rec.time_s,
            "DX1": rec.data("prox_x") * 1000.0,                    # mm -> um
            "DY1": rec.data("prox_y") / 0.0254}                    # mm -> mil
    if rec.stator_present:
        cols["AX"] = rec.data("acc_x") * SENS_V_PER_G              # g -> V
        cols["AY"] = rec.data("acc_y")                             # g
    cols["TACH"] = rec.data("gear")                                # V
    pd.DataFrame(cols).to_csv(path, index=False)
    own = [f"nominal_speed_hz = {rec.nominal_speed_hz!r}"]
    own += [f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"'
            for k, v in rec.extra.items()]
    path.with_suffix(".toml").write_text("\n".join(own) + "\n")


RIG_TABLES = """
[channels]
time_s = "Time"
prox_x = "DX1"
prox_y = "DY1"
acc_x = "AX"
acc_y = "AY"
gear = "TACH"

[units]
prox_x = "um"
prox_y = "mils"
acc_x = "V"
acc_y = "g"
gear = "V"

[sensitivity]
acc_x = "100 mV/g"
"""


@pytest.fixture(scope="module")
def daq_run(case1_run_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("daq") / "run"
    for folder in ("records", "baseline"):
        (root / folder).mkdir(parents=True)
        recs = list(io.read_run(case1_run_dir).records if folder == "records"
                    else io.read_run(case1_run_dir).baseline)
        for rec in recs:
            _daq_csv(rec, root / folder / (Path(rec.source).stem + ".csv"))
        fs = {r.sample_rate_hz for r in recs}
        assert len(fs) == 1
        (root / folder / "sidecar.toml").write_text(f"sample_rate_hz = {fs.pop()!r}\n")
    shutil.copy(case1_run_dir / "rig.toml", root / "rig.toml")
    with open(root / "rig.toml", "a", encoding="utf-8") as f:
        f.write(RIG_TABLES)
    return root


def test_daq_channels_read_as_the_record_format(daq_run: Path, case1_run_dir: Path) -> None:
    a, b = io.read_run(case1_run_dir), io.read_run(daq_run)
    assert not b.failures
    assert [Path(r.source).stem for r in a.records] == [Path(r.source).stem for r in b.records]
    for ra, rb in zip(a.records + a.baseline, b.records + b.baseline, strict=True):
        assert rb.stator_present == ra.stator_present  # from the folder, records/ or baseline/
        for c in ra.channels:
            np.testing.assert_allclose(rb.si(c), ra.si(c), rtol=1e-12,
                                       atol=1e-12 * np.abs(ra.si(c)).max())


def test_daq_csv_processes_as_hdf5(daq_run: Path, case1_run_dir: Path,
                                   tmp_path: Path) -> None:
    import rubexp

    only = ["speed", "whirl", "runout", "regime"]
    ref = rubexp.process_run(case1_run_dir, out_dir=tmp_path / "h5", only=only, jobs=1,
                             report=False)
    got = rubexp.process_run(daq_run, out_dir=tmp_path / "csv", only=only, jobs=1,
                             report=False)
    assert ref.ok and got.ok, (ref.message, got.message, got.failures)
    ta, tb = ref.table, got.table
    assert list(ta.columns) == list(tb.columns) and len(ta) == len(tb) > 0
    for c in ta.columns:
        if c == "record":
            continue
        if pd.api.types.is_float_dtype(ta[c]):
            np.testing.assert_allclose(tb[c].to_numpy(float), ta[c].to_numpy(float),
                                       rtol=1e-9, atol=1e-12, equal_nan=True, err_msg=c)
        else:
            assert tb[c].tolist() == ta[c].tolist(), c

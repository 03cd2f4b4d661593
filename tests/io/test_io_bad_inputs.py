"""The corpus of bad inputs: each gives a RecordError naming the file and the field at fault.

Files are generated in each test's tmp dir (never committed binaries). Metadata problems are
refused when the record is opened; sample problems (NaN bursts, unparsable cells) when the
samples are read, or as QualityFlags from ``validate``.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
import scipy.io
from io_samples import (
    FS_HZ,
    OPEN_FAILURES,
    bad_empty_file,
    bad_truncated_h5,
    counts_record,
    float_record,
    nan_burst_h5,
)

from rubexp import io
from rubexp._validate import RecordError


def assert_names(exc: RecordError, path: Path, field: str) -> None:
    """The message names the file and the field, and the error carries both."""
    assert exc.source == str(path)
    assert exc.field == field
    assert str(path) in str(exc) and field in str(exc)


@pytest.mark.parametrize("case", sorted(OPEN_FAILURES))
def test_corpus_refused_at_open(tmp_path: Path, case: str) -> None:
    path, field = OPEN_FAILURES[case](tmp_path)
    with pytest.raises(RecordError) as info:
        io.read(path)
    assert_names(info.value, path, field)


@pytest.mark.parametrize("fraction", [0.05, 0.3, 0.6, 0.9, 0.999])
def test_truncated_hdf5_anywhere(tmp_path: Path, fraction: float) -> None:
    """Whatever the cut, a truncated HDF5 record is refused at open (never reads zeros)."""
    path, _ = bad_truncated_h5(tmp_path, fraction)
    with pytest.raises(RecordError) as info:
        io.read(path)
    assert info.value.source == str(path)
    assert info.value.field == "file" or info.value.field.startswith("channels/")


def test_truncated_chunk_caught_by_storage_check(tmp_path: Path) -> None:
    """A file whose last chunk was never written (an interrupted writer) is incomplete."""
    path = tmp_path / "incomplete.h5"
    io.write(float_record(n=200_000, truth=False), path)
    with h5py.File(path, "r+") as f:  # recreate gear with only its first chunk written
        attrs = dict(f["channels/gear"].attrs)
        del f["channels/gear"]
        ds = f.create_dataset("channels/gear", shape=(200_000,), dtype="f8", chunks=(65536,))
        ds[:65536] = 1.0
        ds.attrs.update(attrs)
    with pytest.raises(RecordError) as info:
        io.read(path)
    assert_names(info.value, path, "channels/gear")
    assert "1 of 4 chunks" in str(info.value)


@pytest.mark.parametrize("name", ["empty.h5", "empty.csv", "empty.mat", "empty.tdms"])
def test_empty_files(tmp_path: Path, name: str) -> None:
    path, field = bad_empty_file(tmp_path, name)
    with pytest.raises(RecordError, match="empty file") as info:
        io.read(path)
    assert_names(info.value, path, field)


def test_nan_burst_named_when_samples_are_read(tmp_path: Path) -> None:
    path, field = nan_burst_h5(tmp_path)
    rec = io.read(path)  # lazy: metadata is fine
    rec.data("prox_x")  # other channels read fine
    with pytest.raises(RecordError, match=r"50 non-finite samples.*first at sample 100") as info:
        rec.data("acc_x")
    assert_names(info.value, path, field)
    flags = io.validate(rec)
    assert [(f.field, f.kind, f.first_sample, f.n_samples) for f in flags] == [
        ("channels/acc_x", "non_finite", 100, 50)]
    assert flags[0].source == str(path)


def _h5(tmp_path: Path, edit, name: str = "r.h5") -> Path:  # noqa: ANN001
    path = io.write(counts_record(truth=False), tmp_path / name)
    with h5py.File(path, "r+") as f:
        edit(f)
    return path


@pytest.mark.parametrize(("edit", "field", "match"), [
    (lambda f: f.attrs.__delitem__("sample_rate_hz"), "sample_rate_hz", "missing"),
    (lambda f: f.attrs.__setitem__("sample_rate_hz", -5.0), "sample_rate_hz", "> 0"),
    (lambda f: f.attrs.__setitem__("sample_rate_hz", np.nan), "sample_rate_hz", "finite"),
    (lambda f: f.attrs.__setitem__("sample_rate_hz", "fast"), "sample_rate_hz", "str"),
    (lambda f: f.attrs.__delitem__("stator_present"), "stator_present", "missing"),
    (lambda f: f.attrs.__setitem__("stator_present", 3), "stator_present", "3"),
    (lambda f: f.attrs.__setitem__("rubexp_format", "results"), "rubexp_format", "results"),
    (lambda f: f.attrs.__setitem__("format_version", 2), "format_version", "unsupported"),
    (lambda f: f.attrs.__setitem__("start_time", "yesterday"), "start_time", "ISO 8601"),
    (lambda f: f.attrs.__setitem__("nominal_speed_hz", -1.0), "nominal_speed_hz", ">= 0"),
    (lambda f: f["channels/gear"].attrs.__delitem__("units"), "channels/gear.units",
     "missing"),
    (lambda f: f["channels/prox_y"].attrs.__setitem__("scale", 0.0), "channels/prox_y.scale",
     "not be 0"),
    (lambda f: f["channels/prox_y"].attrs.__setitem__("offset", "x"),
     "channels/prox_y.offset", "str"),
    (lambda f: f.__delitem__("channels"), "channels", "missing group"),
    (lambda f: (f["channels"].__delitem__("gear"),
                f["channels"].create_dataset("gear", data=np.zeros(10)),
                f["channels/gear"].attrs.__setitem__("units", "V")),
     "channels/gear", "10 samples"),
    (lambda f: (f["channels"].__delitem__("gear"),
                f["channels"].create_dataset("gear", data=np.zeros((3000, 2))),
                f["channels/gear"].attrs.__setitem__("units", "V")),
     "channels/gear", "one dimension"),
    (lambda f: (f["channels"].__delitem__("gear"),
                f["channels"].create_dataset("gear", data=np.array(["a"] * 3000, "S1")),
                f["channels/gear"].attrs.__setitem__("units", "V")),
     "channels/gear", "real dtype"),
    (lambda f: (f["channels"].create_dataset("prox_z", data=np.zeros(3000)),),
     "channels/prox_z", "unknown channel"),
])
def test_hdf5_metadata_errors(tmp_path: Path, edit, field: str, match: str) -> None:  # noqa: ANN001
    path = _h5(tmp_path, edit)
    with pytest.raises(RecordError, match=match) as info:
        io.read(path)
    assert_names(info.value, path, field)


def test_garbage_with_record_extension(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    for name in ("junk.h5", "junk.mat"):
        path = tmp_path / name
        path.write_bytes(rng.bytes(4096))
        with pytest.raises(RecordError) as info:
            io.read(path)
        assert info.value.source == str(path) and info.value.field == "file"
    path = tmp_path / "junk.bin"
    path.write_bytes(rng.bytes(64))
    with pytest.raises(RecordError, match="unknown record layout") as info:
        io.read(path)
    assert_names(info.value, path, "file")
    with pytest.raises(RecordError, match="no such file"):
        io.read(tmp_path / "absent.h5")


# --- CSV ---------------------------------------------------------------------------------
def _csv(tmp_path: Path) -> Path:
    return io.write(counts_record(n=400, truth=False), tmp_path / "r.csv")


def test_csv_missing_sidecar(tmp_path: Path) -> None:
    path = _csv(tmp_path)
    path.with_suffix(".toml").unlink()
    with pytest.raises(RecordError, match="missing metadata file") as info:
        io.read(path)
    assert_names(info.value, path.with_suffix(".toml"), "file")


@pytest.mark.parametrize(("old", "new", "field"), [
    ('prox_x = "mm"', 'prox_x = "furlong"', "channels/prox_x.units"),
    ("sample_rate_hz = 2000.0", "sample_rate_hz = 0.0", "sample_rate_hz"),
    ("stator_present = true", 'stator_present = "maybe"', "stator_present"),
    ("[units]", "[unitz]", "units"),
    ("[units]", "units = 3\n[unitz]", "units"),
])
def test_csv_toml_errors_name_the_toml(tmp_path: Path, old: str, new: str, field: str) -> None:
    path = _csv(tmp_path)
    side = path.with_suffix(".toml")
    text = side.read_text()
    assert old in text
    side.write_text(text.replace(old, new, 1))
    with pytest.raises(RecordError) as info:
        io.read(path)
    assert_names(info.value, side, field)


def test_csv_bad_toml_syntax(tmp_path: Path) -> None:
    path = _csv(tmp_path)
    path.with_suffix(".toml").write_text("sample_rate_hz = = 3\n")
    with pytest.raises(RecordError, match="not valid TOML") as info:
        io.read(path)
    assert_names(info.value, path.with_suffix(".toml"), "file")


def test_csv_missing_column_and_header(tmp_path: Path) -> None:
    path = _csv(tmp_path)
    lines = path.read_text().splitlines()
    path.write_text("\n".join(",".join(r.split(",")[:-1]) for r in lines) + "\n")  # no gear
    assert "gear" not in io.read(path).channels  # the speed then comes from the orbit
    cols = lines[0].split(",")
    keep = [i for i, c in enumerate(cols) if c.strip() != "prox_y"]
    path.write_text("\n".join(",".join(r.split(",")[i] for i in keep) for r in lines) + "\n")
    with pytest.raises(RecordError) as info:
        io.read(path)
    assert_names(info.value, path, "channels/prox_y")
    path.write_text("\n".join(lines[1:]) + "\n")  # no header row
    with pytest.raises(RecordError, match="no time_s column") as info:
        io.read(path)
    assert_names(info.value, path, "time_s")


def test_csv_bad_cells_named_on_read(tmp_path: Path) -> None:
    path = _csv(tmp_path)
    lines = path.read_text().splitlines()
    cells = lines[11].split(",")
    cells[3] = "oops"  # acc_x of sample 10 (file line 12)
    lines[11] = ",".join(cells)
    cells = lines[21].split(",")
    cells[1] = ""  # an empty prox_x cell
    lines[21] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    rec = io.read(path)
    with pytest.raises(RecordError, match="'oops' at line 12") as info:
        rec.raw("acc_x")
    assert info.value.source == str(path) and "acc_x" in str(info.value)
    with pytest.raises(RecordError) as info:
        rec.data("prox_x")
    assert_names(info.value, path, "channels/prox_x")


def test_csv_time_with_few_decimals_is_accepted(tmp_path: Path) -> None:
    """Other tools print time with 4 decimals: 0.05 ms rounding = a tenth of a step."""
    path = io.write(float_record(n=500, truth=False), tmp_path / "r.csv")
    lines = path.read_text().splitlines()
    t = np.arange(500) / FS_HZ
    path.write_text("\n".join([lines[0]] + [f"{t[i]:.4f}," + row.split(",", 1)[1]
                                             for i, row in enumerate(lines[1:])]) + "\n")
    assert io.read(path).n_samples == 500


# --- MAT ---------------------------------------------------------------------------------
def _mat_vars(n: int = 300) -> dict:
    rec = float_record(n=n, truth=False)
    out = {c: rec.raw(c).reshape(-1, 1) for c in rec.channels}
    out.update(sample_rate_hz=FS_HZ, stator_present=True,
               units={"prox_x": "m", "prox_y": "m", "acc_x": "m/s^2", "acc_y": "g",
                      "gear": "V"})
    return out


@pytest.mark.parametrize(("change", "field"), [
    (lambda v: v.pop("prox_x"), "channels/prox_x"),
    (lambda v: (v.pop("acc_x"), v.pop("acc_y")), "channels/acc_x"),
    (lambda v: v["units"].pop("gear"), "channels/gear.units"),
    (lambda v: v["units"].__setitem__("acc_x", "furlong"), "channels/acc_x.units"),
    (lambda v: v.pop("sample_rate_hz"), "sample_rate_hz"),
    (lambda v: v.__setitem__("prox_y", np.zeros((300, 2))), "channels/prox_y"),
    (lambda v: v.__setitem__("prox_y", "text"), "channels/prox_y"),
])
def test_mat_v5_from_another_tool(tmp_path: Path, change, field: str) -> None:  # noqa: ANN001
    path = tmp_path / "other.mat"
    good = _mat_vars()
    scipy.io.savemat(path, good)
    assert io.read(path).n_samples == 300  # the struct form of units is read
    bad = _mat_vars()
    change(bad)
    scipy.io.savemat(path, bad)
    with pytest.raises(RecordError) as info:
        io.read(path)
    assert_names(info.value, path, field)


def test_truncated_mat(tmp_path: Path) -> None:
    for fmt in ("mat", "mat73"):
        path = io.write(float_record(n=20_000, truth=False), tmp_path / f"{fmt}.mat",
                        format=fmt)
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
        with pytest.raises(RecordError) as info:
            rec = io.read(path)
            for c in rec.channels:  # v5 may hold the directory intact: the samples fail
                rec.raw(c)
        assert info.value.source == str(path)

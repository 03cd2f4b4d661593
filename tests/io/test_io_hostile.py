"""Inputs that used to stop a run, reach too far or mislead: each is now named or tolerated.

* a header-only CSV (IndexError before), a bogus ``[dtype]`` table or value (TypeError): a
  RecordError naming the file and field;
* a UTF-8 BOM in the .toml or the CSV, spaces or quotes around header names (were "Usecols do
  not match"): read as if they were not there; a renamed column: the missing and the unknown
  column named;
* HDF5 / MAT v7.3 storage outside the record's own bytes (external raw files, virtual
  datasets, soft and external links, a /channels that links elsewhere): refused, never read.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from io_samples import counts_record, float_record

from rubexp import io
from rubexp._validate import RecordError


def assert_names(exc: RecordError, path: Path, field: str) -> None:
    assert exc.source == str(path) and exc.field == field, (exc.source, exc.field)
    assert str(path) in str(exc) and field in str(exc)


def _csv(tmp_path: Path, n: int = 400) -> Path:
    return io.write(counts_record(n=n, truth=False), tmp_path / "r.csv")


# --- CSV: one bad record never raises anything but a RecordError ----------------------------
def test_header_only_csv(tmp_path: Path) -> None:
    path = _csv(tmp_path)
    path.write_text(path.read_text().splitlines()[0] + "\n")
    with pytest.raises(RecordError, match="no samples") as info:
        io.read(path)
    assert info.value.source == str(path) and info.value.field.startswith("channels/")


@pytest.mark.parametrize(("table", "field", "match"), [
    ("dtype = 3", "dtype", "table"),
    ('[dtype]\nprox_x = 7', "dtype.prox_x", "not a dtype"),
    ('[dtype]\nprox_x = "float99"', "dtype.prox_x", "not a dtype"),
    ('[dtype]\nacc_x = "complex128"', "dtype.acc_x", "not a real dtype"),
    ('[dtype]\ngear = "str"', "dtype.gear", "not a real dtype"),
    ('[dtype]\ngear = ["int16"]', "dtype.gear", "not a dtype"),
    ('[dtype]\nprox_z = "int16"', "dtype.prox_z", "unknown channel"),
])
def test_bogus_dtype_table(tmp_path: Path, table: str, field: str, match: str) -> None:
    path = _csv(tmp_path)
    side = path.with_suffix(".toml")
    text = side.read_text()
    start = text.index("[dtype]")
    end = text.find("\n[", start + 1)
    rest = "" if end < 0 else text[end:]
    # root keys must precede the tables: a root ``dtype = 3`` goes first
    text = (table + "\n" + text[:start] + rest) if not table.startswith("[") else (
        text[:start] + table + "\n" + rest)
    side.write_text(text)
    with pytest.raises(RecordError, match=match) as info:
        io.read(path)
    assert_names(info.value, side, field)


def test_bom_in_toml_and_csv_is_tolerated(tmp_path: Path) -> None:
    rec = counts_record(n=400, truth=False)
    path = io.write(rec, tmp_path / "r.csv")
    for p in (path, path.with_suffix(".toml")):
        p.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())
    back = io.read(path)
    assert back.sample_rate_hz == rec.sample_rate_hz
    for c in rec.channels:
        np.testing.assert_array_equal(back.raw(c), rec.raw(c))


@pytest.mark.parametrize("sep", [", ", " ,", " , ", "\t,"])
def test_spaces_around_header_names(tmp_path: Path, sep: str) -> None:
    rec = float_record(n=400)
    path = io.write(rec, tmp_path / "r.csv")
    lines = path.read_text().splitlines()
    lines[0] = " " + sep.join(lines[0].split(",")) + " "
    path.write_text("\n".join(lines) + "\n")
    back = io.read(path)
    for c in rec.channels:
        np.testing.assert_array_equal(back.raw(c), rec.raw(c))


def test_quoted_header_names(tmp_path: Path) -> None:
    rec = float_record(n=400)
    path = io.write(rec, tmp_path / "r.csv")
    lines = path.read_text().splitlines()
    lines[0] = ",".join(f'"{c}"' for c in lines[0].split(","))
    path.write_text("\n".join(lines) + "\n")
    np.testing.assert_array_equal(io.read(path).raw("gear"), rec.raw("gear"))


def test_renamed_column_names_missing_and_unknown(tmp_path: Path) -> None:
    path = _csv(tmp_path)
    lines = path.read_text().splitlines()
    lines[0] = lines[0].replace("prox_y", "Prox_Y")
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordError) as info:
        io.read(path)
    assert_names(info.value, path, "channels/prox_y")
    assert "'Prox_Y'" in str(info.value) and "missing column" in str(info.value)


def test_toml_native_datetime_start_time(tmp_path: Path) -> None:
    path = _csv(tmp_path)
    side = path.with_suffix(".toml")
    side.write_text(side.read_text().replace('start_time = "2024-05-01T12:00:00"',
                                             "start_time = 2024-05-01T12:00:00"))
    assert io.read(path).start_time == "2024-05-01T12:00:00"


def test_complex_samples_are_refused_not_truncated(tmp_path: Path) -> None:
    """A MAT v5 double can be complex (whosmat says 'double'): refused, never its real part."""
    import scipy.io

    rec = float_record(n=300)
    out = {c: rec.raw(c).reshape(-1, 1) for c in rec.channels}
    out["acc_x"] = out["acc_x"] * (1 + 1j)
    out.update(sample_rate_hz=rec.sample_rate_hz, stator_present=True,
               units={c: i.units for c, i in rec.channels.items()})
    path = tmp_path / "c.mat"
    scipy.io.savemat(path, out)
    got = io.read(path)
    with pytest.raises(RecordError, match="complex") as info:
        got.raw("acc_x")
    assert_names(info.value, path, "channels/acc_x")


# --- HDF5 and MAT v7.3: a record reads only its own bytes ------------------------------------
def _h5(tmp_path: Path, name: str = "r.h5") -> Path:
    return io.write(counts_record(truth=False), tmp_path / name)


def _other(tmp_path: Path) -> Path:
    d = tmp_path / "elsewhere"
    d.mkdir(exist_ok=True)
    return io.write(counts_record(truth=False), d / "other.h5")


def test_external_dataset_is_refused(tmp_path: Path) -> None:
    path = _h5(tmp_path)
    raw = tmp_path / "elsewhere.bin"
    raw.write_bytes(np.arange(3000, dtype="<i2").tobytes())
    with h5py.File(path, "r+") as f:
        attrs = dict(f["channels/acc_x"].attrs)
        del f["channels/acc_x"]
        ds = f["channels"].create_dataset("acc_x", shape=(3000,), dtype="<i2",
                                          external=[(str(raw), 0, 6000)])
        ds.attrs.update(attrs)
    with h5py.File(path, "r") as f:  # h5py itself would follow it
        assert f["channels/acc_x"][5] == 5
    with pytest.raises(RecordError, match="external file") as info:
        io.read(path)
    assert_names(info.value, path, "channels/acc_x")
    assert str(raw) in str(info.value)


def test_virtual_dataset_is_refused(tmp_path: Path) -> None:
    path, other = _h5(tmp_path), _other(tmp_path)
    layout = h5py.VirtualLayout(shape=(3000,), dtype="i2")
    layout[:] = h5py.VirtualSource(str(other), "channels/gear", shape=(3000,))
    with h5py.File(path, "r+") as f:
        attrs = dict(f["channels/gear"].attrs)
        del f["channels/gear"]
        f["channels"].create_virtual_dataset("gear", layout)
        f["channels/gear"].attrs.update(attrs)
    with pytest.raises(RecordError, match="virtual") as info:
        io.read(path)
    assert_names(info.value, path, "channels/gear")


@pytest.mark.parametrize("kind", ["external", "soft"])
def test_linked_channel_is_refused(tmp_path: Path, kind: str) -> None:
    path, other = _h5(tmp_path), _other(tmp_path)
    with h5py.File(path, "r+") as f:
        if kind == "external":
            del f["channels/prox_x"]
            f["channels/prox_x"] = h5py.ExternalLink(str(other), "channels/prox_x")
        else:
            f.move("channels/prox_x", "stash")
            f["channels/prox_x"] = h5py.SoftLink("/stash")
    with pytest.raises(RecordError, match=f"{kind} link") as info:
        io.read(path)
    assert_names(info.value, path, "channels/prox_x")


@pytest.mark.parametrize("kind", ["external", "soft"])
def test_channels_group_that_links_elsewhere_is_refused(tmp_path: Path, kind: str) -> None:
    path, other = _h5(tmp_path), _other(tmp_path)
    with h5py.File(path, "r+") as f:
        if kind == "external":
            del f["channels"]
            f["channels"] = h5py.ExternalLink(str(other), "channels")
        else:
            f.move("channels", "data")
            f["channels"] = h5py.SoftLink("/data")
    with pytest.raises(RecordError, match=f"{kind} link") as info:
        io.read(path)
    assert_names(info.value, path, "channels")


def test_truth_that_links_elsewhere_is_refused(tmp_path: Path) -> None:
    path = io.write(counts_record(truth=True), tmp_path / "t.h5")
    other = io.write(counts_record(truth=True), tmp_path / "o.h5")
    with h5py.File(path, "r+") as f:
        del f["truth/speed_hz"]
        f["truth/speed_hz"] = h5py.ExternalLink(str(other), "truth/speed_hz")
    rec = io.read(path)  # the truth is not record data: refused when it is read
    with pytest.raises(RecordError, match="external link") as info:
        rec.truth()
    assert info.value.source == str(path) and "truth/speed_hz" in str(info.value)


def test_mat73_external_link_is_refused(tmp_path: Path) -> None:
    path = io.write(counts_record(truth=False), tmp_path / "r.mat", format="mat73")
    other = io.write(counts_record(truth=False), tmp_path / "o.mat", format="mat73")
    with h5py.File(path, "r+") as f:
        del f["acc_y"]
        f["acc_y"] = h5py.ExternalLink(str(other), "acc_y")
    with pytest.raises(RecordError, match="external link") as info:
        io.read(path)
    assert_names(info.value, path, "acc_y")


def test_hdf5_null_dataset(tmp_path: Path) -> None:
    path = _h5(tmp_path)
    with h5py.File(path, "r+") as f:
        attrs = dict(f["channels/prox_y"].attrs)
        del f["channels/prox_y"]
        f["channels"].create_dataset("prox_y", data=h5py.Empty("f8"))
        f["channels/prox_y"].attrs.update(attrs)
    with pytest.raises(RecordError, match="null") as info:
        io.read(path)
    assert_names(info.value, path, "channels/prox_y")


@pytest.mark.parametrize(("edit", "line"), [
    (lambda r: r + ",1,2", 7),  # two cells too many (single-column parsing ignored them)
    (lambda r: ",".join(r.split(",")[:3]), 7),  # cells missing
])
def test_rows_of_the_wrong_width(tmp_path: Path, edit, line: int) -> None:  # noqa: ANN001
    path = _csv(tmp_path)
    lines = path.read_text().splitlines()
    lines[line - 1] = edit(lines[line - 1])
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordError, match=f"line {line} has") as info:
        io.read(path)
    assert_names(info.value, path, "rows")


def test_blank_lines_and_crlf_are_fine(tmp_path: Path) -> None:
    rec = float_record(n=300)
    path = io.write(rec, tmp_path / "r.csv")
    text = path.read_text().replace("\n", "\r\n") + "\r\n\r\n"
    path.write_bytes(text.encode())
    np.testing.assert_array_equal(io.read(path).raw("acc_y"), rec.raw("acc_y"))


def test_damaged_global_heap_is_refused_before_hdf5_reads_it(tmp_path: Path) -> None:
    """One flipped bit in a string's heap object size made HDF5 2.0 loop forever reading the
    attribute; the heap is walked first (by rubexp, with loops that end) and refused."""
    path = io.write(counts_record(truth=False), tmp_path / "r.h5")
    data = bytearray(path.read_bytes())
    heap = data.find(b"GCOL\x01\x00\x00\x00")
    assert heap > 0
    # the first heap object's size field: 16 bytes of collection header, then index (2),
    # reference count (2), reserved (4), size (8)
    size_at = heap + 16 + 8
    size = int.from_bytes(data[size_at:size_at + 8], "little")
    # 3 more bytes: the next object header falls inside string data (as the bit flip that
    # hung HDF5 did: its heap walk then reads garbage sizes)
    data[size_at:size_at + 8] = (size + 3).to_bytes(8, "little")
    path.write_bytes(bytes(data))
    with pytest.raises(RecordError, match="damaged global heap") as info:
        io.read(path)
    assert_names(info.value, path, "file")
    # undamaged files, also after h5py rewrote and deleted strings in place, pass
    good = io.write(counts_record(truth=True), tmp_path / "g.h5")
    with h5py.File(good, "r+") as f:
        for k in ("description", "start_time"):
            del f.attrs[k]
        f.attrs["note"] = "x" * 300
        f["channels/gear"].attrs["units"] = "V"
    assert io.read(good).description is None

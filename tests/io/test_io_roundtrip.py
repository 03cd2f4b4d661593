"""One round-trip suite every writer/reader pair passes (xarray's shared backend tests).

Each layout writes a record of int16 counts with scale/offset and a truth, and one of float64
values without, and must read back the same stored values (bit for bit: every layout stores
floats losslessly, CSV with shortest round-trip text), the same units, scale, offset,
root attributes, extra attributes and truth.
"""

from __future__ import annotations

import dataclasses
import pickle
from pathlib import Path

import numpy as np
import pytest
from io_samples import counts_record, float_record

from rubexp import io
from rubexp.record import Record


def _has_nptdms() -> bool:
    try:
        import nptdms  # noqa: F401
    except ImportError:
        return False
    return True


# (file name, format= for write, Record.format read back); TDMS only with the optional npTDMS
LAYOUTS = [
    pytest.param("r.h5", None, "hdf5", id="hdf5"),
    pytest.param("r.csv", None, "csv", id="csv"),
    pytest.param("r.mat", None, "mat", id="mat-v5"),
    pytest.param("r.mat", "mat73", "mat73", id="mat-v7.3"),
    pytest.param("r.tdms", None, "tdms", id="tdms",
                 marks=pytest.mark.skipif(not _has_nptdms(), reason="npTDMS not installed")),
]


def assert_same_record(back: Record, rec: Record, fmt: str) -> None:
    assert back.format == fmt
    assert back.sample_rate_hz == rec.sample_rate_hz
    assert back.n_samples == rec.n_samples
    assert back.stator_present == rec.stator_present
    assert back.nominal_speed_hz == rec.nominal_speed_hz
    assert back.start_time == rec.start_time
    assert back.description == rec.description
    assert dict(back.extra) == dict(rec.extra)
    assert set(back.channels) == set(rec.channels)
    for name, info in rec.channels.items():
        assert back.channels[name] == info  # units, scale, offset exactly
        assert back.raw(name).dtype == rec.raw(name).dtype
        np.testing.assert_array_equal(back.raw(name), rec.raw(name))
        np.testing.assert_array_equal(back.si(name), rec.si(name))
    truth, t_back = rec.truth(), back.truth()
    if truth is None:
        assert t_back is None
        return
    assert t_back is not None
    assert set(t_back.arrays) == set(truth.arrays)
    for k, v in truth.arrays.items():
        np.testing.assert_array_equal(t_back.arrays[k], v)
        assert np.asarray(t_back.arrays[k]).dtype.kind == np.asarray(v).dtype.kind
    assert dict(t_back.attrs) == dict(truth.attrs)
    np.testing.assert_array_equal(t_back.regime_names(), truth.regime_names())


@pytest.mark.parametrize(("name", "write_fmt", "fmt"), LAYOUTS)
@pytest.mark.parametrize("kind", ["counts", "float", "stator_free"])
def test_round_trip(tmp_path: Path, name: str, write_fmt: str | None, fmt: str,
                    kind: str) -> None:
    rec = {"counts": counts_record, "float": float_record,
           "stator_free": lambda: counts_record(stator_present=False, nominal_speed_hz=None,
                                                truth=False)}[kind]()
    path = io.write(rec, tmp_path / name, format=write_fmt)
    assert path == tmp_path / name
    back = io.read(path)
    assert back.source == str(path)
    assert_same_record(back, rec, fmt)
    # the lazy record travels to worker processes and still reads its samples
    again = pickle.loads(pickle.dumps(back))
    np.testing.assert_array_equal(again.raw("prox_x"), rec.raw("prox_x"))
    # reading twice, and re-writing what was read, changes nothing
    path2 = io.write(back, tmp_path / ("b_" + name), format=write_fmt)
    assert_same_record(io.read(path2), rec, fmt)
    # no temporary file is left behind
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize(("name", "write_fmt", "fmt"), LAYOUTS)
def test_reader_never_modifies_input(tmp_path: Path, name: str, write_fmt: str | None,
                                     fmt: str) -> None:
    path = io.write(counts_record(), tmp_path / name, format=write_fmt)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    rec = io.read(path)
    for c in rec.channels:
        rec.si(c)
    rec.truth()
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_write_is_atomic_on_failure(tmp_path: Path) -> None:
    """A write that fails half-way leaves the previous file intact and no temporary file."""
    good = counts_record()
    path = io.write(good, tmp_path / "r.h5")
    before = path.read_bytes()

    class Broken:
        def read_channel(self, name: str) -> np.ndarray:
            if name == "gear":
                raise OSError("disk went away")
            return good.raw(name)

        def read_truth(self) -> None:
            return None

    bad = dataclasses.replace(good, backend=Broken())
    with pytest.raises(io.registry.RecordError, match="gear"):
        io.write(bad, path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["r.h5"]


def test_hdf5_is_chunked_and_compressed(tmp_path: Path) -> None:
    import h5py

    path = io.write(float_record(n=200_000), tmp_path / "r.h5")
    with h5py.File(path) as f:
        ds = f["channels/prox_x"]
        assert ds.compression == "gzip" and ds.shuffle
        assert ds.chunks is not None and ds.chunks[0] < ds.shape[0]  # chunked along time
        # 64 Ki float64 samples = 512 KiB, inside the 10 KiB - 1 MiB range h5py advises
        assert 10 * 1024 <= ds.chunks[0] * ds.dtype.itemsize <= 1024 * 1024


def test_format_forced_and_detected_by_content(tmp_path: Path) -> None:
    """A MAT v7.3 file named .h5 and an HDF5 record named .dat are found by their content."""
    rec = counts_record(truth=False)
    io.write(rec, tmp_path / "a.mat", format="mat73")
    (tmp_path / "a.mat").rename(tmp_path / "a.h5")
    assert io.read(tmp_path / "a.h5").format == "mat73"
    io.write(rec, tmp_path / "b.h5")
    (tmp_path / "b.h5").rename(tmp_path / "b.dat")
    assert io.read(tmp_path / "b.dat").format == "hdf5"
    assert io.read(tmp_path / "b.dat", format="hdf5").n_samples == rec.n_samples


def test_register_reader(tmp_path: Path) -> None:
    """A third-party layout plugs in through register_reader and is chosen by extension."""
    from rubexp.io import registry

    rec = float_record(truth=False)

    def sniff(p: Path) -> bool:
        return p.read_bytes().startswith(b"NPZREC")

    def read_npz(p: Path) -> Record:
        return io.read(p.with_suffix(".h5"))

    def write_npz(r: Record, p: Path) -> None:
        io.write(r, p.with_suffix(".h5"))
        p.write_bytes(b"NPZREC")

    try:
        io.register_reader("npzrec", extensions=["rec"], sniff=sniff, read=read_npz,
                           write=write_npz)
        assert "npzrec" in io.registered()
        io.write(rec, tmp_path / "x.rec")
        assert io.detect(tmp_path / "x.rec").name == "npzrec"
        np.testing.assert_array_equal(io.read(tmp_path / "x.rec").raw("gear"), rec.raw("gear"))
    finally:
        registry._LAYOUTS.pop("npzrec", None)

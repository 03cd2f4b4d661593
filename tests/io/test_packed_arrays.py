"""Window arrays packed by the worker (rubexp.results.packed) are what HDF5 itself stores.

The writer stores a packed array as its dataset's one chunk (``write_direct_chunk``); the
claim is that the file then holds the bytes HDF5's own shuffle + deflate filters would have
written, so a reader (h5py, or any HDF5 tool) sees the single-precision array.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rubexp.results.packed import (
    DEFLATE_LEVEL,
    PACK_MIN_BYTES,
    PackedArray,
    pack_array,
    pack_arrays,
    unpack,
)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1024, 6000), complex_=st.booleans(), seed=st.integers(0, 2**31 - 1))
def test_pack_then_unpack_is_the_single_precision_array(n: int, complex_: bool,
                                                         seed: int) -> None:
    rng = np.random.default_rng(seed)
    a = rng.standard_normal(n) * 10.0 ** rng.uniform(-9, 3)
    if complex_:
        a = a + 1j * rng.standard_normal(n)
    p = pack_array(a)
    assert isinstance(p, PackedArray)
    want = a.astype(np.complex64 if complex_ else np.float32)
    got = p.unpack()
    assert got.dtype == want.dtype and got.shape == want.shape
    np.testing.assert_array_equal(got, want)
    assert p.nbytes == want.nbytes


def test_small_arrays_and_scalars_stay_as_they_are() -> None:
    small = np.linspace(0.0, 1.0, 101)  # a contact's quantiles: full precision for the run pass
    assert pack_array(small) is small or np.array_equal(pack_array(small), small)
    assert np.asarray(pack_array(small)).dtype == np.float64
    assert np.asarray(pack_array(np.float64(2.5))).ndim == 0
    assert small.size * 4 < PACK_MIN_BYTES
    packed = pack_arrays({"g": {"q": small, "z": np.zeros(4096, complex)}})
    assert isinstance(packed["g"]["z"], PackedArray)
    np.testing.assert_array_equal(unpack(packed["g"]["q"]), small)


@pytest.mark.parametrize("dtype", [np.float64, np.complex128])
def test_the_chunk_is_the_one_hdf5_writes(tmp_path: Path, dtype: type) -> None:
    rng = np.random.default_rng(3)
    a = np.cumsum(rng.standard_normal(5000)).astype(dtype)
    p = pack_array(a)
    assert isinstance(p, PackedArray)
    path = tmp_path / "x.h5"
    with h5py.File(path, "w") as f:
        ref = f.create_dataset("hdf5", data=a.astype(np.dtype(p.dtype)), chunks=p.shape,
                               compression="gzip", compression_opts=DEFLATE_LEVEL,
                               shuffle=True)
        d = f.create_dataset("direct", shape=p.shape, dtype=np.dtype(p.dtype), chunks=p.shape,
                             compression="gzip", compression_opts=DEFLATE_LEVEL, shuffle=True)
        d.id.write_direct_chunk((0,), p.data)
        mask, chunk = ref.id.read_direct_chunk((0,))
        assert mask == 0 and bytes(chunk) == p.data
    with h5py.File(path, "r") as f:
        np.testing.assert_array_equal(f["direct"][()], a.astype(np.dtype(p.dtype)))


def test_the_writer_stores_packed_and_plain_arrays_alike(tmp_path: Path) -> None:
    from rubexp.results import ResultsWriter

    rng = np.random.default_rng(4)
    big = rng.standard_normal(3000) + 1j * rng.standard_normal(3000)
    small = rng.standard_normal(50)
    out = tmp_path / "results"
    sets = {"fresh": {"rec/window_0": pack_arrays({"w": {"orbit": big, "q": small}})["w"]},
            "cached": {"rec/window_0": {"orbit": big, "q": small}}}
    stored = {}
    for name, arrays in sets.items():
        with ResultsWriter(out) as w:
            w.add_windows([], arrays)
            h5 = w._h5  # noqa: SLF001 - the staged file, read before the commit
            g = h5["records/rec/window_0"]
            stored[name] = (g["orbit"][()], g["q"][()], g["orbit"].id.read_direct_chunk((0,)))
    np.testing.assert_array_equal(stored["fresh"][0], big.astype(np.complex64))
    np.testing.assert_array_equal(stored["fresh"][1], small.astype(np.float32))
    # a record read from the cache (full precision) is stored to the same bytes
    assert stored["fresh"][2][1] == stored["cached"][2][1]
    np.testing.assert_array_equal(stored["fresh"][1], stored["cached"][1])

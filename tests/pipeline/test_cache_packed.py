"""The per-record cache keeps a worker's packed arrays packed, and refuses a broken chunk.

Writing an entry used to unpack every array first (in the process that assembles the
results); now the chunk is stored as it is and read back as the same chunk.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from rubexp.pipeline.cache import load_cache, save_cache
from rubexp.results.packed import PackedArray, pack_array

ROWS = [{"record": "r1.h5", "window": 0, "speed_hz": 12.5, "regime": "no_rub"}]


def _arrays() -> dict[str, dict[str, object]]:
    rng = np.random.default_rng(3)
    spectrum = pack_array(rng.normal(size=4096) + 1j * rng.normal(size=4096))
    orbit = pack_array(rng.normal(size=2048))
    assert isinstance(spectrum, PackedArray) and isinstance(orbit, PackedArray)
    return {"r1.h5/window_0": {"rotor_spectrum": spectrum, "rotor_orbit": orbit,
                               "freqs_hz": np.linspace(0.0, 100.0, 11)}}


def test_a_packed_entry_comes_back_as_the_same_chunks(tmp_path: Path) -> None:
    path = tmp_path / "c.npz"
    arrays = _arrays()
    save_cache(path, "fp", ["whirl"], ROWS, arrays)  # type: ignore[arg-type]
    got = load_cache(path, "fp", ["whirl"], "r1.h5")
    assert got is not None
    rows, back = got
    assert rows == ROWS
    want = arrays["r1.h5/window_0"]
    have = back["r1.h5/window_0"]
    for name in ("rotor_spectrum", "rotor_orbit"):
        assert isinstance(have[name], PackedArray)
        assert have[name] == want[name]  # dtype, shape and the chunk's bytes
    np.testing.assert_array_equal(have["freqs_hz"], want["freqs_hz"])
    assert load_cache(path, "other", ["whirl"], "r1.h5") is None


def test_a_broken_packed_chunk_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "c.npz"
    save_cache(path, "fp", ["whirl"], ROWS, _arrays())  # type: ignore[arg-type]
    with np.load(path, allow_pickle=False) as z:
        payload = {k: z[k] for k in z.files}
    key = "a/r1.h5/window_0/rotor_orbit"
    meta = json.loads(str(payload["meta"][()]))
    for spoil in ("chunk", "shape"):
        bad = dict(payload)
        if spoil == "chunk":  # a deflate stream cut short
            bad[key] = payload[key][: len(payload[key]) // 2]
        else:  # a shape its chunk does not hold
            m = dict(meta, packed={**meta["packed"], key: ["<f4", [4096]]})
            bad["meta"] = np.asarray(json.dumps(m))
        spoiled = tmp_path / f"{spoil}.npz"
        with open(spoiled, "wb") as f:
            np.savez(f, **bad)
        assert zipfile.is_zipfile(spoiled)
        assert load_cache(spoiled, "fp", ["whirl"], "r1.h5") is None, spoil

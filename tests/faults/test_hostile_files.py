"""Hostile files in ``records/`` and ``results/cache/``: bounded reads whatever they declare.

Peak memory is measured in a child process (``resource.getrusage``: the child's largest
resident set), which runs the whole ``process_run``. The bound asserted, 1 GB, is the issue's;
the figures before the fix were 8.5 GB (a 4 MB cache file inflating to 4 GiB) and 4.3 GB (a
2 GB CSV without a newline). Each crafted file here declares or inflates to more than 1 GiB
(so that reading it whole would break the bound) while costing little disk and time: the
CSV is a sparse file, the cache member a deflate stream of zeros.
"""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
import zlib
from pathlib import Path

import h5py
import numpy as np
import pytest
from faults_common import child_env, copy_run

from rubexp._validate import RecordError
from rubexp.io import read as read_record
from rubexp.pipeline.process import process_run

GIB = 1 << 30
#: The issue's bound on a run's peak memory.
PEAK_LIMIT_BYTES = 1_000_000_000

_PEAK = """
import json, resource, sys
from rubexp.pipeline.process import process_run
res = process_run(sys.argv[1], jobs=1, only=["speed", "whirl"])
print(json.dumps({"status": res.status, "failures": res.failures, "n_cached": res.n_cached,
                  "peak_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
"""


def _small_run(tiny_run: Path, dst: Path) -> Path:
    """Two records of the tiny run, no baseline: the least a run is."""
    run = copy_run(tiny_run, dst)
    for p in sorted((run / "records").glob("*.h5"))[2:]:
        p.unlink()
    for p in (run / "baseline").glob("*"):
        p.unlink()
    return run


def _run_measured(run: Path) -> dict:
    proc = subprocess.run([sys.executable, "-c", _PEAK, str(run)], env=child_env(),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _bomb_member(zf: zipfile.ZipFile, name: str, n_bytes: int) -> None:
    """A ``.npy`` member of ``n_bytes`` of float64 zeros, deflated (about 1/1000 of it)."""
    header = np.lib.format.header_data_from_array_1_0(np.zeros(0))
    header["shape"] = (n_bytes // 8,)
    import io

    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, header)
    head = buf.getvalue()
    comp = zlib.compressobj(1, zlib.DEFLATED, -15)
    block = bytes(1 << 22)
    parts = [comp.compress(head)]
    crc = zlib.crc32(head)
    for _ in range(n_bytes // len(block)):
        parts.append(comp.compress(block))
        crc = zlib.crc32(block, crc)
    parts.append(comp.flush())
    data = b"".join(parts)
    info = zipfile.ZipInfo(name + ".npy", date_time=(2024, 1, 1, 0, 0, 0))
    info.compress_type = zipfile.ZIP_DEFLATED
    info.file_size = len(head) + (n_bytes // len(block)) * len(block)
    info.CRC = crc
    info.compress_size = len(data)
    # written as zipfile would, with the stream already deflated
    with zf._lock:  # type: ignore[attr-defined]
        zf.fp.seek(zf.start_dir)  # type: ignore[union-attr]
        info.header_offset = zf.fp.tell()  # type: ignore[union-attr]
        zf.fp.write(info.FileHeader(info.file_size > 0xFFFFFFFF))  # type: ignore[union-attr]
        zf.fp.write(data)  # type: ignore[union-attr]
        zf.start_dir = zf.fp.tell()  # type: ignore[union-attr]
        zf.filelist.append(info)
        zf.NameToInfo[info.filename] = info
        zf._didModify = True  # type: ignore[attr-defined]


def test_a_cache_member_that_inflates_to_gigabytes_is_not_inflated(
        tiny_run: Path, tmp_path: Path) -> None:
    """Before: every member of a cache file was inflated before the entry was checked (a
    4 MB file whose member inflates to 4 GiB: 8.5 GB peak, "out of memory" under 3 GiB)."""
    run = _small_run(tiny_run, tmp_path / "run")
    first = process_run(run, jobs=1, only=["speed", "whirl"])
    assert first.ok
    (run / "results" / "provenance.json").unlink()  # the run is redone, from its cache
    entry = sorted((run / "results" / "cache").glob("*.npz"))[0]
    name = entry.name.removeprefix("records__").removesuffix(".npz")
    with np.load(entry) as z:  # the real entry's JSON: its fingerprint matches
        meta = str(z["meta"][()])
    entry.unlink()
    with zipfile.ZipFile(entry, "w") as zf:
        zf.writestr("meta.npy", _npy_bytes(np.asarray(meta)))
        _bomb_member(zf, f"a/{name}/window_0/rotor_orbit_m", int(1.25 * GIB))
    assert entry.stat().st_size < 8_000_000
    got = _run_measured(run)
    assert got["status"] == "processed" and not got["failures"], got
    assert got["n_cached"] == 1  # the crafted entry refused, the record computed again
    assert got["peak_kib"] * 1024 < PEAK_LIMIT_BYTES, got


def _npy_bytes(a: np.ndarray) -> bytes:
    import io

    buf = io.BytesIO()
    np.lib.format.write_array(buf, a, allow_pickle=False)
    return buf.getvalue()


def test_a_hand_edited_cache_value_is_not_trusted(tiny_run: Path, tmp_path: Path) -> None:
    """Before: an entry whose value was edited but whose fingerprint was kept was used."""
    run = _small_run(tiny_run, tmp_path / "run")
    clean = process_run(run, jobs=1, only=["speed", "whirl"])
    entry = sorted((run / "results" / "cache").glob("*.npz"))[0]
    with np.load(entry) as z:
        payload = {k: z[k] for k in z.files}
    meta = json.loads(str(payload["meta"][()]))
    meta["rows"][0]["whirl_hz"] = -25.1  # the fingerprint kept
    payload["meta"] = np.asarray(json.dumps(meta))
    np.savez(entry, **payload)
    (run / "results" / "provenance.json").unlink()  # the run is redone, from its cache
    res = process_run(run, jobs=1, only=["speed", "whirl"])
    assert res.n_cached == len(list(entry.parent.glob("*.npz"))) - 1  # all but the edited
    rows = res.table[res.table["record"] == meta["rows"][0]["record"]]
    assert rows["whirl_hz"].tolist() == clean.table[
        clean.table["record"] == meta["rows"][0]["record"]]["whirl_hz"].tolist()


def test_a_csv_without_a_newline_is_refused_from_its_first_bytes(
        tiny_run: Path, tmp_path: Path) -> None:
    """A 1.1 GiB CSV with no newline (sparse here) beside good records: its header is read
    from a bounded prefix, it fails by name, and the run's peak memory stays low. Before: the
    header read took the whole "first line" (4.3 GB peak for 2 GB)."""
    run = _small_run(tiny_run, tmp_path / "run")
    big = run / "records" / "huge.csv"
    with open(big, "wb") as f:
        f.write(b"time_s,prox_x,prox_y,acc_x,acc_y,gear")
        f.truncate(int(1.1 * GIB))  # (the had 2 GB; hashing it is most of the time)
    big.with_suffix(".toml").write_text(
        'sample_rate_hz = 4000.0\nstator_present = true\n[units]\nprox_x = "mm"\n'
        'prox_y = "mm"\nacc_x = "m/s^2"\nacc_y = "m/s^2"\ngear = "V"\n')
    with pytest.raises(RecordError, match="no line end in the first 64 KiB"):
        read_record(big)
    got = _run_measured(run)
    assert got["status"] == "processed" and len(got["failures"]) == 1, got
    assert "huge.csv" in got["failures"][0][0] and "no line end" in got["failures"][0][1]
    assert got["peak_kib"] * 1024 < PEAK_LIMIT_BYTES, got


def test_an_hdf5_record_in_huge_compressed_chunks_is_refused_by_name(
        clean_record, tmp_path: Path) -> None:  # noqa: ANN001
    """A record whose channels are compressed in chunks above 16 MiB (the issue's: 22 h in one
    800 MB chunk per channel, no visible progress in 240 s) is refused at opening, naming the
    channel; the same samples in small chunks, or uncompressed in one chunk, are read."""
    from rubexp.io import write

    good = tmp_path / "good.h5"
    write(clean_record, good)
    n = 2 * (1 << 20) + 1  # 2 Mi samples of float64 and one more: chunks above 16 MiB
    for layout, refused in (({"chunks": (n,), "compression": "gzip"}, True),
                            ({"chunks": (n,)}, False),
                            ({"chunks": (65536,), "compression": "gzip"}, False)):
        path = tmp_path / f"rec_{len(layout)}_{refused}.h5"
        with h5py.File(good, "r") as src, h5py.File(path, "w") as dst:
            for k, v in src.attrs.items():
                dst.attrs[k] = v
            grp = dst.create_group("channels")
            for name, ds in src["channels"].items():
                d = grp.create_dataset(name, shape=(n,), dtype="f8", **layout)
                d[:] = np.resize(ds[()].astype("f8"), n)
                for k, v in ds.attrs.items():
                    d.attrs[k] = v
        if refused:
            with pytest.raises(RecordError, match=r"channels/\w+: compressed in chunks of "
                                                  r"16 MiB, each inflated whole"):
                read_record(path)
        else:
            assert read_record(path).n_samples == n


def test_a_mat_v5_channel_too_long_to_read_whole_is_refused_by_name(tmp_path: Path) -> None:
    """MAT v5 reads a variable whole (inflated whole when compressed): a 50 kB file whose
    channels declare 17 Mi samples each is refused at opening, before any is read."""
    import scipy.io

    from rubexp.io.mat import MAX_V5_CHANNEL_SAMPLES

    n = MAX_V5_CHANNEL_SAMPLES + 1
    zeros = np.zeros((n, 1), dtype=np.int8)
    path = tmp_path / "long.mat"
    scipy.io.savemat(path, {"prox_x": zeros, "prox_y": zeros, "gear": zeros,
                            "sample_rate_hz": 4000.0, "stator_present": 0,
                            "units_prox_x": "mm", "units_prox_y": "mm", "units_gear": "V"},
                     do_compression=True)
    assert path.stat().st_size < 1_000_000
    with pytest.raises(RecordError, match=r"channels/prox_x: holds \d+ samples, which MAT v5 "
                                          "can only read whole"):
        read_record(path)

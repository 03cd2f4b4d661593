"""An HDF5 record held open while it is processed: one opening for all its channels, the same
samples, the file closed afterwards, and a file that cannot be opened failing as before."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rubexp._validate import RecordError
from rubexp.io import hdf5


@pytest.fixture(scope="module")
def record_path(case1_run_dir: Path) -> Path:
    return sorted((case1_run_dir / "records").glob("*.h5"))[0]


def _count_opens(monkeypatch: pytest.MonkeyPatch) -> list[Path]:
    opened: list[Path] = []
    real = hdf5._open

    def counting(path: Path) -> object:
        opened.append(path)
        return real(path)

    monkeypatch.setattr(hdf5, "_open", counting)
    return opened


def test_held_reads_the_same_samples_from_one_opening(
        record_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    rec = hdf5.read(record_path)
    apart = {n: rec.raw(n) for n in rec.channels}
    opened = _count_opens(monkeypatch)
    with rec.backend.held():
        held = {n: rec.raw(n) for n in rec.channels}
        part = rec.backend.read_slice("prox_x", 10, 50)
    assert len(opened) == 1 and len(rec.channels) >= 4
    assert hdf5._HELD == {}  # closed with the block
    for n in rec.channels:
        np.testing.assert_array_equal(held[n], apart[n])
    np.testing.assert_array_equal(part, apart["prox_x"][10:50])
    rec.raw("prox_y")  # outside the block: opened for the read again
    assert len(opened) == 2


def test_a_file_that_cannot_be_opened_fails_each_read_as_before(
        record_path: Path, tmp_path: Path) -> None:
    broken = tmp_path / record_path.name
    broken.write_bytes(record_path.read_bytes())
    rec = hdf5.read(broken)
    broken.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 64)  # truncated after it was opened
    with rec.backend.held(), pytest.raises(RecordError, match="cannot"):
        rec.raw("prox_x")
    assert hdf5._HELD == {}


def test_processing_opens_each_record_once(case1_run_dir: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    from rubexp.pipeline.assemble import RunPlan
    from rubexp.pipeline.process import plan_run
    from rubexp.pipeline.record_work import compute_record

    plan = plan_run(case1_run_dir, out_dir=case1_run_dir.parent / "held_out", force=True)
    assert isinstance(plan, RunPlan)
    opened = _count_opens(monkeypatch)
    out = compute_record(plan.task(0))
    assert out.failure is None and out.rows
    assert opened == [Path(plan.records[0].source)]

"""Slices of a record (``Record.slice``): the same samples as the whole, read as slices where
the layout allows (HDF5, MAT v7.3, TDMS, memory) and whole otherwise (CSV, MAT v5).

On the code before slices (no ``Record.slice``) every segment of a long record would have had
to read its whole channels: these tests pin both the values and which reads happen.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from io_samples import counts_record
from test_io_roundtrip import LAYOUTS

from rubexp import io
from rubexp._validate import RecordError
from rubexp.record import SliceBackend

START, STOP = 1234, 2345


@pytest.mark.parametrize(("name", "fmt", "read_fmt"), LAYOUTS)
def test_a_slice_holds_the_samples_of_the_whole(tmp_path: Path, name: str, fmt: str | None,
                                                read_fmt: str) -> None:
    rec = counts_record()
    back = io.read(io.write(rec, tmp_path / name, format=fmt))
    part = back.slice(START, STOP, core=(100, 900), index=3)
    assert part.n_samples == STOP - START and part.format == read_fmt
    assert part.segment is not None
    assert (part.segment.offset, part.segment.parent_n_samples) == (START, rec.n_samples)
    assert (part.segment.core_start, part.segment.core_stop, part.segment.index) == (100, 900, 3)
    for ch in rec.channels:  # stored counts and SI values, bit for bit
        assert part.raw(ch).dtype == rec.raw(ch).dtype
        np.testing.assert_array_equal(part.raw(ch), rec.raw(ch)[START:STOP])
        np.testing.assert_array_equal(part.si(ch), rec.si(ch)[START:STOP])
    truth, whole = part.truth(), rec.truth()
    assert truth is not None and whole is not None
    np.testing.assert_array_equal(truth.arrays["whirl_hz"], whole.arrays["whirl_hz"][START:STOP])
    assert dict(truth.attrs) == dict(whole.attrs)


def test_hdf5_reads_only_the_slice(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from rubexp.io.hdf5 import HDF5Backend

    back = io.read(io.write(counts_record(), tmp_path / "r.h5"))
    calls: list[tuple[str, object]] = []
    real = HDF5Backend.read_slice
    monkeypatch.setattr(HDF5Backend, "read_channel",
                        lambda self, name: calls.append(("whole", name)))  # never asked for
    monkeypatch.setattr(HDF5Backend, "read_slice", lambda self, name, a, b: (
        calls.append(("slice", (a, b))), real(self, name, a, b))[1])
    part = back.slice(START, STOP)
    part.si("prox_x")
    assert calls == [("slice", (START, STOP))]


def test_a_slice_of_a_slice_is_a_slice_of_the_record() -> None:
    rec = counts_record()
    inner = rec.slice(1000, 2500).slice(200, 700)
    assert isinstance(inner.backend, SliceBackend)
    assert not isinstance(inner.backend.parent, SliceBackend)  # one level, not two
    assert inner.segment is not None and inner.segment.offset == 1200
    np.testing.assert_array_equal(inner.si("acc_x"), rec.si("acc_x")[1200:1700])


@pytest.mark.parametrize(("start", "stop", "core"), [(-1, 10, None), (10, 10, None),
                                                     (0, 10**6, None), (0, 100, (50, 101)),
                                                     (0, 100, (60, 60))])
def test_a_slice_outside_the_record_is_refused(start: int, stop: int,
                                               core: tuple[int, int] | None) -> None:
    with pytest.raises(RecordError, match="<memory>: (n_samples|segment): "):
        counts_record().slice(start, stop, core=core)

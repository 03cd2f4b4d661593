"""Sample records for the io tests: int16 counts with scale/offset, floats, a truth."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from rubexp.record import CHANNELS, REGIMES, Record, Truth
from rubexp.rig import load_rig, rig_to_toml

FS_HZ = 2000.0
N = 3000
UNITS = {"prox_x": "mm", "prox_y": "um", "acc_x": "g", "acc_y": "m/s^2", "gear": "V"}


def truth_for(n: int) -> Truth:
    """A truth with every kind of value a simulator writes (float, int codes, bool, scalars)."""
    k = np.arange(n)
    return Truth(
        arrays={"speed_hz": 10.0 + k / n, "whirl_hz": np.full(n, -30.5),
                "regime": (k // 7 % len(REGIMES)).astype(np.int8), "in_contact": k % 3 == 0},
        attrs={"eccentricity_m": 1.5e-5, "friction_coefficient": 0.2, "model": "penalty"},
    )


def counts_record(n: int = N, *, truth: bool = True, nominal_speed_hz: float | None = 10.0,
                  stator_present: bool = True, source: str = "<memory>") -> Record:
    """int16 counts with per-channel scale and offset (as an ADC writes them)."""
    rng = np.random.default_rng(3)
    t = np.arange(n) / FS_HZ
    chans = {
        "prox_x": np.round(12000 * np.cos(2 * np.pi * 10 * t)).astype(np.int16),
        "prox_y": np.round(12000 * np.sin(2 * np.pi * 10 * t)).astype(np.int16),
        "acc_x": rng.integers(-3000, 3000, n).astype(np.int16),
        "acc_y": rng.integers(-3000, 3000, n).astype(np.int16),
        "gear": np.where(np.sin(2 * np.pi * 600 * t) > 0, 2000, -2000).astype(np.int16),
    }
    if not stator_present:
        del chans["acc_x"], chans["acc_y"]
    scale = {"prox_x": 1e-4, "prox_y": 0.1, "acc_x": 1e-3, "acc_y": 5e-3, "gear": 2.5e-3}
    offset = {"prox_x": 0.25, "prox_y": -3.0, "acc_x": 0.0, "acc_y": 0.01, "gear": 1.0}
    return Record.from_arrays(chans, {k: UNITS[k] for k in chans}, FS_HZ,
                              stator_present=stator_present, scale=scale, offset=offset,
                              truth=truth_for(n) if truth else None,
                              nominal_speed_hz=nominal_speed_hz,
                              start_time="2024-05-01T12:00:00", description="counts",
                              extra={"sweep_direction": "up", "operator_id": 7}, source=source)


def float_record(n: int = N, *, truth: bool = False, nominal_speed_hz: float | None = 12.5,
                 stator_present: bool = True) -> Record:
    """float64 physical values, no scale/offset, random full-precision values."""
    rng = np.random.default_rng(5)
    names = CHANNELS if stator_present else ("prox_x", "prox_y", "gear")
    chans = {k: rng.standard_normal(n) * (1e-3 if k.startswith("p") else 1.0) for k in names}
    units = {"prox_x": "m", "prox_y": "m", "acc_x": "m/s^2", "acc_y": "g", "gear": "V"}
    return Record.from_arrays(chans, {k: units[k] for k in names}, FS_HZ,
                              stator_present=stator_present,
                              truth=truth_for(n) if truth else None,
                              nominal_speed_hz=nominal_speed_hz)


def make_run_dir(root: Path, rig: str = "choi1994-case1") -> Path:
    """An empty run directory with rig.toml, records/ and baseline/."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "rig.toml").write_text(rig_to_toml(load_rig(rig)))
    (root / "records").mkdir()
    (root / "baseline").mkdir()
    return root


# --- the corpus of bad inputs: each builder writes one bad file and says which field is at
# --- fault; files are generated in the test's tmp dir, never committed.
def _h5_edit(path: Path, edit: Callable[[Any], None]) -> Path:
    import h5py

    from rubexp import io

    io.write(counts_record(truth=False), path)
    with h5py.File(path, "r+") as f:
        edit(f)
    return path


def bad_truncated_h5(d: Path, fraction: float = 0.6) -> tuple[Path, str]:
    from rubexp import io

    p = io.write(float_record(n=20_000), d / "truncated.h5")
    data = p.read_bytes()
    p.write_bytes(data[: int(len(data) * fraction)])
    return p, "file"


def bad_missing_channel(d: Path) -> tuple[Path, str]:
    # a proximeter: without both there is no orbit (one accelerometer or no gear degrade)
    return _h5_edit(d / "missing_channel.h5", lambda f: f.__delitem__("channels/prox_y")), \
        "channels/prox_y"


def bad_wrong_units(d: Path) -> tuple[Path, str]:
    def edit(f: Any) -> None:
        f["channels/prox_x"].attrs["units"] = "inch"

    return _h5_edit(d / "wrong_units.h5", edit), "channels/prox_x.units"


def bad_acc_in_mm(d: Path) -> tuple[Path, str]:
    def edit(f: Any) -> None:
        f["channels/acc_x"].attrs["units"] = "mm"

    return _h5_edit(d / "acc_in_mm.h5", edit), "channels/acc_x.units"


def bad_empty_file(d: Path, name: str = "empty.h5") -> tuple[Path, str]:
    p = d / name
    p.write_bytes(b"")
    return p, "file"


def bad_csv_time(d: Path, how: str = "dropped_row") -> tuple[Path, str]:
    from rubexp import io

    p = io.write(float_record(n=500), d / f"time_{how}.csv")
    lines = p.read_text().splitlines()
    if how == "dropped_row":  # a lost sample: one step of 2/fs
        del lines[200]
        field = "time_s"
    elif how == "jitter":  # clock jitter of 40 % of a step
        t = np.arange(500) / FS_HZ
        t[1::2] += 0.4 / FS_HZ
        lines = [lines[0]] + [f"{float(t[i])!r}," + row.split(",", 1)[1]
                              for i, row in enumerate(lines[1:])]
        field = "time_s"
    elif how == "backwards":
        lines[100], lines[101] = lines[101], lines[100]
        field = "time_s"
    elif how == "rate_mismatch":  # time column at 2001 Hz, .toml says 2000 Hz
        t = np.arange(500) / (FS_HZ * 1.002)
        lines = [lines[0]] + [f"{float(t[i])!r}," + row.split(",", 1)[1]
                              for i, row in enumerate(lines[1:])]
        field = "sample_rate_hz"
    else:
        raise ValueError(how)
    p.write_text("\n".join(lines) + "\n")
    return p, field


def nan_burst_h5(d: Path) -> tuple[Path, str]:
    """Opens (metadata is fine); 50 samples of acc_x are NaN from sample 100."""
    from rubexp import io

    rec = float_record(truth=False)
    chans = {c: rec.raw(c).copy() for c in rec.channels}
    chans["acc_x"][100:150] = np.nan
    bad = Record.from_arrays(chans, {c: i.units for c, i in rec.channels.items()}, FS_HZ,
                             nominal_speed_hz=11.0)
    return io.write(bad, d / "nan_burst.h5"), "channels/acc_x"


#: Files that must fail to open, with the field named: (builder, expected field).
OPEN_FAILURES = {
    "truncated_h5": bad_truncated_h5,
    "missing_channel": bad_missing_channel,
    "wrong_units": bad_wrong_units,
    "acc_in_mm": bad_acc_in_mm,
    "empty_file": bad_empty_file,
    "csv_dropped_row": lambda d: bad_csv_time(d, "dropped_row"),
    "csv_jitter": lambda d: bad_csv_time(d, "jitter"),
    "csv_backwards": lambda d: bad_csv_time(d, "backwards"),
    "csv_rate_mismatch": lambda d: bad_csv_time(d, "rate_mismatch"),
}

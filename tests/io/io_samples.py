"""Sample records for the io tests: int16 counts with scale/offset, floats, a truth."""

from __future__ import annotations

from pathlib import Path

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

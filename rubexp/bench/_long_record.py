"""Long steady records for the memory benchmark, written block by block (never whole in memory).

The simulator holds a whole record's motion in memory (about 400 B per integrator sample), so
it cannot make the hour-long records the memory table needs. This writes an analytic steady
backward rolling instead, in the record format (HDF5, int16 counts, gzip, chunked along
time): the relative orbit a circle at the clearance (plus a hair: it presses in), whirling
at ``-a Omega / r``; the stator a small circle at the same whirl; the rotor their sum plus
its unbalance response at the speed; white sensor noise; the acquisition's analog low-pass
(a Butterworth run over the blocks with its state carried on); a 60-tooth gear's square
pulses from the shaft angle. Processing calls it backward rolling, at the true speed and
whirl.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import scipy.constants
from scipy import signal as sps

from rubexp.atomic import atomic_path
from rubexp.rig import Rig, rig_to_toml

__all__ = ["write_long_run", "BLOCK_S"]

#: Seconds written per block.
BLOCK_S = 20.0
_FULL_SCALE = {"prox": 10.0, "acc": 20.0, "gear": 10.0}  # mm, g, V for 32768 counts
_G = scipy.constants.g


def _counts(x: np.ndarray, full_scale: float) -> np.ndarray:
    return np.clip(np.round(x / full_scale * 32768.0), -32768, 32767).astype(np.int16)


def write_long_run(rig: Rig, run_dir: str | Path, duration_s: float, *,
                   speed_hz: float = 16.0, sample_rate_hz: float = 4800.0, seed: int = 0,
                   name: str = "long.h5") -> Path:
    """A run directory holding one steady backward-rolling record of ``duration_s``.

    Returns the run directory (``rig.toml`` and ``records/<name>``).
    """
    import h5py

    run = Path(run_dir)
    (run / "records").mkdir(parents=True, exist_ok=True)
    (run / "rig.toml").write_text(rig_to_toml(rig), encoding="utf-8")
    fs, n = float(sample_rate_hz), int(round(duration_s * sample_rate_hz))
    c = rig.clearance_m
    r_rel = 1.01 * c
    whirl = -rig.contact_radius_m * speed_hz / r_rel
    stator_r, unbalance = 0.05 * c, 0.1 * c
    sos = sps.butter(rig.effective_lowpass_order, rig.lowpass_hz, fs=fs, output="sos")
    zi = {k: np.zeros((sos.shape[0], 2)) for k in ("px", "py", "ax", "ay")}
    rng = np.random.default_rng(seed)
    block = int(BLOCK_S * fs)
    chunks = (min(n, 65536),)
    with atomic_path(run / "records" / name) as tmp, h5py.File(tmp, "w") as f:
        for k, v in {"rubexp_format": "record", "format_version": 1, "sample_rate_hz": fs,
                     "stator_present": True, "nominal_speed_hz": float(speed_hz),
                     "sweep_direction": "up"}.items():
            f.attrs[k] = v
        grp = f.create_group("channels")
        ds = {}
        for ch, unit, fsc in (("prox_x", "mm", "prox"), ("prox_y", "mm", "prox"),
                              ("acc_x", "g", "acc"), ("acc_y", "g", "acc"),
                              ("gear", "V", "gear")):
            d = grp.create_dataset(ch, shape=(n,), dtype=np.int16, chunks=chunks,
                                   compression="gzip", compression_opts=4, shuffle=True,
                                   fletcher32=True)
            d.attrs.update({"units": unit, "scale": _FULL_SCALE[fsc] / 32768.0,
                            "offset": 0.0})
            ds[ch] = d
        for b0 in range(0, n, block):
            b1 = min(n, b0 + block)
            t = np.arange(b0, b1) / fs
            w = np.exp(2j * math.pi * whirl * t)
            stator = stator_r * w
            rotor = stator + r_rel * w + unbalance * np.exp(2j * math.pi * speed_hz * t)
            acc = -(2 * math.pi * whirl) ** 2 * stator
            sig = {"px": rotor.real * 1e3, "py": rotor.imag * 1e3,
                   "ax": acc.real / _G, "ay": acc.imag / _G}
            sig["px"] = sig["px"] + rng.normal(0, 2e-3, b1 - b0)  # mm
            sig["py"] = sig["py"] + rng.normal(0, 2e-3, b1 - b0)
            sig["ax"] = sig["ax"] + rng.normal(0, 5e-3, b1 - b0)  # g
            sig["ay"] = sig["ay"] + rng.normal(0, 5e-3, b1 - b0)
            for k in sig:
                sig[k], zi[k] = sps.sosfilt(sos, sig[k], zi=zi[k])
            teeth = np.floor(speed_hz * t * rig.gear_teeth * 2.0) % 2  # 60 teeth, half duty
            gear = 4.0 * teeth + rng.normal(0, 0.02, b1 - b0)
            ds["prox_x"][b0:b1] = _counts(sig["px"], _FULL_SCALE["prox"])
            ds["prox_y"][b0:b1] = _counts(sig["py"], _FULL_SCALE["prox"])
            ds["acc_x"][b0:b1] = _counts(sig["ax"], _FULL_SCALE["acc"])
            ds["acc_y"][b0:b1] = _counts(sig["ay"], _FULL_SCALE["acc"])
            ds["gear"][b0:b1] = _counts(gear, _FULL_SCALE["gear"])
    return run

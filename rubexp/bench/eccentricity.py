"""Benchmark: the baseline eccentricity fit on random simulated rigs against the simulator's
truth (issue 25), in three suites of ``n_rigs`` rigs each:

``precision``
    a precision gear (tooth-spacing errors 0.05 % of a pitch) sampled at 2560 Hz: no usable
    tooth signature, so every baseline but the reference gives its 1X amplitude only; rotors
    of 6-8.5 Hz, so that the baselines (0.3-1.6 f_n) keep the 3 samples per tooth the
    simulator needs.
``anisotropic``
    supports with ``K_y / K_x`` uniform in 0.75-1 (rig.toml states the geometric mean of the
    two natural frequencies), the box's gear and rotors (10-18 Hz).
``isotropic``
    as ``anisotropic`` with ``K_y = K_x``: the anisotropy test's false alarms.

Each rig: the rotor mass, natural frequency, eccentricity (0.05-0.5 of a 0.3-2 mm clearance),
unbalance phase, spin and sensor noise (0.5-3 x the default) drawn at random; the simulator's
default baseline speeds, each after a settling of six decay times of the free rotor's
transient, ``6 / (pi eta f_n)`` (the fit's model is the steady 1X: on a 14 Hz rotor settled
3 s, 2.7 decay times, the transients bias e by -0.9 %, 2.6 of its stated sigmas, whatever
the phase information); one stator record (the run needs one). Only the eccentricity is
processed. Reported per rig: ``e / e_true - 1``, the miss in stated sigmas, the fit's source
and model, the anisotropy test's p-value, the ratio of the natural frequencies found against
the truth, and the baseline records that failed.

Run: ``nice python -m rubexp.bench.eccentricity [n_rigs] [seed] [suite ...]``.
"""

from __future__ import annotations

import math
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["run", "SUITES"]

SUITES: tuple[str, ...] = ("precision", "anisotropic", "isotropic")
#: A precision gear's tooth-spacing errors: 0.05 % of a 60-tooth pitch (rad).
PRECISION_TOOTH_ERROR_RAD = 5e-4 * 2 * math.pi / 60
#: Settling before each baseline record, in decay times of the free rotor's transient.
SETTLE_DECAY_TIMES = 6.0


def _rig(rng: np.random.Generator, suite: str) -> tuple[Any, dict[str, Any]]:
    from rubexp.rig import Rig

    fn = float(rng.uniform(6.0, 8.5) if suite == "precision" else rng.uniform(10.0, 18.0))
    c = float(rng.uniform(0.3e-3, 2.0e-3))
    draw: dict[str, Any] = {
        "rotor_mass_kg": float(np.exp(rng.uniform(np.log(0.2), np.log(1.0)))),
        "rotor_natural_frequency_hz": fn, "clearance_m": c,
        "eccentricity_m": float(rng.uniform(0.05, 0.5)) * c,
        "eccentricity_phase_rad": float(rng.uniform(0, 2 * math.pi)),
        "spin": "x_to_y" if rng.uniform() < 0.5 else "y_to_x",
        "noise": float(rng.uniform(0.5, 3.0)),
        "stiffness_ratio_y": float(rng.uniform(0.75, 1.0)) if suite == "anisotropic" else 1.0,
        "sample_rate_hz": 2560.0 if suite == "precision" else 10000.0}
    rig = Rig(name=f"ecc-{suite}", rotor_mass_kg=draw["rotor_mass_kg"],
              rotor_natural_frequency_hz=fn, rotor_loss_factor=0.02, contact_radius_m=3 * c,
              stator_mass_kg=draw["rotor_mass_kg"], stator_natural_frequency_hz=1.5 * fn,
              stator_loss_factor=0.04, clearance_m=c, eccentricity_m=draw["eccentricity_m"],
              friction_coefficient=0.2, gear_teeth=60, lowpass_order=4, spin=draw["spin"])
    return rig, draw


def _one(suite: str, seed: int, root: Path) -> dict[str, Any]:
    from rubexp.pipeline.process import process_run
    from rubexp.sim.sensors import SensorSettings
    from rubexp.sim.settings import SimSettings, SupportSettings
    from rubexp.sim.sweeps import simulate_run

    rng = np.random.default_rng(seed)
    rig, draw = _rig(rng, suite)
    sensors = SensorSettings(noise=draw["noise"], hardware_seed=seed % 2**31)
    if suite == "precision":
        sensors = sensors.replace(gear_tooth_error_rms_rad=PRECISION_TOOTH_ERROR_RAD)
    t0 = time.perf_counter()
    run_dir = simulate_run(
        rig, root / f"{suite}-{seed}", speeds_hz=[0.3 * rig.rotor_natural_frequency_hz],
        sweep="up", duration_s=1.0, min_revolutions=6.0, settle_s=0.5,
        sample_rate_hz=draw["sample_rate_hz"], noise=draw["noise"], seed=seed,
        eccentricity_phase_rad=draw["eccentricity_phase_rad"], sensor_settings=sensors,
        baseline_settle_s=SETTLE_DECAY_TIMES / (math.pi * rig.rotor_loss_factor
                                                * rig.rotor_natural_frequency_hz),
        sim_settings=SimSettings(supports=SupportSettings(draw["stiffness_ratio_y"])))
    t_sim = time.perf_counter() - t0
    res = process_run(run_dir, out_dir=run_dir / "out", only=["eccentricity"], report=False)
    ecc = res.run_level["eccentricity"]
    e_true = draw["eccentricity_m"] * 1e3
    e = ecc.get("eccentricity_mm")
    std = ecc.get("eccentricity_std_mm")
    test = ecc.get("anisotropy_test") or {}
    true_ratio = math.sqrt(1 / draw["stiffness_ratio_y"])  # f_high / f_low
    bl_fail = [f for f in res.failures if "/baseline/" in f[0] or f[0].endswith("baseline")]
    shutil.rmtree(run_dir, ignore_errors=True)
    return {"suite": suite, "seed": seed, "ky_kx": draw["stiffness_ratio_y"],
            "f_n": rig.rotor_natural_frequency_hz, "e_true_mm": e_true, "e_mm": e,
            "std_mm": std, "source": ecc.get("source"), "fit_source": ecc.get("fit_source"),
            "rel_err": None if e is None else e / e_true - 1,
            "sigmas": None if e is None or not std else (e - e_true) / std,
            "anisotropic": bool(ecc.get("anisotropic")), "p_value": test.get("p_value"),
            "shift_sigmas": test.get("eccentricity_shift_sigmas"),
            "e_iso_mm": ecc.get("isotropic_eccentricity_mm"),
            "ratio": ecc.get("natural_frequency_ratio"),
            "ratio_std": ecc.get("natural_frequency_ratio_std"), "true_ratio": true_ratio,
            "n_points": ecc.get("n_points"),
            "n_aligned": sum(bool(a) for a in ecc.get("phase_aligned") or []),
            "baseline_failures": len(bl_fail), "sim_s": t_sim}


def run(n_rigs: int = 20, seed: int = 25, suites: tuple[str, ...] = SUITES) -> str:
    """Simulate and fit ``n_rigs`` rigs of each suite; returns a table and a summary."""
    lines = []
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="bench-ecc-") as tmp:
        for suite in suites:
            for k in range(n_rigs):
                rows.append(_one(suite, seed * 1000 + k, Path(tmp)))
                r = rows[-1]
                pv = "-" if r["p_value"] is None else (
                    f"{r['p_value']:.2g} shift {r['shift_sigmas']:.2g} s")
                lines.append(
                    f"{suite:<11} seed {r['seed']:>6}  Ky/Kx {r['ky_kx']:.3f}  f_n "
                    f"{r['f_n']:5.2f}  e {r['e_true_mm']:.4f} -> "
                    + ("none" if r["e_mm"] is None else
                       f"{r['e_mm']:.4f} +- {r['std_mm']:.2g} ({100 * r['rel_err']:+.2f} %, "
                       f"{r['sigmas']:+.2f} s)")
                    + f"  {r['fit_source']} {r['n_aligned']}/{r['n_points']} aligned"
                    + f"  aniso {r['anisotropic']} p {pv}"
                    + ("" if not r["anisotropic"] else
                       f" ratio {r['ratio']:.4f} +- {r['ratio_std']:.2g} (true "
                       f"{r['true_ratio']:.4f}), isotropic fit's e "
                       f"{100 * (r['e_iso_mm'] / r['e_true_mm'] - 1):+.2f} %")
                    + f"  baseline failures {r['baseline_failures']}")
                print(lines[-1], flush=True)
    lines.append("")
    for suite in suites:
        sel = [r for r in rows if r["suite"] == suite]
        fitted = [r for r in sel if r["e_mm"] is not None and r["source"] == "baseline_fit"]
        err = np.array([abs(r["rel_err"]) for r in fitted])
        sig = np.array([abs(r["sigmas"]) for r in fitted])
        tol = 0.03 if suite == "precision" else 0.02
        aniso_expected = [r for r in sel if r["ky_kx"] < 0.95]
        iso = [r for r in sel if r["ky_kx"] == 1.0]
        lines.append(
            f"{suite}: fitted {len(fitted)}/{len(sel)}; |e err| max {100 * err.max():.2f} %, "
            f"median {100 * np.median(err):.2f} %; within {100 * tol:g} %: "
            f"{int(np.sum(err <= tol))}/{len(fitted)}; within 2 sigma: "
            f"{int(np.sum(sig <= 2))}/{len(fitted)}; both: "
            f"{int(np.sum((err <= tol) & (sig <= 2)))}/{len(fitted)}; anisotropy found where "
            f"Ky/Kx < 0.95: {sum(r['anisotropic'] for r in aniso_expected)}/"
            f"{len(aniso_expected)}; false alarms on isotropic rigs: "
            f"{sum(r['anisotropic'] for r in iso)}/{len(iso)}; baseline failures: "
            f"{sum(r['baseline_failures'] for r in sel)}")
    return "\n".join(lines)


if __name__ == "__main__":
    args = sys.argv[1:]
    n = int(args[0]) if args else 20
    s = int(args[1]) if len(args) > 1 else 25
    chosen = tuple(args[2:]) or SUITES
    print(run(n, s, chosen))

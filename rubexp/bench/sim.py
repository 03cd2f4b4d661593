"""Benchmark of the contact simulator: run time against error (``rubexp bench sim``).

Scenarios (case 1, 20 s of motion with continuous contact, e = 0.5 mm, 10 kHz output):
backward rolling at 5 Hz and backward slipping (dry whip) at 8 Hz, both started from
:meth:`SimState.backward_whirl`. Every row integrates the same model (the compiled right-hand
side of :mod:`rubexp.sim._kernel`); the reference is scipy's ``solve_ivp(LSODA)`` at
``rtol = 1e-10``, cross-checked by RK45 at ``1e-9`` and by the kernel's own DOPRI5 at ``1e-10``.

Columns: runout error = max over the run of ``| |z_r| - |z_r,ref| |`` in % of C; whirl error =
mean whirl of the relative orbit against the reference's, in %; rolling bias = mean whirl against
``-a Omega / (C + mean penetration)`` (the rolling whirl of the compliant contact), in %;
wall time of the integration alone (seconds, one core); the speed-up of the default against
the cheapest LSODA row whose runout error is no larger, measured in the same run.
"""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys
import time
from dataclasses import dataclass

import numpy as np

from rubexp.rig import Rig, load_rig
from rubexp.sim.dynamics import SimModel, build_model, kernel
from rubexp.sim.profiles import SpeedProfile
from rubexp.sim.settings import ContactSettings, IntegratorSettings, SimSettings
from rubexp.sim.state import SimState

__all__ = ["run", "Row"]

OUTPUT_RATE_HZ = 10000.0


@dataclass
class Row:
    """One benchmark row."""

    scenario: str
    method: str
    setting: str
    runout_error_pct_c: float
    whirl_error_pct: float
    rolling_bias_pct: float
    wall_s: float
    work: int
    max_penetration_pct_c: float


def _metrics(rig: Rig, speed_hz: float, rotor: np.ndarray, stator: np.ndarray
             ) -> tuple[np.ndarray, float, float]:
    d = rotor - stator
    theta = np.unwrap(np.angle(d))
    duration = (len(d) - 1) / OUTPUT_RATE_HZ
    whirl = (theta[-1] - theta[0]) / (2 * math.pi * duration)
    pen = float(np.mean(np.maximum(np.abs(d) - rig.clearance_m, 0.0)))
    rolling = -rig.contact_radius_m * speed_hz / (rig.clearance_m + pen)
    return np.abs(rotor), whirl, rolling


def _kernel_run(rig: Rig, speed_hz: float, duration_s: float, settings: SimSettings
                ) -> tuple[np.ndarray, np.ndarray, float, int]:
    k = kernel()
    model = build_model(rig, SpeedProfile.steady(speed_hz),
                        friction_coefficient=rig.friction_coefficient or 0.3,
                        eccentricity_m=rig.eccentricity_m or 0.0, eccentricity_phase_rad=0.0,
                        stator_present=True, settings=settings)
    y0 = SimState.backward_whirl(rig, speed_hz).as_vector()
    out_t = np.arange(int(round(duration_s * OUTPUT_RATE_HZ))) / OUTPUT_RATE_HZ
    args = (model.method, y0, 0.0, duration_s, out_t, model.params, model.knot_times_s,
            model.knot_speeds_hz, model.knot_revolutions, model.rtol, model.atol,
            model.step_s, model.max_step_s, model.divergence_m)
    t0 = time.perf_counter()
    _, y_out, n_steps, _, _, status = k.integrate(*args)
    wall = time.perf_counter() - t0
    if status != 0:
        return (np.full(len(out_t), np.nan + 0j), np.full(len(out_t), np.nan + 0j), wall,
                n_steps)
    return y_out[:, 0] + 1j * y_out[:, 1], y_out[:, 4] + 1j * y_out[:, 5], wall, n_steps


def _scipy_run(rig: Rig, speed_hz: float, duration_s: float, method: str, rtol: float
               ) -> tuple[np.ndarray, np.ndarray, float, int]:
    from scipy.integrate import solve_ivp

    k = kernel()
    model: SimModel = build_model(
        rig, SpeedProfile.steady(speed_hz), friction_coefficient=rig.friction_coefficient or 0.3,
        eccentricity_m=rig.eccentricity_m or 0.0, eccentricity_phase_rad=0.0,
        stator_present=True, settings=SimSettings())
    y0 = SimState.backward_whirl(rig, speed_hz).as_vector()
    out_t = np.arange(int(round(duration_s * OUTPUT_RATE_HZ))) / OUTPUT_RATE_HZ
    p, kt, kf, kr = (model.params, model.knot_times_s, model.knot_speeds_hz,
                     model.knot_revolutions)

    def fun(t: float, y: np.ndarray) -> np.ndarray:
        return k.rhs(t, y, p, kt, kf, kr)

    fun(0.0, y0)
    atol = model.atol * (rtol / model.rtol)
    t0 = time.perf_counter()
    sol = solve_ivp(fun, (0.0, duration_s), y0, method=method, rtol=rtol, atol=atol,
                    t_eval=out_t)
    wall = time.perf_counter() - t0
    y = sol.y
    return y[0] + 1j * y[1], y[4] + 1j * y[5], wall, int(sol.nfev)


def _jit_warmup_s() -> float:
    """Seconds for a fresh process to compile the kernel (empty numba cache) and run 0.1 s."""
    import tempfile

    code = ("import time; t = time.perf_counter();"
            "from rubexp.sim.dynamics import simulate_motion;"
            "from rubexp.sim.profiles import SpeedProfile;"
            "simulate_motion('choi1994-case1', SpeedProfile.steady(5.0), 0.1);"
            "print(time.perf_counter() - t)")
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=tmp)
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def _one_core() -> str:
    try:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
        return "pinned to one core"
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return "not pinned (no sched_setaffinity)"


def _format(rows: list[Row]) -> list[str]:
    head = (f"{'scenario':<16} {'method':<26} {'setting':<22} {'runout err %C':>13} "
            f"{'whirl err %':>11} {'roll bias %':>11} {'wall s':>8} {'steps/nfev':>10} "
            f"{'max pen %C':>10}")
    lines = [head, "-" * len(head)]
    for r in rows:
        bias = "" if math.isnan(r.rolling_bias_pct) else f"{r.rolling_bias_pct:+.3f}"
        lines.append(f"{r.scenario:<16} {r.method:<26} {r.setting:<22} "
                     f"{r.runout_error_pct_c:>13.4g} {r.whirl_error_pct:>11.4g} {bias:>11} "
                     f"{r.wall_s:>8.3f} {r.work:>10d} {r.max_penetration_pct_c:>10.3f}")
    return lines


def run(duration_s: float = 20.0, *, with_rk45: bool = True) -> str:
    """Run the benchmark, print the tables and return them as text."""
    pin = _one_core()
    rig = load_rig("choi1994-case1")
    c = rig.clearance_m
    default = SimSettings()
    d_int = default.integrator
    variants: list[tuple[str, str, SimSettings]] = []
    for rtol in (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-10):
        tag = " (default)" if rtol == d_int.rtol else ""
        variants.append((f"dopri5 stick-slip{tag}", f"rtol={rtol:g}",
                         dataclasses.replace(default, integrator=IntegratorSettings(
                             rtol=rtol))))
    for h in (1e-4, 5e-5, 2e-5):
        variants.append(("rk4 stick-slip", f"h={h:g} s", dataclasses.replace(
            default, integrator=IntegratorSettings(method="rk4", step_s=h))))
    for veps in (1e-2, 1e-3, 1e-4):
        variants.append(("dopri5 regularised", f"v_eps={veps:g} m/s", SimSettings(
            contact=ContactSettings(friction_model="regularised",
                                    slip_regularisation_m_s=veps))))
    variants.append(("rk4 regularised", "h=5e-05 s, v_eps=1e-3", SimSettings(
        contact=ContactSettings(friction_model="regularised", slip_regularisation_m_s=1e-3),
        integrator=IntegratorSettings(method="rk4", step_s=5e-5))))

    rows: list[Row] = []
    speedups: list[str] = []
    for scenario, speed in (("rolling 5 Hz", 5.0), ("dry whip 8 Hz", 8.0)):
        ref_r, ref_s, ref_wall, ref_work = _scipy_run(rig, speed, duration_s, "LSODA", 1e-10)
        ref_abs, ref_whirl, _ = _metrics(rig, speed, ref_r, ref_s)
        is_rolling = scenario.startswith("rolling")

        def row(method: str, setting: str, r: np.ndarray, s: np.ndarray, wall: float,
                work: int, scenario: str = scenario, speed: float = speed,
                ref_abs: np.ndarray = ref_abs, ref_whirl: float = ref_whirl,
                is_rolling: bool = is_rolling) -> Row:
            if not np.all(np.isfinite(r)):
                return Row(scenario, method, setting + " FAILED", math.nan, math.nan,
                           math.nan, wall, work, math.nan)
            rabs, whirl, rolling = _metrics(rig, speed, r, s)
            pen = float(np.max(np.abs(r - s)) - c)
            return Row(scenario, method, setting,
                       100 * float(np.max(np.abs(rabs - ref_abs))) / c,
                       100 * abs(whirl - ref_whirl) / abs(ref_whirl),
                       100 * (whirl - rolling) / abs(rolling) if is_rolling else math.nan,
                       wall, work, 100 * max(pen, 0.0) / c)

        rows.append(row("solve_ivp LSODA (reference)", "rtol=1e-10", ref_r, ref_s, ref_wall,
                        ref_work))
        lsoda: list[Row] = []
        for rtol in (1e-5, 1e-6, 1e-7, 1e-8):
            lsoda.append(row("solve_ivp LSODA", f"rtol={rtol:g}",
                             *_scipy_run(rig, speed, duration_s, "LSODA", rtol)))
        rows.extend(lsoda)
        if with_rk45:
            for rtol in (1e-6, 1e-9):
                rows.append(row("solve_ivp RK45", f"rtol={rtol:g}",
                                *_scipy_run(rig, speed, duration_s, "RK45", rtol)))
        default_row: Row | None = None
        for method, setting, settings in variants:
            rr = row(method, setting, *_kernel_run(rig, speed, duration_s, settings))
            rows.append(rr)
            if "(default)" in method:
                default_row = rr
        assert default_row is not None
        equal = [r for r in lsoda if r.runout_error_pct_c <= default_row.runout_error_pct_c]
        if equal:
            best = min(equal, key=lambda r: r.wall_s)
            speedups.append(f"{scenario}: default {default_row.wall_s:.3f} s vs LSODA "
                            f"{best.setting} {best.wall_s:.3f} s at runout error "
                            f"{best.runout_error_pct_c:.2g} <= {default_row.runout_error_pct_c:.2g}"
                            f" %C: {best.wall_s / default_row.wall_s:.1f}x faster")
        else:
            speedups.append(f"{scenario}: no LSODA row reached the default's runout error "
                            f"{default_row.runout_error_pct_c:.2g} %C (tightest LSODA "
                            f"{lsoda[-1].wall_s:.3f} s: "
                            f"{lsoda[-1].wall_s / default_row.wall_s:.1f}x slower than default)")

    # contact stiffness: cost against penetration, default integrator
    stiff_rows: list[Row] = []
    for speed, label in ((5.0, "rolling 5 Hz"), (13.0, "rolling 13 Hz")):
        for kc in (1e6, 2e6, 5e6, 1e7, 2e7, 5e7):
            st = SimSettings(contact=ContactSettings(contact_stiffness_n_m=kc))
            r, s, wall, work = _kernel_run(rig, speed, duration_s, st)
            _, whirl, _ = _metrics(rig, speed, r, s)
            nominal = -rig.contact_radius_m * speed / c
            pen = float(np.max(np.abs(r - s)) - c)
            stiff_rows.append(Row(label, "dopri5 stick-slip", f"k_c={kc:g} N/m", math.nan,
                                  math.nan, 100 * (whirl - nominal) / abs(nominal), wall, work,
                                  100 * pen / c))
    warm = _jit_warmup_s()
    lines = [f"rubexp bench sim: case 1, {duration_s:g} s of motion per row, "
             f"output {OUTPUT_RATE_HZ:g} Hz, {pin}", ""]
    lines += _format(rows)
    lines += ["", "Speed-up of the default at equal (or better) runout error, same run:"]
    lines += ["  " + s for s in speedups]
    lines += ["", "Contact stiffness (roll bias here: mean whirl against the rigid -a Omega / C):"]
    lines += _format(stiff_rows)
    lines += ["", f"JIT warm-up (fresh process, empty numba cache, incl. imports and a 0.1 s "
                  f"run): {warm:.2f} s; later processes load the cached kernel."]
    text = "\n".join(lines)
    print(text)
    return text


if __name__ == "__main__":  # pragma: no cover
    run()

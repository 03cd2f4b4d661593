"""The runout figure's free-rotor line from an anisotropic baseline fit: the ellipse's
semi-major axis, checked against the orbit of two independent 1-DOF axes."""

from __future__ import annotations

import numpy as np
import pandas as pd

from rubexp.analysis.eccentricity_aniso import run_json_free_radius_m
from rubexp.report.fig_runout import runout_theory_lines
from rubexp.rig import load_rig

RIG = load_rig("choi1994-case1")
ECC = {"anisotropic": True, "eccentricity_mm": 0.5, "natural_frequency_hz": 11.7,
       "loss_factor": 0.02, "phase_rad": 0.3, "natural_frequency_ratio": 1.12}


def _orbit_max_radius_m(speed_hz: float) -> float:
    """Largest radius of the sampled orbit of x and y, each its own 1-DOF oscillator."""
    f0, ratio = ECC["natural_frequency_hz"], ECC["natural_frequency_ratio"]
    fx, fy = f0 / np.sqrt(ratio), f0 * np.sqrt(ratio)
    g = ECC["loss_factor"] * f0
    e = ECC["eccentricity_mm"] * 1e-3
    hx = speed_hz**2 / (fx**2 - speed_hz**2 + 1j * g * speed_hz)
    hy = speed_hz**2 / (fy**2 - speed_hz**2 + 1j * g * speed_hz)
    t = np.linspace(0.0, 1.0 / speed_hz, 20001)
    force = e * np.exp(1j * (2 * np.pi * speed_hz * t + ECC["phase_rad"]))
    # each axis answers its own component of the rotating unbalance force
    x = (hx * force).real
    y = (hy * (-1j) * force).real
    return float(np.max(np.hypot(x, y)))


def test_free_line_is_the_ellipse_semi_major_axis() -> None:
    radius = run_json_free_radius_m(ECC)
    assert radius is not None
    speeds = np.array([5.0, 10.5, 11.7, 13.0, 20.0])
    lines, _ = runout_theory_lines(RIG, speeds, 0.5e-3, 0.3, radius)
    for f, drawn_mm in zip(speeds, lines["rotor_free"][:, 1], strict=True):
        assert abs(drawn_mm / (_orbit_max_radius_m(f) * 1e3) - 1) < 1e-6


def test_isotropic_fit_keeps_the_rigs_jeffcott_line() -> None:
    assert run_json_free_radius_m({**ECC, "anisotropic": False}) is None
    assert run_json_free_radius_m(None) is None
    speeds = np.array([5.0, 11.7])
    iso, _ = runout_theory_lines(RIG, speeds, 0.5e-3, 0.3)
    aniso, _ = runout_theory_lines(RIG, speeds, 0.5e-3, 0.3, run_json_free_radius_m(ECC))
    # at the mean natural frequency the split resonance is lower than the single one
    assert aniso["rotor_free"][1, 1] < iso["rotor_free"][1, 1]
    assert not pd.isna(iso["rotor_free"]).any()

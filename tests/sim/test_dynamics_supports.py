"""Anisotropic rotor supports: each axis answers the unbalance with its own stiffness."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rubexp._validate import SettingsError
from rubexp.rig import load_rig
from rubexp.sim.dynamics import simulate_motion
from rubexp.sim.profiles import SpeedProfile
from rubexp.sim.settings import SimSettings, SupportSettings

CASE1 = load_rig("choi1994-case1")
FS = 2000.0


def _axis_amplitude(stiffness_n_m: float, speed_hz: float, e_m: float) -> float:
    """Steady 1X amplitude of one axis of a free Jeffcott rotor: e W^2 M / |D(W)|."""
    w = 2 * math.pi * speed_hz
    d = complex(stiffness_n_m - CASE1.rotor_mass_kg * w**2, CASE1.rotor_damping_ns_m * w)
    return e_m * CASE1.rotor_mass_kg * w**2 / abs(d)


@pytest.mark.parametrize("ratio", [1.0, 0.8])
def test_free_rotor_axes_follow_their_own_stiffness(ratio: float) -> None:
    # 11 Hz sits between the two axes' natural frequencies at ratio 0.8 (10.9 and 12.4 Hz
    # about the geometric mean 11.7 Hz), where the axes differ most; settle 14 s: the
    # start-up transient decays as exp(-0.735 t) to 3e-5
    settings = SimSettings(supports=SupportSettings(stiffness_ratio_y=ratio))
    e_m = 0.5e-3
    motion, _ = simulate_motion(CASE1, SpeedProfile.steady(11.0), 2.0, settle_s=14.0,
                                stator_present=False, output_rate_hz=FS, settings=settings)
    kx, ky = settings.supports.rotor_stiffness_n_m(CASE1.rotor_stiffness_n_m)
    assert kx * ky == pytest.approx(CASE1.rotor_stiffness_n_m**2, rel=1e-12)
    z = motion.rotor_m
    # half the peak-to-peak of each axis over whole periods: the 1X amplitude to ~1e-4
    for part, k in ((z.real, kx), (z.imag, ky)):
        measured = 0.5 * (part.max() - part.min())
        assert measured == pytest.approx(_axis_amplitude(k, 11.0, e_m), rel=2e-3)


def test_anisotropic_orbit_is_an_ellipse_isotropic_a_circle() -> None:
    out = []
    for ratio in (1.0, 0.8):
        settings = SimSettings(supports=SupportSettings(stiffness_ratio_y=ratio))
        motion, _ = simulate_motion(CASE1, SpeedProfile.steady(11.0), 1.0, settle_s=14.0,
                                    stator_present=False, output_rate_hz=FS,
                                    settings=settings)
        r = np.abs(motion.rotor_m)
        out.append((r.max() - r.min()) / r.mean())
    assert out[0] < 1e-3 < 0.05 < out[1]


@pytest.mark.parametrize("bad", [0.0, -1.0, 10.0, math.nan])
def test_bad_ratio_is_refused(bad: float) -> None:
    with pytest.raises(SettingsError, match="stiffness_ratio_y"):
        SupportSettings(stiffness_ratio_y=bad)

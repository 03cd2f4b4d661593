"""Shared fixtures: analytic motions and small simulated records and run directories.

Fixtures
--------
make_motion
    Factory for an analytic :class:`~rubexp.sim.motion.Motion` (circular whirl of rotor and
    stator at known radius and frequency, constant speed) - no integrator involved.
clean_record, dirty_record
    The same analytic backward-rolling motion measured with an ideal sensor chain
    (``SensorSettings.ideal()``) and with the default chain at noise level 1 plus a missing and
    an extra gear pulse.
case1_run_dir, case2_run_dir
    Session-scoped small run directories written by :func:`rubexp.sim.sweeps.simulate_run`:
    4, 8 and 12 Hz stepped up then down (1 s records, 2 s at 4 Hz for the 8 revolutions
    that processing needs, at 4 kHz, seed 7, backward-whirl taps
    where the paper saw them: case 1 at 8 Hz on the way up and at 12 Hz before the
    coast-down, case 2 at 8 Hz), stator-free baselines at 6 and 16 Hz; skipped while the
    dynamics or io packages are missing.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from rubexp.record import REGIMES, Record
from rubexp.rig import load_rig
from rubexp.sim.motion import Motion


def pytest_configure(config: pytest.Config) -> None:
    """The shared figure cache (rubexp.report.theory_cache) in a folder of the session's own,
    also for the command lines the tests start: tests never read or fill a user's cache."""
    config._rubexp_cache = tempfile.mkdtemp(prefix="rubexp-test-cache-")  # type: ignore[attr-defined]
    os.environ["RUBEXP_CACHE_DIR"] = config._rubexp_cache  # type: ignore[attr-defined]


def pytest_unconfigure(config: pytest.Config) -> None:
    shutil.rmtree(getattr(config, "_rubexp_cache", ""), ignore_errors=True)

MakeMotion = Callable[..., Motion]


def analytic_motion(
    *,
    speed_hz: float = 10.0,
    whirl_hz: float = -30.0,
    rotor_radius_m: float = 0.5e-3,
    stator_radius_m: float = 0.1e-3,
    stator_phase_rad: float = 0.0,
    duration_s: float = 1.0,
    sample_rate_hz: float = 10000.0,
    regime: str = "backward_rolling",
    in_contact: bool = True,
    t0_s: float = 0.0,
) -> Motion:
    """A circular whirl at constant speed, in the spin frame: ``z = R exp(i 2 pi w t)``."""
    n = int(round(duration_s * sample_rate_hz))
    t = t0_s + np.arange(n) / sample_rate_hz
    w = 2 * math.pi * whirl_hz
    rotor = rotor_radius_m * np.exp(1j * w * t)
    stator = stator_radius_m * np.exp(1j * (w * t + stator_phase_rad))
    return Motion(
        sample_rate_hz=sample_rate_hz, time_s=t, rotor_m=rotor, stator_m=stator,
        rotor_velocity_m_s=1j * w * rotor, stator_velocity_m_s=1j * w * stator,
        stator_acceleration_m_s2=-(w**2) * stator, shaft_angle_rad=2 * math.pi * speed_hz * t,
        speed_hz=np.full(n, speed_hz), normal_force_n=np.zeros(n),
        tangential_force_n=np.zeros(n), slip_velocity_m_s=np.zeros(n),
        in_contact=np.full(n, in_contact), regime=np.full(n, REGIMES.index(regime), np.int8),
        whirl_hz=np.full(n, whirl_hz), attrs={"eccentricity_m": 0.0},
    )


@pytest.fixture
def make_motion() -> MakeMotion:
    """Factory: ``make_motion(speed_hz=..., whirl_hz=..., rotor_radius_m=..., ...)``."""
    return analytic_motion


@pytest.fixture(scope="session")
def clean_record() -> Record:
    """Analytic backward rolling (10 Hz spin, -30 Hz whirl) through an ideal sensor chain."""
    from rubexp.sim.sensors import SensorSettings, measure

    rig = load_rig("choi1994-case1")
    return measure(analytic_motion(duration_s=1.05), rig, SensorSettings.ideal(),
                   np.random.default_rng(0), warmup_s=0.05, nominal_speed_hz=10.0)


@pytest.fixture(scope="session")
def dirty_record() -> Record:
    """The same motion through the default chain (noise 1), one missing and one extra pulse."""
    from rubexp.sim.sensors import SensorSettings, measure

    rig = load_rig("choi1994-case1")
    settings = SensorSettings(gear_missing_pulses=1, gear_extra_pulses=1)
    return measure(analytic_motion(duration_s=1.05), rig, settings, np.random.default_rng(1),
                   warmup_s=0.05, nominal_speed_hz=10.0)


def _small_run(tmp_path_factory: pytest.TempPathFactory, case: str) -> Path:
    pytest.importorskip("rubexp.sim.dynamics")
    pytest.importorskip("rubexp.io")
    from rubexp.sim.sweeps import paper_triggers, simulate_run

    out = tmp_path_factory.mktemp(case) / "run"
    return simulate_run(case, out, speeds_hz=(4.0, 8.0, 12.0), sweep="both", duration_s=1.0,
                        min_revolutions=8.0, settle_s=0.5, sample_rate_hz=4000.0, noise=1.0, seed=7,
                        baseline_speeds_hz=(6.0, 16.0), baseline_settle_s=2.0,
                        eccentricity_phase_rad=0.7, **paper_triggers(load_rig(case)))


@pytest.fixture(scope="session")
def case1_run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small simulated case-1 run directory (rig.toml, records/, baseline/)."""
    return _small_run(tmp_path_factory, "choi1994-case1")


@pytest.fixture(scope="session")
def case2_run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small simulated case-2 run directory (rig.toml, records/, baseline/)."""
    return _small_run(tmp_path_factory, "choi1994-case2")

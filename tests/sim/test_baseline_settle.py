"""The default settling of a simulated baseline step leaves the free rotor's start-up ringing
below the proximeters' noise (issue 27: the README's case-2 example warned that its
eccentricity fit was 0.994 x rig.toml's, on calibrated data, because 3 s of settling left
4.5 % of the ringing at the rotor's natural frequency in every baseline record)."""

from __future__ import annotations

import numpy as np
import pytest

from rubexp import load_rig
from rubexp.sim.dynamics import simulate_motion
from rubexp.sim.profiles import SpeedProfile
from rubexp.sim.sensors import SensorSettings
from rubexp.sim.sweeps import MIN_BASELINE_SETTLE_S, free_settle_s
from rubexp.theory.jeffcott import jeffcott_response


def _ringing_mm(rig_name: str, speed_hz: float, settle_s: float) -> float:
    """Largest departure of the free rotor's orbit radius from the steady unbalance
    response over the 1 s after ``settle_s`` from rest: the ringing left (phase-free: the
    ringing at f_n beats with the 1X, so the radius swings by the ringing's amplitude)."""
    rig = load_rig(rig_name)
    motion, _ = simulate_motion(rig, SpeedProfile.steady(speed_hz), 1.0, settle_s=settle_s,
                                stator_present=False, output_rate_hz=2000.0)
    steady = abs(complex(jeffcott_response(rig, speed_hz)))
    return 1e3 * float(np.max(np.abs(np.abs(motion.rotor_m) - steady)))


@pytest.mark.parametrize(("rig_name", "speed_hz"), [("choi1994-case2", 14.44)])
def test_default_settle_leaves_ringing_below_the_probe_noise(rig_name: str,
                                                             speed_hz: float) -> None:
    rig = load_rig(rig_name)
    settings = SensorSettings()
    settle = free_settle_s(rig, settings)
    noise_mm = settings.prox_noise_mm
    assert settle > MIN_BASELINE_SETTLE_S
    assert _ringing_mm(rig_name, speed_hz, settle) < noise_mm
    # the former default left many times the noise (so the check can fail)
    assert _ringing_mm(rig_name, speed_hz, MIN_BASELINE_SETTLE_S) > 10 * noise_mm

"""``rotor_whirl_line_mm``: the rotor orbit's own line at the whirl (issue 30, issue 26's runout
figure defect).

In full rub the whirl is found on the relative orbit, whose line sits at the clearance
(``whirl_amplitude_mm``); the rotor's whirl radius, which the theory's Eq. 7 predicts, is the
rotor orbit's line at that whirl. An analytic slipping state of case 1 (Eq. 4-7 at the
friction-limited whirl, 2.43 mm rotor, 1.46 mm stator, the relative orbit at C = 1.035 mm)
with the 1X of full rub on both, through the default (noisy) sensor chain.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rubexp import theory
from rubexp.pipeline import record_work  # noqa: F401  (registers the products)
from rubexp.pipeline.graph import Context
from rubexp.pipeline.settings import ProcessSettings
from rubexp.record import REGIMES
from rubexp.rig import load_rig
from rubexp.sim.motion import Motion
from rubexp.sim.sensors import SensorSettings, measure

FS = 4800.0
CASE1 = load_rig("choi1994-case1")


def _slipping_motion(speed_hz: float, duration_s: float) -> Motion:
    w_hz = theory.slipping_whirl_friction_hz(CASE1)
    assert w_hz is not None
    fr = theory.full_rub(CASE1, w_hz)
    x1 = float(theory.contact_1x_m(CASE1, speed_hz))
    t = np.arange(int(duration_s * FS)) / FS
    w, om = 2 * math.pi * w_hz, 2 * math.pi * speed_hz
    whirl = np.exp(1j * w * t)
    one_x = x1 * np.exp(1j * om * t)
    rotor = float(fr.rotor_runout_m) * whirl + one_x
    stator = float(fr.stator_runout_m) * np.exp(1j * float(fr.gamma_rad)) * whirl + one_x
    rv = 1j * w * (rotor - one_x) + 1j * om * one_x
    sv = 1j * w * (stator - one_x) + 1j * om * one_x
    sa = -(w**2) * (stator - one_x) - om**2 * one_x
    n = t.size
    return Motion(
        sample_rate_hz=FS, time_s=t, rotor_m=rotor, stator_m=stator, rotor_velocity_m_s=rv,
        stator_velocity_m_s=sv, stator_acceleration_m_s2=sa, shaft_angle_rad=om * t,
        speed_hz=np.full(n, speed_hz), normal_force_n=np.full(n, float(fr.normal_force_n)),
        tangential_force_n=np.full(n, float(fr.tangential_force_n)),
        slip_velocity_m_s=np.full(n, CASE1.contact_radius_m * om + CASE1.clearance_m * w),
        in_contact=np.full(n, True),
        regime=np.full(n, REGIMES.index("backward_slipping"), np.int8),
        whirl_hz=np.full(n, w_hz), attrs={"eccentricity_m": CASE1.eccentricity_m})


def test_rotor_whirl_line_is_the_rotors_whirl_radius() -> None:
    """Within 1 % of Eq. 7's rotor radius (the sensors' noise and gain tolerances are well
    under that on a 2.4 mm line), while the relative orbit's line is the clearance."""
    speed = 7.0
    rec = measure(_slipping_motion(speed, 2.1), CASE1, SensorSettings(),
                  np.random.default_rng(5), sample_rate_hz=FS, warmup_s=0.05,
                  nominal_speed_hz=speed)
    rctx = Context("record", Context("run", rig=CASE1, settings=ProcessSettings(),
                                     baseline=[]), raw_record=rec)
    (i0, i1), *_ = rctx.get("windows").bounds
    row = dict(Context("window", rctx, bounds=(i0, i1)).get("whirl"))
    w_f = theory.slipping_whirl_friction_hz(CASE1)
    assert float(row["whirl_hz"]) == pytest.approx(w_f, abs=0.2)
    r_r = float(theory.full_rub(CASE1, w_f).rotor_runout_m) * 1e3
    assert float(row["rotor_whirl_line_mm"]) == pytest.approx(r_r, rel=0.01)
    assert float(row["whirl_amplitude_mm"]) == pytest.approx(CASE1.clearance_m * 1e3, rel=0.02)

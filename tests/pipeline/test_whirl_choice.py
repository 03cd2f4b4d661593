"""Which motion is the whirl: the one that spans the clearance (issue 10).

Two records where the strongest line of an orbit is not it, each of which the code before
this rule got wrong:

* a contact point that turns round the bore at -38 Hz with a stick-slip swing of its angle
  (a phase modulation at 52 Hz): the relative orbit's strongest line is then a side line at
  +14 Hz (forward), though the rotor turns backward at the bore all the time;
* no rub, and the stator ringing (backward, at its natural frequency) with more amplitude
  than the rotor's unbalance response: the gap opens and closes with the stator, and the
  relative orbit's angle turns with it, while the rotor orbit's strongest line is the 1X.

And the guard beside the second: with a quiet stator the rotor's own 1X stays the whirl (the
stator's integrated accelerometer noise near the high-pass is no line).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rubexp.analysis.kinematics import block_rates
from rubexp.pipeline import record_work  # noqa: F401  (registers the products)
from rubexp.pipeline.graph import Context
from rubexp.pipeline.settings import ProcessSettings
from rubexp.record import REGIMES, Record
from rubexp.rig import load_rig
from rubexp.sim.motion import Motion

FS = 10000.0


def test_block_rates_find_the_mean_turn_of_a_swinging_contact_point() -> None:
    t = np.arange(int(2.0 * FS)) / FS
    z = np.exp(1j * (2 * math.pi * -38.0 * t + 1.8 * np.sin(2 * math.pi * 52.0 * t)))
    spec = np.abs(np.fft.fft(z * np.hanning(t.size)))
    f = np.fft.fftfreq(t.size, 1 / FS)
    assert f[np.argmax(spec)] > 0  # the strongest line is a forward side line
    rates = block_rates(z, FS, int(2 * FS / 40.0))
    # the blocks' rates spread round the mean turn; the mean over whole blocks is the turn
    lo, hi = np.percentile(rates, [25, 75])
    assert lo < -38.0 < hi
    assert abs(float(np.mean(rates)) + 38.0) < 0.05
    # a steady turn: every block at the rate
    steady = block_rates(np.exp(2j * math.pi * 12.5 * t), FS, 300)
    np.testing.assert_allclose(steady, 12.5, rtol=1e-9)


def _motion(rotor: np.ndarray, stator: np.ndarray, speed_hz: float, *, contact: bool,
            regime: str, whirl_hz: float) -> Motion:
    n = rotor.size
    t = np.arange(n) / FS
    d = np.gradient
    rv, sv = d(rotor, 1 / FS), d(stator, 1 / FS)
    return Motion(
        sample_rate_hz=FS, time_s=t, rotor_m=rotor, stator_m=stator, rotor_velocity_m_s=rv,
        stator_velocity_m_s=sv, stator_acceleration_m_s2=d(sv, 1 / FS),
        shaft_angle_rad=2 * math.pi * speed_hz * t, speed_hz=np.full(n, speed_hz),
        normal_force_n=np.zeros(n), tangential_force_n=np.zeros(n),
        slip_velocity_m_s=np.zeros(n), in_contact=np.full(n, contact),
        regime=np.full(n, REGIMES.index(regime), np.int8), whirl_hz=np.full(n, whirl_hz),
        attrs={"eccentricity_m": 0.0})


def _whirl(rec: Record) -> dict[str, object]:
    rig = load_rig("choi1994-case1")
    rctx = Context("record", Context("run", rig=rig, settings=ProcessSettings(), baseline=[]),
                   raw_record=rec)
    (i0, i1), *_ = rctx.get("windows").bounds
    return dict(Context("window", rctx, bounds=(i0, i1)).get("whirl"))


def _measure(motion: Motion, speed_hz: float, seed: int) -> Record:
    from rubexp.sim.sensors import SensorSettings, measure

    return measure(motion, load_rig("choi1994-case1"), SensorSettings(),
                   np.random.default_rng(seed), sample_rate_hz=FS, warmup_s=0.05,
                   nominal_speed_hz=speed_hz)


def test_the_whirl_is_where_the_contact_point_turns() -> None:
    rig = load_rig("choi1994-case1")
    speed = 40.0
    t = np.arange(int(2.55 * FS)) / FS
    phase = 2 * math.pi * -38.0 * t + 1.8 * np.sin(2 * math.pi * 52.0 * t)
    rotor = rig.clearance_m * 1.002 * np.exp(1j * phase)
    w = _whirl(_measure(_motion(rotor, np.zeros_like(rotor), speed, contact=True,
                                regime="partial_rub", whirl_hz=-38.0), speed, 1))
    assert w["whirl_source"] == "rate"
    assert abs(float(w["whirl_hz"]) + 38.0) <= 0.5  # within one bin of the 2 s window
    assert float(w["directivity"]) < 0


@pytest.mark.parametrize("stator_um", [60.0, 0.0])
def test_a_ringing_stator_is_the_whirl_when_nothing_rubs(stator_um: float) -> None:
    speed, fs_hz = 4.4, -9.0
    t = np.arange(int(3.05 * FS)) / FS
    rotor = 12e-6 * np.exp(2j * math.pi * speed * t)
    # decaying at 0.05 Hz (a loss factor of 0.011)
    stator = stator_um * 1e-6 * np.exp((2j * math.pi * fs_hz - 2 * math.pi * 0.05) * t)
    w = _whirl(_measure(_motion(rotor, stator, speed, contact=False, regime="no_rub",
                                whirl_hz=fs_hz), speed, 2))
    if stator_um:
        assert w["whirl_source"] == "relative"
        assert abs(float(w["whirl_hz"]) - fs_hz) <= 0.5
    else:
        assert w["whirl_source"] == "rotor"
        assert abs(float(w["whirl_hz"]) - speed) <= 0.5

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


def _measure_track(motion: Motion, speed_hz: float, seed: int, **track: object) -> Record:
    from rubexp.sim.sensors import SensorSettings, measure

    return measure(motion, load_rig("choi1994-case1"), SensorSettings(**track),  # type: ignore[arg-type]
                   np.random.default_rng(seed), sample_rate_hz=FS, warmup_s=0.05,
                   nominal_speed_hz=speed_hz)


#: A probe track with no 1X runout and 2X (mechanical 2 um, electrical 3 um) and 3X (2 um):
#: at slow roll these rival a small unbalance response.
_TRACK = {"mechanical_runout_mm": (0.0, 0.002), "electrical_runout_mm": (0.0, 0.003, 0.002)}


@pytest.mark.parametrize("phase_rad", [0.0, 1.3, 2.6, 4.4])
def test_out_of_contact_the_runout_of_the_probe_track_is_no_whirl(phase_rad: float) -> None:
    # slow roll, no rub: the rotor turns at 1X with 1.5 um; the probes' 2X and 3X track
    # runout (+-2X lines of about 2.5 um each, a 2 um circle at 3X) is stronger than that
    speed = 2.3
    t = np.arange(int(5.05 * FS)) / FS
    rotor = 1.5e-6 * np.exp(1j * (2 * math.pi * speed * t + phase_rad))
    track = dict(_TRACK, mechanical_runout_phase_rad=(0.0, phase_rad),
                 electrical_runout_phase_rad=(0.0, 2.0 - phase_rad, phase_rad + 1.0))
    rec = _measure_track(_motion(rotor, np.zeros_like(rotor), speed, contact=False,
                                 regime="no_rub", whirl_hz=speed), speed, 3, **track)
    w = _whirl(rec)
    assert w["whirl_source"] == "rotor"
    assert abs(float(w["whirl_hz"]) - speed) <= 0.2  # the 1X (a bin of the 5 s window)
    # the track's lines are there and stronger than the motion (what made this go wrong)
    assert max(float(w["x2_forward_mm"]), float(w["x2_backward_mm"]),
               float(w["x3_forward_mm"]), float(w["x3_backward_mm"])) > float(
        w["x1_forward_mm"])


def test_out_of_contact_a_free_whirl_beside_a_multiple_stays_the_whirl() -> None:
    # no rub, a backward free whirl at -12.07 Hz (2.37X) with 20 um: not a multiple of the
    # speed, so it is the whirl though the track's 2X and 3X lines are there too
    speed, free_hz = 5.09, -12.07
    t = np.arange(int(3.05 * FS)) / FS
    rotor = 2e-6 * np.exp(2j * math.pi * speed * t) + 20e-6 * np.exp(
        (2j * math.pi * free_hz - 2 * math.pi * 0.05) * t)
    rec = _measure_track(_motion(rotor, np.zeros_like(rotor), speed, contact=False,
                                 regime="no_rub", whirl_hz=free_hz), speed, 4, **_TRACK)
    w = _whirl(rec)
    assert abs(float(w["whirl_hz"]) - free_hz) <= 0.4


def test_choose_whirl_passes_over_multiples_only_out_of_contact() -> None:
    from rubexp.analysis.whirl import choose_whirl
    from rubexp.signal.spectrum import full_spectrum

    fs, speed = 2000.0, 4.0
    t = np.arange(int(4.0 * fs)) / fs
    # 1X forward 1 um; a backward circle at exactly -3X with 3 um (a track's 3-lobe runout,
    # or in contact a rolling whirl with a/C = 3)
    z = 1e-6 * np.exp(2j * math.pi * speed * t) + 3e-6 * np.exp(-2j * math.pi * 3 * speed * t)
    spec = full_spectrum(z, fs)
    kw = {"min_whirl_hz": 0.5, "min_clearance_fraction": 0.05}
    assert abs(choose_whirl(spec, speed, 1e-3, **kw).peak.whirl_hz + 3 * speed) < 0.05
    out = choose_whirl(spec, speed, 1e-3, out_of_contact=True, **kw)
    assert abs(out.peak.whirl_hz - speed) < 0.05
    assert out.reason == "1X dominant (track runout at -3X passed over)"
    # a line 1.5 bins off the multiple is no runout line: it stays
    off = -3 * speed - 1.5 / 4.0
    z2 = 1e-6 * np.exp(2j * math.pi * speed * t) + 3e-6 * np.exp(2j * math.pi * off * t)
    got = choose_whirl(full_spectrum(z2, fs), speed, 1e-3, out_of_contact=True, **kw)
    assert abs(got.peak.whirl_hz - off) < 0.05

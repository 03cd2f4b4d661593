"""Run directories: the plan of a sweep, what simulate_run writes, and that it reads back."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rubexp._validate import SettingsError
from rubexp.rig import load_rig
from rubexp.sim import sweeps
from rubexp.sim.sensors import SensorSettings, measure
from rubexp.sim.sweeps import (
    default_baseline_speeds,
    paper_triggers,
    plan_run,
    simulate_run,
    speed_range,
)

CASE1 = load_rig("choi1994-case1")
CASE2 = load_rig("choi1994-case2")

io = pytest.importorskip("rubexp.io")


# --- planning (pure) -----------------------------------------------------------------------
def test_speed_range_includes_stop() -> None:
    assert speed_range(2.0, 20.0, 0.5) == tuple(2.0 + 0.5 * k for k in range(37))
    assert speed_range(2.0, 3.05, 0.5) == (2.0, 2.5, 3.0)
    with pytest.raises(SettingsError, match="below start"):
        speed_range(5.0, 2.0, 1.0)
    with pytest.raises(SettingsError):
        speed_range(2.0, 5.0, 0.0)


@given(start=st.floats(0.5, 10.0), span=st.floats(0.0, 15.0), step=st.floats(0.05, 3.0))
def test_speed_range_law(start: float, span: float, step: float) -> None:
    # law: equally spaced from start, never beyond stop, and the next grid point would be
    stop = start + span
    s = speed_range(start, stop, step)
    assert s[0] == pytest.approx(start)
    assert s[-1] <= stop + 1e-9 * step + 1e-9
    assert s[-1] + step > stop - 1e-9 * step - 1e-9
    np.testing.assert_allclose(np.diff(s), step, rtol=1e-6, atol=1e-9)


def test_plan_both_with_paper_triggers() -> None:
    plans = plan_run(CASE1, speeds_hz=[2.0, 4.0, 4.5, 6.0], sweep="both",
                     baseline_speeds_hz=[5.0, 15.0], **paper_triggers(CASE1))
    recs = [p for p in plans if p.folder == "records"]
    assert [(p.direction, p.start_hz) for p in recs] == [
        ("up", 2.0), ("up", 4.0), ("up", 4.5), ("up", 6.0),
        ("down", 6.0), ("down", 4.5), ("down", 4.0), ("down", 2.0)]
    # case 1: tapped at the first run-up step >= 4.1 Hz and at the top before the coast-down
    assert [p.tap for p in recs] == [False, False, True, False, True, False, False, False]
    # one continuous history: each step starts from the previous speed
    assert [p.previous_hz for p in recs] == [None, 2.0, 4.0, 4.5, 6.0, 6.0, 4.5, 4.0]
    assert [p.step_index for p in recs] == [0, 1, 2, 3, 0, 1, 2, 3]
    names = [p.filename_stem for p in recs]
    assert names == sorted(names) and names[2] == "002_up_04.50hz"
    base = [p for p in plans if p.folder == "baseline"]
    assert [p.stator_present for p in base] == [False, False]
    assert [p.continues for p in base] == [False, True]


def test_plan_case2_and_ramp() -> None:
    trig = paper_triggers(CASE2)
    assert trig == {"backward_trigger_hz": 7.0, "coast_down_from": "continue"}
    plans = plan_run(CASE2, speeds_hz=[3.0, 12.0], sweep="both", ramp=True, baseline=False,
                     **trig)
    assert [(p.direction, p.start_hz, p.stop_hz, p.tap, p.tap_hz) for p in plans] == [
        ("ramp", 3.0, 12.0, True, 7.0), ("ramp", 12.0, 3.0, False, None)]
    assert plans[0].nominal_speed_hz is None
    with pytest.raises(SettingsError, match="sweep"):
        plan_run(CASE2, speeds_hz=[3.0], sweep="sideways")


@pytest.mark.parametrize("rig", [CASE1, CASE2], ids=["case1", "case2"])
def test_default_baseline_spans_natural_frequency(rig) -> None:
    # a Jeffcott fit needs points on both sides of f_n; the closest ones 13-15 % away keep
    # the runout at a few eccentricities (r^2 / |1 - r^2| <= 3.3); speeds are rounded to
    # 0.01 Hz, which may move them 0.005 Hz closer
    s = default_baseline_speeds(rig, 20.0)
    fn = rig.rotor_natural_frequency_hz
    below, above = [f for f in s if f < fn], [f for f in s if f > fn]
    assert len(below) >= 4 and len(above) >= 1
    assert min(abs(f / fn - 1) for f in s) >= 0.13 - 0.005 / fn - 1e-12
    assert max(s) <= 20.0
    with pytest.raises(SettingsError, match="baseline"):
        default_baseline_speeds(rig, 0.5 * fn)


# --- the written run directory ---------------------------------------------------------------
def test_run_reads_back(case1_run_dir: Path) -> None:
    run = io.read_run(case1_run_dir)
    assert run.failures == ()
    assert run.rig == CASE1
    assert len(run.records) == 6 and len(run.baseline) == 2
    assert sorted(r.nominal_speed_hz for r in run.records) == [4, 4, 8, 8, 12, 12]
    for rec in run.records:
        assert rec.stator_present and rec.has("acc_x")
        # 1 s records, stretched to the 8 revolutions processing needs (2 s at 4 Hz)
        expected_s = max(1.0, 8.0 / rec.nominal_speed_hz)
        assert rec.sample_rate_hz == 4000.0 and rec.n_samples == round(4000 * expected_s)
        assert rec.extra["sweep_direction"] in ("up", "down")
        assert rec.raw("prox_x").dtype == np.int16
        assert rec.channels["prox_x"].units == "mm" and rec.channels["acc_x"].units == "g"
    for rec in run.baseline:
        assert not rec.stator_present and not rec.has("acc_x")
        assert set(rec.truth().regime_names()) == {"no_rub"}


def test_taps_give_backward_whirl(case1_run_dir: Path) -> None:
    # the coast-down starts tapped into backward whirl at 12 Hz: rolling whirls at
    # -a Omega / C = -37.1 Hz (3.2 mm / 1.035 mm x 12 Hz); contact compliance and slip make it
    # slightly slower, hence 5 %
    run = io.read_run(case1_run_dir)
    (down12,) = [r for r in run.records
                 if r.nominal_speed_hz == 12 and r.extra["sweep_direction"] == "down"]
    truth = down12.truth()
    assert truth.attrs["tapped"]
    names = truth.regime_names()
    assert np.mean(np.char.startswith(names.astype(str), "backward")) > 0.9
    whirl = float(np.median(truth.arrays["whirl_hz"]))
    assert whirl == pytest.approx(-3.2 / 1.035 * 12.0, rel=0.05)
    (up4,) = [r for r in run.records
              if r.nominal_speed_hz == 4 and r.extra["sweep_direction"] == "up"]
    assert not up4.truth().attrs["tapped"]


def test_baseline_is_forward_jeffcott_1x(case1_run_dir: Path) -> None:
    # stator-free at 6 Hz (r = 6 / 11.7): the rotor answers the unbalance with a forward 1X
    # circle of e r^2 / |1 - r^2 + i eta r| = 0.178 mm (e = 0.5 mm, eta = 0.02), through
    # |H(6 Hz)| = 1.000 of the low-pass, plus the 8 um mechanical runout at 1X and the free
    # rotor's decaying transient at f_n (fitted separately). Tolerance: the runout, 0.010 mm.
    run = io.read_run(case1_run_dir)
    rec = run.baseline[0]
    assert rec.nominal_speed_hz == 6.0
    t = rec.time_s
    z = rec.data("prox_x") + 1j * rec.data("prox_y")
    fn = 11.7
    basis = np.column_stack([np.exp(2j * np.pi * f * t) for f in (6.0, -6.0, fn, -fn)]
                            + [np.ones_like(t)])
    fwd, bwd, *_ = np.linalg.lstsq(basis, z, rcond=None)[0]
    r = 6.0 / fn
    expect = 0.5 * r**2 / abs(1 - r**2 + 0.02j * r)
    assert abs(fwd) == pytest.approx(expect, abs=0.010)
    assert abs(bwd) < 0.02 * abs(fwd)


def test_truth_round_trips_through_hdf5(make_motion, tmp_path: Path) -> None:
    rec = measure(make_motion(duration_s=0.4), CASE1,
                  SensorSettings(gear_missing_pulses=1, gear_extra_pulses=1),
                  np.random.default_rng(0), truth_detail="full", nominal_speed_hz=10.0,
                  extra={"sweep_direction": "up", "step_index": 2})
    path = io.write(rec, tmp_path / "r.h5")
    back = io.read(path)
    assert back.extra == {"sweep_direction": "up", "step_index": 2}
    for name in rec.channels:
        np.testing.assert_array_equal(back.raw(name), rec.raw(name))
        assert back.channels[name] == rec.channels[name]
    t0, t1 = rec.truth(), back.truth()
    assert set(t1.arrays) == set(t0.arrays)
    for k, v in t0.arrays.items():
        np.testing.assert_array_equal(np.asarray(t1.arrays[k]), v, err_msg=k)
    np.testing.assert_array_equal(t1.regime_names(), t0.regime_names())
    for k in ("spin", "lowpass_order", "gear_missing_pulses", "sensor_settings_json"):
        assert t1.attrs[k] == t0.attrs[k]
    np.testing.assert_allclose(t1.attrs["gear_missing_times_s"], t0.attrs["gear_missing_times_s"])


def _tiny(out: Path, **kw) -> Path:
    args = dict(speeds_hz=(5.0,), sweep="up", duration_s=0.3, min_revolutions=0.0,
                settle_s=0.2,
                sample_rate_hz=4000.0, baseline=False, seed=1)
    args.update(kw)
    return simulate_run("choi1994-case2", out, **args)


def test_same_seed_same_run(tmp_path: Path) -> None:
    a = io.read_run(_tiny(tmp_path / "a"))
    b = io.read_run(_tiny(tmp_path / "b"))
    c = io.read_run(_tiny(tmp_path / "c", seed=2))
    for name in a.records[0].channels:
        np.testing.assert_array_equal(a.records[0].raw(name), b.records[0].raw(name))
    assert not np.array_equal(a.records[0].raw("prox_x"), c.records[0].raw("prox_x"))


def test_refuses_non_empty_and_overwrites(tmp_path: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(SettingsError, match="not empty") as info:
        _tiny(out)
    assert str(out) in str(info.value)
    assert (out / "notes.txt").read_text() == "mine"
    _tiny(out, overwrite=True)
    assert not (out / "notes.txt").exists() and (out / "rig.toml").is_file()
    empty = tmp_path / "empty"
    empty.mkdir()
    assert (_tiny(empty) / "records").is_dir()  # an existing empty directory is fine


def test_failure_leaves_nothing_behind(tmp_path: Path, monkeypatch) -> None:
    calls = {"n": 0}
    real = sweeps.measure

    def failing(*args, **kw):
        calls["n"] += 1
        if calls["n"] == 2:
            raise SettingsError("simulated failure", field="test")
        return real(*args, **kw)

    monkeypatch.setattr(sweeps, "measure", failing)
    with pytest.raises(SettingsError, match="simulated failure"):
        _tiny(tmp_path / "run", speeds_hz=(4.0, 5.0))
    assert list(tmp_path.iterdir()) == []  # neither the run nor its partial twin


def test_too_slow_sample_rate_refused_before_work(tmp_path: Path) -> None:
    # 20 Hz x 60 teeth needs >= 3600 Hz
    with pytest.raises(SettingsError, match="samples per gear tooth"):
        _tiny(tmp_path / "run", speeds_hz=(20.0,), sample_rate_hz=3000.0)
    assert not (tmp_path / "run").exists()


def test_ramp_record(tmp_path: Path) -> None:
    run = io.read_run(_tiny(tmp_path / "ramp", speeds_hz=(3.0, 6.0), ramp=True,
                            duration_s=0.5))
    (rec,) = run.records
    assert rec.nominal_speed_hz is None
    assert rec.extra["sweep_direction"] == "ramp"
    assert rec.extra["ramp_start_hz"] == 3.0 and rec.extra["ramp_stop_hz"] == 6.0
    speed = rec.truth().arrays["speed_hz"]
    # linear ramp 3 -> 6 Hz over the 0.5 s record (float32: 1e-6 relative)
    np.testing.assert_allclose(speed, 3.0 + 6.0 * rec.time_s, rtol=1e-5)
    assert math.isclose(float(speed[-1]), 6.0, rel_tol=2e-3)


def test_min_revolutions_lengthens_slow_records(tmp_path: Path) -> None:
    # 9 revolutions at 2 Hz need 4.5 s; at 5 Hz 1.8 s < the 2 s asked for
    run = io.read_run(_tiny(tmp_path / "revs", speeds_hz=(2.0, 5.0), duration_s=2.0,
                            min_revolutions=9.0))
    assert [r.duration_s for r in run.records] == [4.5, 2.0]


def test_csv_format(tmp_path: Path) -> None:
    run_dir = _tiny(tmp_path / "csv", format="csv")
    # the record, its metadata, and the io writer's per-sample truth beside it
    assert sorted(p.name for p in (run_dir / "records").iterdir()) == [
        "000_up_05.00hz.csv", "000_up_05.00hz.toml", "000_up_05.00hz.truth.csv"]
    run = io.read_run(run_dir)
    assert len(run.records) == 1 and run.failures == ()
    assert run.records[0].nominal_speed_hz == 5.0


@pytest.mark.parametrize(("duration_s", "rate_hz", "out_hz"), [
    (0.35, 4001.0, 4001.0),      # the integrator at the record rate, 0.1 s warm-up not a whole
    (0.31, 4001.0, 4001.0),      # number of samples: one sample short before
    (0.3, 4000.0, 10000.0)])     # and the plain case
def test_any_length_and_rate_gives_the_samples_asked_for(tmp_path: Path, duration_s: float,
                                                         rate_hz: float, out_hz: float) -> None:
    # round(duration x rate) samples: the motion is integrated one record sample further when
    # its last instant would fall short (before: "record has N samples, N + 1 expected")
    run = io.read_run(_tiny(tmp_path / "r", duration_s=duration_s, sample_rate_hz=rate_hz,
                            output_rate_hz=out_hz))
    (rec,) = run.records
    assert rec.n_samples == round(duration_s * rate_hz)
    assert rec.truth().arrays["speed_hz"].shape == (rec.n_samples,)


def test_the_drive_speed_wanders_within_its_fluctuation(tmp_path: Path) -> None:
    """A lab drive holds its set point within +-0.5 %: the true speed wanders inside that
    band (and over most of it), while without fluctuation it is the set point throughout."""
    import rubexp

    runs = {}
    for f in (0.0, 0.005):
        out = rubexp.simulate_run("choi1994-case1", tmp_path / f"run-{f}", speeds_hz=[5.0],
                                  sweep="up", duration_s=2.0, baseline=False, seed=1,
                                  speed_fluctuation=f)
        runs[f] = rubexp.read_run(out).records[0].truth().arrays["speed_hz"]
    steady, wander = runs[0.0], runs[0.005]
    assert np.ptp(steady) < 1e-4
    assert np.max(np.abs(wander / 5.0 - 1)) <= 0.005 + 1e-6
    assert np.ptp(wander) / 5.0 > 0.003

"""The generalization suite's rig box (issue 10): draws inside the box, sweeps from physics,
runs written and readable. Simulator side only: nothing here scores processing."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import rubexp
from rubexp.bench._rigbox import (
    BOX,
    MANIFEST,
    MAX_COMPLIANCE,
    MOTION_RATE_PER_CUTOFF,
    SAMPLES_PER_TOOTH,
    make_suite,
    plan_sweep,
    random_rig,
    rig_from_draw,
    simulate_box_run,
)
from rubexp.record import REGIMES
from rubexp.theory import full_rub

N_DRAWS = 200


@pytest.fixture(scope="module")
def draws() -> list:  # noqa: ANN201
    rng = np.random.default_rng(7)
    return [random_rig(rng, f"t{i}") for i in range(N_DRAWS)]


def test_draws_lie_in_the_box_and_make_the_rig(draws: list) -> None:
    for spec in draws:
        d, rig = spec.draw, spec.rig
        for k, (lo, hi) in BOX.items():
            assert lo <= d[k] <= hi, (k, d[k])
        c = rig.clearance_m
        assert rig.stator_mass_kg / rig.rotor_mass_kg == pytest.approx(d["mass_ratio"])
        assert rig.stator_natural_frequency_hz / rig.rotor_natural_frequency_hz == \
            pytest.approx(d["frequency_ratio"])
        assert c == pytest.approx(d["clearance_mm"] * 1e-3)
        assert rig.contact_radius_m / c == pytest.approx(d["radius_ratio"])
        assert rig.eccentricity_m / c == pytest.approx(d["eccentricity_ratio"])
        assert rig.friction_coefficient == d["friction_coefficient"]
        assert spec.contact_stiffness_n_m == d["contact_stiffness_n_m"]
        assert spec.sample_rate_hz % 10 == 0


@pytest.mark.parametrize(("key", "log"), [("contact_stiffness_n_m", True),
                                          ("sample_rate_hz", True),
                                          ("friction_coefficient", True),
                                          ("clearance_mm", False), ("record_length_s", False),
                                          ("radius_ratio", False)])
def test_log_uniform_where_the_range_spans_a_decade(draws: list, key: str, log: bool) -> None:
    # half the draws below the range's geometric (log-uniform) or arithmetic (uniform)
    # middle: 200 draws give a binomial standard deviation of 0.035, so +-0.12 is 3.4 sd
    lo, hi = BOX[key]
    mid = math.sqrt(lo * hi) if log else 0.5 * (lo + hi)
    below = np.mean([s.draw[key] < mid for s in draws])
    assert abs(below - 0.5) < 0.12


def test_sweeps_follow_the_physics_and_the_acquisition(draws: list) -> None:
    for spec in draws[:12]:  # each plan asks the theory for its transitions (~0.25 s)
        plan = plan_sweep(spec, 10)
        rig, speeds = spec.rig, plan.speeds_hz
        assert len(speeds) == 10 and list(speeds) == sorted(speeds)
        top, low = max(speeds), min(speeds)
        # the gear: >= 3 samples per tooth at the top speed; the rate only ever raised
        assert plan.sample_rate_hz >= SAMPLES_PER_TOOTH * rig.gear_teeth * top - 1e-6
        assert spec.sample_rate_hz <= plan.sample_rate_hz <= BOX["sample_rate_hz"][1]
        # at least 2 revolutions after settling at the lowest speed (2.5 planned)
        assert low * spec.record_length_s >= 2.5 - 0.01
        # whirl lines inside the analog band; the band modelled at >= 50x its cutoff; the
        # record's instants on the integrator's
        fastest = max(rig.contact_radius_m / rig.clearance_m * top, top,
                      plan.theory["w_rs_plus_hz"], abs(plan.theory["dry_whip_whirl_hz"] or 0))
        assert plan.lowpass_hz >= 1.25 * fastest
        assert plan.output_rate_hz >= MOTION_RATE_PER_CUTOFF * plan.lowpass_hz
        assert plan.output_rate_hz % plan.sample_rate_hz == 0
        # taps land on the grid
        assert plan.backward_trigger_hz is None or plan.backward_trigger_hz in speeds
        assert plan.coast_down_from in ("continue", "backward_whirl")
        # rolling at the top speed presses the rotor at most 7 % of C into the stator
        n = full_rub(rig, -rig.contact_radius_m / rig.clearance_m * np.array(speeds))
        n_pos = np.where(np.isfinite(n.normal_force_n) & (n.normal_force_n > 0),
                         n.normal_force_n, 0.0)
        assert np.max(n_pos) / (spec.contact_stiffness_n_m * rig.clearance_m) <= \
            MAX_COMPLIANCE * 1.05
        # baselines on both sides of the critical speed
        fn = rig.rotor_natural_frequency_hz
        assert min(plan.baseline_speeds_hz) < fn < max(plan.baseline_speeds_hz)


@pytest.fixture(scope="module")
def suite(tmp_path_factory: pytest.TempPathFactory) -> list:  # noqa: ANN201
    return make_suite(tmp_path_factory.mktemp("box") / "suite", n_rigs=2, seed=11, n_speeds=4)


def test_suite_runs_are_written_and_readable(suite: list) -> None:
    root = suite[0].path.parent
    index = json.loads((root / "suite.json").read_text())
    assert [r["dir"] for r in index["runs"]] == ["rig-00", "rig-01"]
    assert all(r["cpu_s"] > 0 for r in index["runs"])
    for srun in suite:
        run = rubexp.read_run(srun.path)
        assert run.failures == ()
        manifest = json.loads((srun.path / MANIFEST).read_text())
        sim = manifest["simulation"]
        assert len(run.records) == 2 * len(sim["speeds_hz"]) == 8
        assert len(run.baseline) == len(sim["baseline_speeds_hz"]) >= 4
        assert {r.extra["sweep_direction"] for r in run.records} == {"up", "down"}
        # rig.toml: what an experimenter knows; the truth: what was simulated
        assert run.rig.eccentricity_m is None and run.rig.friction_coefficient is None
        true_rig = manifest["rig"]
        for rec in list(run.records) + list(run.baseline):
            assert rec.sample_rate_hz == sim["sample_rate_hz"]
            assert rec.n_samples == round(sim["duration_s"] * sim["sample_rate_hz"])
            truth = rec.truth()
            assert truth is not None and "normal_force_n" in truth.arrays
            assert truth.attrs["eccentricity_m"] == pytest.approx(
                true_rig["rotor"]["eccentricity_mm"] * 1e-3)
            assert truth.attrs["friction_coefficient"] == \
                true_rig["contact"]["friction_coefficient"]
            assert truth.attrs["contact_stiffness_n_m"] == sim["contact_stiffness_n_m"]
            clipped = {k: v for k, v in truth.attrs.items() if k.startswith("adc_clipped")}
            assert clipped and not any(clipped.values()), clipped  # the ranges hold
        assert manifest["theory"]["w_rs_plus_hz"] > 0
        assert manifest["penetration"]["max_fraction_c"] < 1.0
        # the sweep reaches the regimes: free whirl below, backward whirl after a tap, and at
        # least three regimes in all (the simulator's truth, not processing)
        found = {REGIMES[int(np.bincount(r.truth().arrays["regime"], minlength=5).argmax())]
                 for r in run.records}
        assert "no_rub" in found and found & {"backward_rolling", "backward_slipping"}
        assert len(found) >= 3, found


@pytest.mark.parametrize("corner", ["stiff", "soft"])
def test_box_corners_simulate(tmp_path: Path, corner: str) -> None:
    """The stiffest contact at the highest rate on the smallest clearance with the largest
    eccentricity and lightest, stiffest stator (the shortest contact period); and the softest
    contact on the smallest clearance with the heaviest stator (the deepest penetration)."""
    base = dict(mass_ratio=1.0, frequency_ratio=1.5, clearance_mm=0.3, radius_ratio=6.0,
                contact_stiffness_n_m=1e7, friction_coefficient=0.5, eccentricity_ratio=0.5,
                noise=3.0, sample_rate_hz=20000.0, record_length_s=1.0, rotor_mass_kg=0.2,
                rotor_natural_frequency_hz=18.0, stator_loss_factor=0.02, spin="y_to_x",
                eccentricity_phase_rad=0.5, stiffness_ratio_y=1.0, speed_fluctuation=0.0,
                near_miss_ratio=0.95, hum_hz=50.0)
    if corner == "stiff":
        base.update(contact_stiffness_n_m=1e8, mass_ratio=0.3, frequency_ratio=3.0,
                    stiffness_ratio_y=0.75, speed_fluctuation=0.005, near_miss_ratio=1.0,
                    hum_hz=60.0)
    else:
        base.update(contact_stiffness_n_m=1e6, mass_ratio=3.0, frequency_ratio=3.0,
                    rotor_mass_kg=1.0, sample_rate_hz=2560.0)
    spec = rig_from_draw(base, f"corner-{corner}")
    out = simulate_box_run(spec, tmp_path / corner, seed=3, n_speeds=4)
    run = rubexp.read_run(out)
    assert run.failures == () and len(run.records) == 8
    for rec in run.records:
        assert np.isfinite(rec.si("prox_x")).all() and np.isfinite(rec.si("acc_x")).all()
    pen = json.loads((out / MANIFEST).read_text())["penetration"]
    assert pen["window_fraction_c"] <= MAX_COMPLIANCE * 1.2


def test_a_draw_outside_the_box_is_refused() -> None:
    from rubexp._validate import SettingsError

    spec = random_rig(np.random.default_rng(0))
    bad = dict(spec.draw, contact_stiffness_n_m=1e9)
    with pytest.raises(SettingsError, match="contact_stiffness_n_m"):
        rig_from_draw(bad)


def test_a_light_stiff_contact_does_not_chatter_at_the_box_tolerance() -> None:
    """A synchronous full rub pressed with ~1.4 N on an 8e7 N/m contact (a draw of the lab
    box, seed 42, rig 0 at 11.74 Hz): its penetration is ~2e-8 m, 1e-5 C. At the box's
    former tolerance (1e-6) the integrator's error made it bounce ~100 times a second
    (contact 91 %), so its truth said `partial_rub` where the motion at rtol 1e-10 stays on
    the bore throughout; the box's tolerance must give the converged contact."""
    from rubexp.bench._rigbox import INTEGRATOR_RTOL
    from rubexp.sim.dynamics import simulate_motion
    from rubexp.sim.profiles import SpeedProfile
    from rubexp.sim.settings import (
        ContactSettings,
        IntegratorSettings,
        SimSettings,
        SupportSettings,
    )

    draw = {"mass_ratio": 2.476654424255766, "frequency_ratio": 2.777466669085808,
            "clearance_mm": 1.7902072578367378, "radius_ratio": 2.8919328432636506,
            "contact_stiffness_n_m": 81154414.50321548,
            "friction_coefficient": 0.07482807689972869,
            "eccentricity_ratio": 0.4961330329896775, "noise": 2.38, "sample_rate_hz": 5180.0,
            "record_length_s": 3.683, "stiffness_ratio_y": 0.8948243865270054,
            "speed_fluctuation": 0.0, "near_miss_ratio": 0.962468158602217,
            "rotor_mass_kg": 0.9423169407868925,
            "rotor_natural_frequency_hz": 13.603515062848757,
            "stator_loss_factor": 0.024829880339594136, "spin": "y_to_x",
            "eccentricity_phase_rad": 0.09165849838730655, "hum_hz": 60.0}
    spec = rig_from_draw(draw)
    rig = spec.rig

    def contact(rtol: float) -> tuple[float, float]:
        s = SimSettings(ContactSettings(contact_stiffness_n_m=spec.contact_stiffness_n_m),
                        IntegratorSettings(rtol=rtol),
                        SupportSettings(stiffness_ratio_y=draw["stiffness_ratio_y"]))
        m, _ = simulate_motion(rig, SpeedProfile.steady(11.74), 1.0, output_rate_hz=15600.0,
                               eccentricity_phase_rad=draw["eccentricity_phase_rad"],
                               settle_s=2.0, settings=s)
        return float(np.mean(m.in_contact)), float(np.mean(m.normal_force_n))

    ref_fraction, ref_force = contact(1e-10)
    fraction, force = contact(INTEGRATOR_RTOL)
    assert ref_fraction == 1.0  # the converged motion: on the bore throughout
    assert fraction == ref_fraction
    assert force == pytest.approx(ref_force, rel=1e-3)

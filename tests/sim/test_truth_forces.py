"""The true contact forces in every record's truth (the default, compact detail).

Each test fails on the code before the forces joined the compact truth (no
``normal_force_n`` / ``tangential_force_n`` unless ``truth_detail="full"``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import rubexp.theory as theory
from rubexp.rig import load_rig
from rubexp.sim.dynamics import SimState, Trigger, simulate_motion
from rubexp.sim.profiles import SpeedProfile
from rubexp.sim.sensors import FORCE_SIGNIFICANT_BITS, SensorSettings, measure, round_significant
from rubexp.sim.sensors_analog import to_probe_frame

io = pytest.importorskip("rubexp.io")

CASE1 = load_rig("choi1994-case1")
RIG0 = CASE1.replace(eccentricity_m=0.0)  # Eq. 4-7 hold exactly without eccentricity
SAMPLES = Path(__file__).resolve().parents[2] / "data_samples"
#: relative rounding of the stored forces (12 significant bits)
ROUNDING = 2.0 ** -FORCE_SIGNIFICANT_BITS
SPEED_HZ = 5.0


@pytest.fixture(scope="module")
def rolling():  # noqa: ANN201
    """Steady backward rolling on case 1 at 5 Hz (e = 0), 10 kHz motion."""
    motion, _ = simulate_motion(RIG0, SpeedProfile.steady(SPEED_HZ), 0.6, settle_s=3.0,
                                initial_state=SimState.backward_whirl(RIG0, SPEED_HZ),
                                output_rate_hz=10000.0)
    assert motion.in_contact.all()
    return motion


@pytest.fixture(scope="module")
def partial():  # noqa: ANN201
    """Partial rub (27 impacts: contact starting and ending) on case 1 at 8 Hz, after a tap."""
    motion, _ = simulate_motion(CASE1, SpeedProfile.steady(8.0), 0.6, settle_s=2.0,
                                triggers=[Trigger(0.05, impulse_n_s=0.1)],
                                output_rate_hz=10000.0)
    assert 0 < motion.in_contact.mean() < 0.9
    return motion


def test_round_significant_keeps_relative_precision() -> None:
    x = np.random.default_rng(0).lognormal(0.0, 6.0, 20000)
    x *= np.where(np.arange(x.size) % 2, 1.0, -1.0)
    x[::7] = 0.0
    r = round_significant(x, 12)
    assert r.dtype == np.float32
    assert np.all(r[::7] == 0)
    x32 = x.astype(np.float32).astype(float)
    nz = x32 != 0
    # to nearest with 12 significant bits: at most half a unit of the 12th bit, 2^-12
    assert np.max(np.abs(r[nz] / x32[nz] - 1)) <= 2.0 ** -12
    assert np.all(np.sign(r) == np.sign(x32))
    assert np.all(r.view(np.uint32) & np.uint32((1 << 12) - 1) == 0)  # low bits free


def test_compact_truth_holds_the_forces_at_the_record_instants(rolling) -> None:  # noqa: ANN001
    # 5 kHz from a 10 kHz motion: record sample k is motion sample 1000 + 2 k (0.1 s warm-up)
    rec = measure(rolling, RIG0, SensorSettings.ideal(), np.random.default_rng(0),
                  sample_rate_hz=5000.0, warmup_s=0.1)
    truth = rec.truth()
    assert "rotor_x_m" not in truth.arrays  # still the compact detail
    idx = 1000 + 2 * np.arange(rec.n_samples)
    for name in ("normal_force_n", "tangential_force_n"):
        got = truth.arrays[name]
        assert got.dtype == np.float32 and got.shape == (rec.n_samples,)
        want = getattr(rolling, name)[idx]
        np.testing.assert_allclose(got, want, rtol=ROUNDING * (1 + 1e-6), atol=0)


def test_force_convention_is_the_stator_equation_and_the_theory(rolling) -> None:  # noqa: ANN001
    """The documented convention: ``F = (N + i T) n`` is the force on the stator, ``n`` from
    the stator centre towards the rotor centre, ``T`` positive in the spin direction."""
    m = rolling
    k_s, c_s = RIG0.stator_stiffness_n_m, RIG0.stator_damping_ns_m
    f_stator = RIG0.stator_mass_kg * m.stator_acceleration_m_s2 + c_s * m.stator_velocity_m_s \
        + k_s * m.stator_m
    d = m.rotor_m - m.stator_m
    n = d / np.abs(d)
    rec = measure(m, RIG0, SensorSettings.ideal(), np.random.default_rng(0),
                  sample_rate_hz=5000.0, warmup_s=0.1)
    a = rec.truth().arrays
    idx = 1000 + 2 * np.arange(rec.n_samples)
    stored = a["normal_force_n"].astype(float) + 1j * a["tangential_force_n"].astype(float)
    scale = float(np.max(np.abs(stored)))
    # the stator's equation of motion holds to the integrator's accuracy; the stored values
    # carry their 2^-12 rounding
    np.testing.assert_allclose(f_stator[idx] / n[idx], stored, rtol=0,
                               atol=2 * ROUNDING * scale)
    # steady rolling, Eq. 4-7 at the simulated contact radius (C + penetration): N and the
    # sign and size of T (2e-3: as the simulator's own Eq. 7 test)
    whirl_hz = -RIG0.contact_radius_m * SPEED_HZ / float(np.mean(np.abs(d)))
    fr = theory.full_rub(RIG0, whirl_hz)
    radius = float(np.mean(np.abs(d))) / RIG0.clearance_m
    assert np.mean(a["normal_force_n"]) == pytest.approx(float(fr.normal_force_n) * radius,
                                                         rel=5e-3)
    assert np.mean(a["tangential_force_n"]) == pytest.approx(
        float(fr.tangential_force_n) * radius, rel=5e-3)


def test_forces_do_not_depend_on_the_probe_axes(rolling) -> None:  # noqa: ANN001
    # y_to_x: the probes see the mirror image; N and T are contact-frame scalars, so the force
    # in probe axes is (N - i T) n with n from the probe-axes positions
    mirrored = RIG0.replace(spin="y_to_x")
    ref = measure(rolling, RIG0, SensorSettings.ideal(), np.random.default_rng(0),
                  sample_rate_hz=5000.0, warmup_s=0.1).truth().arrays
    rec = measure(rolling, mirrored, SensorSettings.ideal(), np.random.default_rng(0),
                  sample_rate_hz=5000.0, warmup_s=0.1, truth_detail="full")
    a = rec.truth().arrays
    for name in ("normal_force_n", "tangential_force_n"):
        np.testing.assert_array_equal(a[name], ref[name])
    idx = 1000 + 2 * np.arange(rec.n_samples)
    m = rolling
    f_spin = RIG0.stator_mass_kg * m.stator_acceleration_m_s2 \
        + RIG0.stator_damping_ns_m * m.stator_velocity_m_s + RIG0.stator_stiffness_n_m * m.stator_m
    f_probe = to_probe_frame(f_spin[idx], "y_to_x")
    d = (a["rotor_x_m"] - a["stator_x_m"]) + 1j * (a["rotor_y_m"] - a["stator_y_m"])
    n_probe = d / np.abs(d)
    expect = (a["normal_force_n"] - 1j * a["tangential_force_n"]) * n_probe
    # float32 positions (1e-7 relative) and the forces' rounding
    np.testing.assert_allclose(f_probe, expect, rtol=0,
                               atol=3 * ROUNDING * float(np.max(np.abs(f_spin))))


def test_forces_between_motion_samples_never_ring(partial) -> None:  # noqa: ANN001
    # 4.8 kHz from 10 kHz: not aligned, so the forces are interpolated; linearly, so that a
    # contact's start and end cannot ring into a negative normal force or |T| > mu N
    rec = measure(partial, CASE1, SensorSettings.ideal(), np.random.default_rng(0),
                  sample_rate_hz=4800.0, warmup_s=0.1)
    a = rec.truth().arrays
    n, t = a["normal_force_n"].astype(float), a["tangential_force_n"].astype(float)
    assert n.min() >= 0.0 and n.max() > 0.0
    mu = CASE1.friction_coefficient
    assert np.all(np.abs(t) <= mu * n * (1 + 2 * ROUNDING) + 1e-12)
    # out of contact at both neighbouring motion samples -> exactly zero
    t_rec = 0.1 + rec.time_s
    j = np.searchsorted(partial.time_s, t_rec)
    free = ~partial.in_contact[j - 1] & ~partial.in_contact[np.minimum(j, partial.n_samples - 1)]
    assert free.any() and np.all(n[free] == 0) and np.all(t[free] == 0)
    # and linear interpolation of the motion's forces, to the rounding
    want = np.interp(t_rec, partial.time_s, partial.normal_force_n)
    np.testing.assert_allclose(n, want, rtol=ROUNDING * (1 + 1e-6), atol=1e-12)


@pytest.mark.parametrize("fmt", ["h5", "csv", "mat"])
def test_every_layout_stores_the_forces(partial, tmp_path: Path, fmt: str) -> None:  # noqa: ANN001
    rec = measure(partial, CASE1, SensorSettings(), np.random.default_rng(0),
                  sample_rate_hz=4800.0, warmup_s=0.1)
    path = tmp_path / f"rec.{fmt}"
    io.write(rec, path)
    back = io.read(path).truth()
    assert back is not None
    for name in ("normal_force_n", "tangential_force_n"):
        want = rec.truth().arrays[name]
        got = np.asarray(back.arrays[name])
        # CSV reads its text back as float64: the same float32 values
        np.testing.assert_array_equal(got.astype(np.float32), want)
    assert back.attrs["max_penetration_fraction_c"] == pytest.approx(
        rec.truth().attrs["max_penetration_fraction_c"])


def test_bundled_samples_carry_the_forces() -> None:
    if not SAMPLES.is_dir():
        pytest.skip("data_samples not generated")
    run = io.read_run(SAMPLES / "choi1994-case1")
    mu = run.rig.friction_coefficient
    n_contact = 0
    for rec in list(run.records) + list(run.baseline):
        a = rec.truth().arrays
        n = np.asarray(a["normal_force_n"], dtype=float)
        t = np.asarray(a["tangential_force_n"], dtype=float)
        assert a["normal_force_n"].dtype == np.float32 and n.shape == (rec.n_samples,)
        assert n.min() >= 0 and np.all(np.abs(t) <= mu * n * (1 + 2 * ROUNDING) + 1e-12)
        if not rec.stator_present:
            assert not n.any()  # no stator, no contact
        n_contact += int(np.count_nonzero(n))
        assert math.isfinite(rec.truth().attrs["max_penetration_fraction_c"])
    assert n_contact > 0

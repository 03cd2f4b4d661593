"""Contact forces from the stator model, the friction they show, the stator's noise floor.

Unit tests on exact inputs first, then the acceptance of issue 12 against the simulator's
truth: the bundled samples (copies) and three fresh rigs of the generalization box.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rubexp import theory
from rubexp.analysis import forces as F
from rubexp.analysis import friction as FR
from rubexp.analysis import noise_floor as NF
from rubexp.rig import load_rig

CASE1 = load_rig("choi1994-case1")
SAMPLES = Path(__file__).resolve().parents[2] / "data_samples"


# --- the stator model ------------------------------------------------------------------------
@pytest.mark.parametrize("whirl_hz", [-61.0, -18.0, 12.0, 23.03, 40.0])
def test_stator_force_is_the_theorys_dynamic_stiffness(whirl_hz: float) -> None:
    """One definition: ``M a + C v + K z`` of a line is ``theory.dynamic_stiffness * z``.

    Tolerance: the velocity is a 4th-order central difference, relative error
    ``(w dt)^4 / 30`` = 2e-7 at 61 Hz sampled at 5 kHz, on the damping term only; 1e-9 of
    ``|D_s z| + C_s |w z|`` is float round-off room above that.
    """
    fs = 5000.0
    t = np.arange(2000) / fs
    w = 2 * np.pi * whirl_hz
    z = 1e-3 * np.exp(1j * (w * t + 0.3))
    acc = -(w**2) * z
    got = F.stator_force(acc, z, fs, CASE1)[2:-2]          # np.gradient at the ends
    want = theory.dynamic_stiffness(CASE1, whirl_hz).stator * z[2:-2]
    scale = abs(theory.dynamic_stiffness(CASE1, whirl_hz).stator) * 1e-3 + \
        CASE1.stator_damping_ns_m * abs(w) * 1e-3
    assert np.max(np.abs(got - want)) <= 3e-7 * scale
    m, c, k = F.stator_coefficients(CASE1)
    assert (m, c, k) == pytest.approx((CASE1.stator_mass_kg, CASE1.stator_damping_ns_m,
                                       CASE1.stator_stiffness_n_m), rel=1e-12)


def test_stator_force_refuses_mismatched_samples() -> None:
    from rubexp._validate import RubexpError

    with pytest.raises(RubexpError, match="acc_m_s2/disp_m"):
        F.stator_force(np.zeros(10), np.zeros(9), 1000.0, CASE1)


def test_lowpass_correction_undoes_analog_and_digital_filters() -> None:
    from scipy.signal import sosfreqz

    from rubexp.signal.filters import analog_lowpass_response, butterworth_sos

    fs = 4800.0
    f = np.linspace(-400.0, 400.0, 1601)
    sos = butterworth_sos(fs, 100.0, 4, "lowpass")
    h = analog_lowpass_response(f, 100.0, 4) * np.abs(sosfreqz(sos, worN=np.abs(f), fs=fs)[1])**2
    g = F.lowpass_correction(f, 100.0, 4, digital_sos=sos, sample_rate_hz=fs)
    resolved = np.abs(h) >= 0.5
    # where the chain keeps half or more, it is undone exactly (float round-off)
    np.testing.assert_allclose((g * h)[resolved], 1.0, atol=1e-12)
    # beyond, the gain stops at 2 (noise is not amplified further) and the phase is undone
    np.testing.assert_allclose(np.abs(g[~resolved]), 2.0)
    np.testing.assert_allclose(np.angle(g * h)[~resolved], 0.0, atol=1e-12)
    # a 61 Hz whirl loses 3 % in the chain: what the correction is for
    assert abs(h[np.argmin(np.abs(f + 61.0))]) == pytest.approx(0.971, abs=0.002)


def test_undo_lowpass_restores_the_lines_of_a_filtered_record() -> None:
    """Three lines through the analog filter (exactly, in the frequency domain) and the
    zero-phase digital one, then undone: the two in the band come back whole, the 142 Hz one
    (kept to 1.5 % by the chain) at twice its filtered amplitude, in phase (the gain's cap).
    Over the middle 80 % to 1e-3 of the 2.4 mm line: an FFT filter on a record that is not
    periodic leaks its ends into the record, decaying inwards (measured 2e-4 at the edge of
    the middle, 1e-5 at the centre)."""
    from scipy.signal import sosfiltfilt, sosfreqz

    from rubexp.signal.filters import analog_lowpass_response, butterworth_sos

    fs, n = 4800.0, 9600
    t = np.arange(n) / fs
    lines = ((-61.0, 1e-3), (20.0, 2.4e-3), (-142.0, 1e-4))
    y = sum(a * analog_lowpass_response(f0, 100.0, 4)[0] * np.exp(2j * np.pi * f0 * t)
            for f0, a in lines)
    sos = butterworth_sos(fs, 100.0, 4, "lowpass")
    y = sosfiltfilt(sos, y.real) + 1j * sosfiltfilt(sos, y.imag)
    back = F.undo_lowpass(y, fs, 100.0, 4, digital_sos=sos)
    h142 = abs(analog_lowpass_response(142.0, 100.0, 4)[0]) * abs(
        sosfreqz(sos, worN=[142.0], fs=fs)[1][0]) ** 2
    want = sum(a * np.exp(2j * np.pi * f0 * t) for f0, a in lines[:2]) + \
        1e-4 * 2 * h142 * np.exp(-2j * np.pi * 142.0 * t)
    mid = slice(n // 10, -n // 10)
    assert np.max(np.abs(back[mid] - want[mid])) <= 2.4e-6


def test_undo_lowpass_grid_correction_is_the_uncached_one() -> None:
    """The correction over an FFT grid is computed once per grid and filter and is exactly
    :func:`lowpass_correction` there (read-only, so no caller can change it for the next);
    another sample rate or digital filter is another grid."""
    from scipy import fft as sfft

    from rubexp.signal.filters import butterworth_sos

    fs, n = 4800.0, 2000
    rng = np.random.default_rng(3)
    z = rng.normal(size=n) + 1j * rng.normal(size=n)
    sos = butterworth_sos(fs, 100.0, 4, "lowpass")
    F._fft_grid_correction.cache_clear()
    a = F.undo_lowpass(z, fs, 100.0, 4, digital_sos=sos)
    b = F.undo_lowpass(z, fs, 100.0, 4, digital_sos=sos)
    info = F._fft_grid_correction.cache_info()
    assert (info.misses, info.hits) == (1, 1)
    np.testing.assert_array_equal(a, b)
    pad = max(16, n // 8)
    m = sfft.next_fast_len(n + 2 * pad)
    g = F._fft_grid_correction(m, fs, 100.0, 4, sos.tobytes(), 2.0)
    want = F.lowpass_correction(sfft.fftfreq(m, 1 / fs), 100.0, 4, digital_sos=sos,
                                sample_rate_hz=fs)
    np.testing.assert_array_equal(g, want)
    assert not g.flags.writeable
    F.undo_lowpass(z, 2 * fs, 100.0, 4, digital_sos=sos)
    F.undo_lowpass(z, fs, 100.0, 4)
    assert F._fft_grid_correction.cache_info().misses == 3


# --- contact frame and kinematics -----------------------------------------------------------
def _whirl(n: int = 4000, fs: float = 4000.0, whirl_hz: float = -15.0, radius: float = 1e-3,
           normal: float = 10.0, tangential: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) / fs
    z = radius * np.exp(2j * np.pi * whirl_hz * t)
    return z, (normal + 1j * tangential) * z / np.abs(z)


def test_contact_frame_and_slip_speed_of_a_circular_whirl() -> None:
    """``N + i T = F conj(n)`` exactly; the slip speed is ``a Omega + C w`` (0 rolling)."""
    fs, speed, a, c = 4000.0, 5.0, 3.2e-3, 1e-3
    roll = -a * speed / c
    for whirl, want_v in ((roll, 0.0), (-15.0, 2 * np.pi * (a * speed + c * -15.0))):
        z, force = _whirl(fs=fs, whirl_hz=whirl, radius=c)
        cf = F.contact_forces(force, z, speed, fs, a, np.ones(z.size, bool), 100.0)
        np.testing.assert_allclose(cf.normal_force_n, 10.0, rtol=1e-12)
        np.testing.assert_allclose(cf.tangential_force_n, 2.0, rtol=1e-12)
        # 4th-order differences of the circle: relative (w dt)^4 / 30 = 2e-8 of C w
        v = cf.slip_velocity_m_s[2:-2]
        np.testing.assert_allclose(v, want_v, atol=1e-7 * 2 * np.pi * c * abs(whirl))
        np.testing.assert_allclose(cf.radial_velocity_m_s, 0.0, atol=1e-12)


RIG_SS = CASE1.replace(clearance_m=1e-3, contact_radius_m=3.2e-3)


def _stick_slip(mu: float = 0.3, noise_t: float = 0.0, seed: int = 0,
                radius_scatter_m: float = 5e-6) -> tuple[F.ContactForces, np.ndarray]:
    """A window that slides at ``mu`` for 60 % of each beat cycle and sticks the rest, with
    noise on V (0.5 % of a Omega) and on the radial velocity (1.5 %), as measured."""
    rng = np.random.default_rng(seed)
    fs, n = 4800.0, 9600
    t = np.arange(n) / fs
    phase = (t * 25.0) % 1.0                                 # 25 Hz beat
    n_true = 8.0 * (1 + 0.3 * np.cos(2 * np.pi * 25.0 * t))
    sliding = phase < 0.6
    a_omega = 0.13
    v = np.where(sliding, a_omega * 0.2 * np.sin(np.pi * phase / 0.6), 0.0)
    t_true = np.where(sliding, mu * n_true, 0.5 * mu * n_true * np.cos(2 * np.pi * phase))
    cf = F.ContactForces(n_true + 0.05 * rng.standard_normal(n),
                         t_true + noise_t * rng.standard_normal(n),
                         v + 0.005 * a_omega * rng.standard_normal(n),
                         RIG_SS.clearance_m + radius_scatter_m * rng.standard_normal(n),
                         0.015 * a_omega * rng.standard_normal(n), np.ones(n, bool), fs, 100.0)
    return cf, sliding


def _with_mask(cf: F.ContactForces, mask: np.ndarray) -> F.ContactForces:
    import dataclasses

    return dataclasses.replace(cf, in_contact=mask)


SPEED_SS = 0.13 / (2 * np.pi * 3.2e-3)


def test_kinetic_friction_ratio_leaves_out_the_stick_phases() -> None:
    """Sliding 60 % of the time at mu = 0.3: the window's mean ratio is far below mu, the
    kinetic ratio is mu to 0.005 (slip speeds below 4 x 1.5 % of a Omega left out: the
    transitions weigh little in ``sum V T / sum |V| N``)."""
    cf, sliding = _stick_slip()
    col = F.window_force_columns(cf, SPEED_SS, RIG_SS)
    assert col["kinetic_friction_ratio"] == pytest.approx(0.3, abs=0.005)
    assert col["friction_ratio"] < 0.25
    assert col["full_contact"] is True
    assert 0.3 < col["slip_fraction"] <= sliding.mean()
    assert col["normal_force_n"] == pytest.approx(8.0, rel=0.01)
    assert set(col) == set(F.FORCE_COLUMNS)


def test_friction_ratio_does_not_rectify_noise() -> None:
    """T noise of 2.5 N rms (as the integration leaves at low speed against N = 8 N): the
    mean of T keeps the ratio within 0.01, the mean of |T| would be 0.15 off."""
    cf, _ = _stick_slip(noise_t=2.5)
    clean, _ = _stick_slip()
    col = F.window_force_columns(cf, SPEED_SS, RIG_SS)
    want = F.window_force_columns(clean, SPEED_SS, RIG_SS)["friction_ratio"]
    assert col["friction_ratio"] == pytest.approx(want, abs=0.01)
    rectified = np.mean(np.abs(cf.tangential_force_n)) / np.mean(cf.normal_force_n)
    assert rectified - want > 0.1


def test_columns_without_contact_and_with_intermittent_contact() -> None:
    cf, _ = _stick_slip()
    none = F.window_force_columns(_with_mask(cf, np.zeros(cf.in_contact.size, bool)),
                                  SPEED_SS, RIG_SS)
    assert none["normal_force_n"] == 0.0 and math.isnan(none["friction_ratio"])
    assert math.isnan(none["kinetic_friction_ratio"]) and none["full_contact"] is False
    part = cf.in_contact.copy()
    part[::7] = False
    inter = F.window_force_columns(_with_mask(cf, part), SPEED_SS, RIG_SS)
    assert inter["full_contact"] is False and math.isnan(inter["kinetic_friction_ratio"])
    assert math.isfinite(inter["friction_ratio"])


def test_friction_ratio_std_grows_with_the_contact_radius_scatter() -> None:
    """``s / C + K_s s / N``: 5 um of scatter on C = 1 mm and N = 8 N."""
    for s_m in (5e-6, 50e-6):
        cf, _ = _stick_slip(radius_scatter_m=s_m)
        col = F.window_force_columns(cf, SPEED_SS, RIG_SS)
        want = s_m / 1e-3 + RIG_SS.stator_stiffness_n_m * s_m / col["normal_force_n"]
        assert col["friction_ratio_std"] == pytest.approx(want, rel=0.05)  # sample std


def _wrong_direction(cf: F.ContactForces, sliding: np.ndarray, every: int = 4
                     ) -> F.ContactForces:
    """The window with the slip measured in the wrong direction on every ``every``-th
    sliding sample (T, the true friction, as it was)."""
    import dataclasses

    v = cf.slip_velocity_m_s.copy()
    idx = np.nonzero(sliding)[0][::every]
    v[idx] = -v[idx]
    return dataclasses.replace(cf, slip_velocity_m_s=v)


def test_kinetic_ratio_std_bounds_a_wrongly_measured_slip_direction() -> None:
    """Resolved slip: the kinetic ratio's uncertainty is the geometry's (its sampling error
    and the direction bound nearly 0). A quarter of the sliding samples with the slip's
    direction measured wrong: the ratio comes out about half as large, and the bound of
    the samples whose T is against the slip measured makes up the difference, so the
    uncertainty covers mu."""
    cf, sliding = _stick_slip()
    good = F.window_force_columns(cf, SPEED_SS, RIG_SS)
    assert good["kinetic_friction_ratio_std"] == pytest.approx(good["friction_ratio_std"],
                                                               rel=0.02)
    bad = F.window_force_columns(_wrong_direction(cf, sliding), SPEED_SS, RIG_SS)
    low = 0.3 - bad["kinetic_friction_ratio"]
    assert 0.1 < low < 0.2
    assert bad["friction_ratio_std"] < 0.05 < low  # the geometry does not see it
    assert bad["kinetic_friction_ratio_std"] >= 0.95 * low
    assert bad["kinetic_friction_ratio_std"] < 1.5 * low


@pytest.mark.parametrize("every", [0, 3, 6])
def test_kinetic_ratio_and_its_std_are_those_of_the_mirrored_slip(every: int) -> None:
    """A slip the other way round (V and T both of the other sign) is the same friction:
    the kinetic ratio and its uncertainty, direction bound included, are unchanged."""
    import dataclasses

    cf, sliding = _stick_slip(seed=7)
    if every:
        cf = _wrong_direction(cf, sliding, every=every)
    mirrored = dataclasses.replace(cf, slip_velocity_m_s=-cf.slip_velocity_m_s,
                                   tangential_force_n=-cf.tangential_force_n)
    a = F.window_force_columns(cf, SPEED_SS, RIG_SS)
    b = F.window_force_columns(mirrored, SPEED_SS, RIG_SS)
    for key in ("kinetic_friction_ratio", "kinetic_friction_ratio_std", "friction_ratio"):
        assert b[key] == pytest.approx(a[key], rel=1e-12), key


def test_run_friction_interval_covers_mu_despite_windows_of_wrong_slip_direction() -> None:
    """Three windows of resolved slip and two, of much smaller geometry error, whose slip
    direction is wrong on a sixth of their samples: weighted by ``friction_ratio_std``
    alone the two would pull the run's coefficient 30 % low with an interval that misses
    mu; weighted by ``kinetic_friction_ratio_std`` it stays within 5 % and covers mu."""
    from rubexp.pipeline.products.forces import friction_run_level

    rows = []
    for seed in range(5):
        if seed < 3:
            cf, _ = _stick_slip(seed=seed)
        else:  # a contact radius 4 times steadier: a 4 times smaller geometry error
            cf, sliding = _stick_slip(seed=seed, radius_scatter_m=1.25e-6)
            cf = _wrong_direction(cf, sliding, every=6)
        col = F.window_force_columns(cf, SPEED_SS, RIG_SS)
        col.update(regime="backward_slipping")
        rows.append(col)
    assert rows[3]["friction_ratio_std"] < rows[0]["friction_ratio_std"] / 3
    fc, _ = friction_run_level(rows, RIG_SS, {"slow_roll_mm": 0.0})
    assert fc["estimate"] == pytest.approx(0.3, rel=0.05)
    assert fc["low"] <= 0.3 <= fc["high"]
    old = [{**r, "kinetic_friction_ratio_std": math.nan} for r in rows]  # results before
    fc_old, _ = friction_run_level(old, RIG_SS, {"slow_roll_mm": 0.0})
    assert fc_old["estimate"] < 0.8 * 0.3 and not fc_old["low"] <= 0.3 <= fc_old["high"]


# --- the run's friction coefficient ----------------------------------------------------------
def test_friction_coefficient_weighted_mean_and_interval() -> None:
    none = FR.friction_coefficient([], [], rig_value=0.3)
    assert (none.estimate, none.low, none.high, none.n_windows) == (None, None, None, 0)
    assert none.to_dict()["rig_value"] == 0.3
    # one window: its own uncertainty sets the interval; NaN and missing stds are left out
    one = FR.friction_coefficient([0.28, math.nan, 0.5], [0.02, 0.01, math.nan])
    assert (one.estimate, one.n_windows) == (0.28, 1)
    assert (one.low, one.high) == pytest.approx((0.28 - 1.96 * 0.02, 0.28 + 1.96 * 0.02),
                                                abs=1e-4)
    # a window with a scattered contact radius weighs little
    two = FR.friction_coefficient([0.118, 0.079], [0.048, 0.172])
    assert two.systematic_std == 0.0
    w = np.array([1 / 0.048**2, 1 / 0.172**2])
    assert two.estimate == pytest.approx((w @ [0.118, 0.079]) / w.sum())
    assert two.std == pytest.approx(1 / math.sqrt(w.sum()))          # scatter within stds
    # windows scattering beyond their stds: the Birge ratio widens, Student's t at n - 1
    x = [0.30, 0.31, 0.29, 0.33, 0.27]
    wide = FR.friction_coefficient(x, [0.001] * 5)
    birge = math.sqrt(np.sum((np.array(x) - 0.30) ** 2 / 0.001**2) / 4)
    assert wide.std == pytest.approx(0.001 / math.sqrt(5) * birge)
    assert wide.high - wide.estimate == pytest.approx(2.776 * wide.std, rel=1e-3)
    # a common systematic part (the probe's runout over C) adds in quadrature, undiminished
    sys_ = FR.friction_coefficient(x, [0.001] * 5, systematic_std=0.01)
    assert sys_.std == pytest.approx(math.hypot(wide.std, 0.01))
    # one light window (seen on a fresh rig: 0.084 +- 0.29): no negative coefficient
    light = FR.friction_coefficient([0.084], [0.295])
    assert light.low == 0.0 and light.high == pytest.approx(0.084 + 1.96 * 0.295, abs=1e-3)


def test_friction_interval_covers_as_stated() -> None:
    """2000 runs of 6 windows with known uncertainties (some large): the interval covers the
    true coefficient in >= 93 % (95 % nominal; binomial standard error 0.5 %, and the
    Birge ratio only ever widens it)."""
    rng = np.random.default_rng(3)
    hits = 0
    for _ in range(2000):
        u = rng.uniform(0.005, 0.05, 6)
        est = FR.friction_coefficient(0.3 + u * rng.standard_normal(6), u)
        hits += est.low <= 0.3 <= est.high
    assert hits / 2000 >= 0.93


# --- the stator's noise floor ----------------------------------------------------------------
def test_noise_floor_is_the_integrated_noise() -> None:
    """White acceleration noise of known density through the integrator's frequency-domain
    path: the density is recovered from the periodogram's median beside strong lines (10 %:
    the median of ~1800 exponential bins has 2.5 % standard error, the lines' leakage adds),
    and the rms displacement equals the floor's (5 %: 4 realisations of 30 s with a 1 Hz
    high-pass, ~100 independent cycles each)."""
    from rubexp.signal.integrate import double_integrate

    fs, hp, lp, density = 1000.0, 1.0, 100.0, 4e-6
    rng = np.random.default_rng(11)
    rms = []
    for _ in range(4):
        n = 30000
        a = math.sqrt(density * fs / 2) * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
        t = np.arange(n) / fs
        lines = 0.5 * np.exp(-2j * np.pi * 18.0 * t) + 0.2 * np.exp(2j * np.pi * 6.0 * t)
        est = NF.acc_noise_density(a + lines, fs, hp, lp)
        assert est == pytest.approx(density, rel=0.1)
        z = double_integrate(a, fs, highpass_hz=hp, lowpass_hz=lp)[3000:-3000]
        rms.append(np.sqrt(np.mean(np.abs(z - z.mean()) ** 2)))
    # the floor is the 0.99 radius: rms * sqrt(ln 100) for a circular Gaussian orbit
    floor = NF.noise_floor_m(density, hp, lp)
    assert floor / math.sqrt(math.log(100.0)) == pytest.approx(np.mean(rms), rel=0.05)
    dens = [1e-6, 1.1e-6, *np.full(8, 1e-3), math.nan]
    assert NF.run_noise_density(dens) == pytest.approx(1.1e-6, rel=0.01)  # the lower decile


def test_forces_average_over_the_regimes_contact(case1_run_dir) -> None:
    """The forces use the samples the regime's contact judgement uses: the window's settled
    stretch and its per-sample contact mask (one definition of which samples touch)."""
    from rubexp.io import read_run
    from rubexp.pipeline import products  # noqa: F401  (registers the products)
    from rubexp.pipeline.graph import Context
    from rubexp.pipeline.settings import ProcessSettings

    run = read_run(case1_run_dir)
    rc = Context("run", rig=run.rig, settings=ProcessSettings(), baseline=[])
    for rec in run.records[:3]:
        ctx = Context("record", rc, raw_record=rec)
        w = Context("window", ctx, bounds=ctx.get("windows").bounds[0])
        cw, stretch, contact = w.get("contact_mask"), w.get("stretch"), w.get("contact")
        assert (cw.lo, cw.hi) == (stretch.i0, stretch.i1)
        expected = (np.ones_like(contact.state.mask) if contact.state.state == "full"
                    else contact.state.mask)
        np.testing.assert_array_equal(cw.mask, expected)
        assert cw.mask.size == cw.hi - cw.lo


def test_response_band_propagates_the_fit_covariance() -> None:
    """The band's first-order uncertainty against the spread of the response over
    parameters drawn from the fit's covariance (20 %: 4000 draws, and the response is
    non-linear in f_n near the critical)."""
    from rubexp.analysis.eccentricity import fit_jeffcott, jeffcott_model

    f = np.array([3.0, 5.0, 7.0, 9.0, 10.5, 13.0, 15.0, 18.0])
    rng = np.random.default_rng(0)
    z = jeffcott_model(f, 5e-4, 11.7, 0.03, 2e-5 + 1e-5j, 0.7) + 1e-5 * (
        rng.standard_normal(8) + 1j * rng.standard_normal(8))
    fit = fit_jeffcott(f, z)
    speeds = np.array([5.0, 11.0, 15.0])
    band = fit.band(speeds)
    p = rng.multivariate_normal([fit.eccentricity_m, fit.natural_frequency_hz,
                                 fit.loss_factor], fit.covariance[:3, :3], 4000)
    d = p[:, 1:2] ** 2 - speeds**2 + 1j * p[:, 2:3] * p[:, 1:2] * speeds
    resp = p[:, 0:1] * speeds**2 / d
    np.testing.assert_allclose(band.amplitude_std_m, np.std(np.abs(resp), axis=0), rtol=0.2)
    np.testing.assert_allclose(band.lag_std_rad, np.std(np.angle(resp), axis=0), rtol=0.2)
    np.testing.assert_allclose(band.amplitude_m, np.abs(fit.predict(speeds) - fit.slow_roll_m),
                               rtol=1e-12)


# --- acceptance against the simulator's truth -------------------------------------------------
def _truth_windows(run_dir: Path, table: pd.DataFrame) -> pd.DataFrame:
    """Per results row, the truth over the window's trimmed slice (the forces' samples):
    in-contact fraction, mean N, ``|mean T| / mean N``."""
    from rubexp.io import read_run
    from rubexp.pipeline.settings import ProcessSettings

    trim = ProcessSettings().edge_trim_fraction
    by_name = {Path(r.source).name: r for r in read_run(run_dir).records}
    out = []
    for row in table.itertuples(index=False):
        rec = by_name[row.record]
        a = rec.truth().arrays
        fs, n = rec.sample_rate_hz, rec.n_samples
        i0, i1 = int(round(row.t_start_s * fs)), int(round(row.t_end_s * fs))
        e = int(trim * n)
        lo, hi = max(i0, e), min(i1, n - e)
        if hi - lo < 0.5 * (i1 - i0):
            lo, hi = i0, i1
        nt = a["normal_force_n"][lo:hi].astype(float)
        tt = a["tangential_force_n"][lo:hi].astype(float)
        out.append({"record": row.record, "window": row.window,
                    "true_contact": float(np.mean(a["in_contact"][lo:hi])),
                    "true_normal_force_n": float(nt.mean()),
                    "true_friction_ratio": abs(float(tt.mean())) / float(nt.mean())
                    if nt.mean() > 0 else math.nan,
                    "true_friction_coefficient": float(rec.truth().attrs.get(
                        "friction_coefficient", math.nan))})
    return table.merge(pd.DataFrame(out), on=["record", "window"])


@pytest.fixture(scope="module")
def processed(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, object]]:
    """Both bundled samples (copies) and three box rigs (seeds 4, 5, 6: backward slipping,
    forward whirl, rolling), processed with the forces output."""
    from rubexp.bench._rigbox import random_rig, simulate_box_run
    from rubexp.pipeline.process import process_run

    root = tmp_path_factory.mktemp("forces")
    runs: dict[str, Path] = {}
    for case in ("choi1994-case1", "choi1994-case2"):
        if not (SAMPLES / case / "records").is_dir():
            pytest.skip("data_samples not generated")
        runs[case] = root / case
        shutil.copytree(SAMPLES / case, runs[case], ignore=shutil.ignore_patterns("results"))
    for seed in (4, 5, 6):
        spec = random_rig(np.random.default_rng(seed), f"box{seed}")
        runs[f"box{seed}"] = simulate_box_run(spec, root / f"box{seed}", seed, n_speeds=6)
    return {k: (p, process_run(p, only="forces")) for k, p in runs.items()}


@pytest.mark.parametrize("name", ["choi1994-case1", "choi1994-case2", "box4", "box5", "box6"])
def test_forces_against_truth_in_full_contact(processed: dict, name: str) -> None:
    """Full-contact windows (truth in contact on every sample): N within 10 % and the friction
    ratio within 0.03 (the issue's bounds). Measured: N within 2.3 % (0.3 % on the samples'
    steady windows), the ratio within 0.01 (forward whirl: the proximeters' 1X runout,
    ~10 um against C, turns the contact normal by ~0.01 rad)."""
    run_dir, res = processed[name]
    assert res.n_failed == 0 or name.startswith("box")  # box records may be too short
    df = _truth_windows(run_dir, res.table)
    full = df[df["true_contact"] == 1.0]
    assert len(full) >= 4, name
    err_n = full["normal_force_n"] / full["true_normal_force_n"] - 1
    err_mu = full["friction_ratio"] - full["true_friction_ratio"]
    assert np.all(np.abs(err_n) <= 0.10), full.loc[np.abs(err_n) > 0.10, "record"].tolist()
    assert np.all(np.abs(err_mu) <= 0.03), full.loc[np.abs(err_mu) > 0.03, "record"].tolist()
    # no contact anywhere in a window: no force, no ratio
    free = df[(df["true_contact"] == 0) & (df["feature_contact_fraction"] == 0)]
    assert (free["normal_force_n"] == 0).all() and free["friction_ratio"].isna().all()


@pytest.mark.parametrize("name", ["choi1994-case1", "choi1994-case2", "box4", "box5", "box6"])
def test_run_friction_coefficient_against_the_simulated_one(processed: dict, name: str
                                                            ) -> None:
    """The run's estimate within 10 % of the simulated coefficient (the issue's bound;
    measured: case 1 +1.1 %, case 2 -3.3 %, the box rigs within 4.2 %), from at least one
    sliding window, and it is what run.json holds (with its interval)."""
    run_dir, res = processed[name]
    fc = res.run_level["friction_coefficient"]
    true_mu = float(_truth_windows(run_dir, res.table.iloc[:1])[
        "true_friction_coefficient"].iloc[0])
    assert fc["n_windows"] >= 1
    assert fc["estimate"] == pytest.approx(true_mu, rel=0.10)
    assert fc["low"] < fc["estimate"] < fc["high"]
    import json

    on_disk = json.loads((run_dir / "results" / "run.json").read_text())
    assert on_disk["friction_coefficient"]["estimate"] == pytest.approx(fc["estimate"])
    assert on_disk["friction_coefficient"]["rig_value"] == load_rig(run_dir).friction_coefficient


def test_noise_floor_of_the_samples(processed: dict) -> None:
    """Case 1 below 4.5 Hz does not touch: its stator runout is the accelerometers' noise.
    The floor is what noise alone stays below in 95 % of windows. Over these windows (2.3 s
    records, high-pass 0.8-1.6 Hz) the simulation puts a noise window's runout over its
    floor at 0.42-0.52 (15 %), 0.60-0.70 (median) and 0.83-0.89 (85 %): the median of the ten
    lies in 0.42-0.9 unless the floor is off by a third (a median of ten draws leaves its
    15-85 % band with ~1 % chance), and at most two of ten exceed 1 (three or more: 1 % for
    a true 95 % bound); the issue's 0.19 mm at 2 Hz is among them. Every contact window's
    runout lies above twice the floor (the slowest rolling, 4.5 Hz, moves the stator
    0.15 mm: 2.4 floors)."""
    _, res = processed["choi1994-case1"]
    t = res.table
    free = t[t["speed_hz"] < 4.2]
    ratio = free["stator_runout_mm"] / free["stator_noise_floor_mm"]
    assert len(free) == 10, ratio.tolist()
    assert 0.42 <= float(ratio.median()) <= 0.9 and (ratio > 1.0).sum() <= 2, ratio.tolist()
    touch = t[t["feature_contact_fraction"] > 0.9]
    assert (touch["stator_runout_mm"] > 2 * touch["stator_noise_floor_mm"]).all()
    noise = res.run_level["stator_noise"]
    assert noise["acc_noise_rms_g"] == pytest.approx(0.002, rel=0.15)  # the samples' 2 mg


def test_noise_runout_bound_is_the_simulated_quantile() -> None:
    """The bound from the decimated simulation against full-rate noise through the
    stator's own integrator (double_integrate_lines, at the record's rate): 200 records of
    a 2 Hz window of case 1's length: the bound is their 95 % quantile within 15 % (that
    quantile of 200 draws has a standard error of ~4 %, the bound's of 400 draws ~3 %;
    both seeded)."""
    from rubexp.signal.integrate_lines import double_integrate_lines

    fs, n, hp, lp, density = 1000.0, 4600, 0.8, 100.0, 4e-6
    lo, hi = int(0.1 * n), n - int(0.1 * n)
    bound = NF.noise_runout_bound_m(n, fs, (lo, hi), hp, lp, density=density)
    rng = np.random.default_rng(5)
    radii = []
    for _ in range(200):
        a = math.sqrt(density * fs / 2) * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
        z = double_integrate_lines(a, fs, highpass_hz=hp, lowpass_hz=lp)[lo:hi]
        radii.append(np.quantile(np.abs(z - z.mean()), 0.99))
    assert bound == pytest.approx(np.quantile(radii, 0.95), rel=0.15)
    assert bound > NF.noise_floor_m(density, hp, lp)          # above the expected runout


def test_run_level_friction_without_a_baseline_fit() -> None:
    """Without a baseline fit the probes' runout is unknown: left out of the interval, said
    so (``systematic_std`` None), and a rig value outside that partial interval is no
    warning; with the fit's slow roll it widens the interval and a value outside warns."""
    from rubexp.pipeline.products.forces import friction_run_level

    rows = [{"regime": "forward_whirl", "kinetic_friction_ratio": 0.29,
             "friction_ratio_std": 0.005}] * 4 + [
        {"regime": "backward_rolling", "kinetic_friction_ratio": 0.1, "friction_ratio_std": 0.01}]
    fc, warn = friction_run_level(rows, CASE1)
    assert fc["n_windows"] == 4 and fc["systematic_std"] is None and warn == []
    assert fc["high"] < 0.3                                  # excludes the rig's 0.3
    fc, warn = friction_run_level(rows, CASE1, {"slow_roll_mm": 0.0156})
    assert fc["systematic_std"] == pytest.approx(0.0156 / 1.035)
    assert fc["low"] <= 0.3 <= fc["high"] and warn == []
    fc, warn = friction_run_level(rows, CASE1, {"slow_roll_mm": 0.001})
    assert len(warn) == 1 and "rig.toml says 0.3" in warn[0][1]


@pytest.mark.parametrize(("window_s", "hp", "lp"), [(1.0, 0.8, 100.0), (2.0, 4.0, 100.0),
                                                    (0.5, 30.0, 100.0), (3.3, 1.3, 20.0)])
def test_settled_bound_from_the_grid_is_the_direct_simulation(window_s: float, hp: float,
                                                              lp: float) -> None:
    """The grid's bound for a settled window against the direct simulation of a record
    with the window three high-pass periods from either end, averaged over 8 seeds: the
    direct bound scatters 1.3-3.4 % from seed to seed (short windows most), so their mean
    1.2 %, and each grid point 1.5 % (more realisations for short windows): within 6 %,
    three standard deviations of the difference (interpolation adds under 1 %)."""
    fs = 1000.0
    pad = int(np.ceil(3.0 * fs / hp))
    n_w = int(round(window_s * fs))
    direct = np.mean([NF.noise_runout_bound_m(n_w + 2 * pad, fs, (pad, pad + n_w), hp, lp,
                                              seed=s) for s in range(8)])
    assert NF.settled_bound_m(window_s, hp, lp) == pytest.approx(direct, rel=0.06)
    assert NF.settled_bound_m(window_s, hp, lp, density=4.0) == pytest.approx(
        2 * NF.settled_bound_m(window_s, hp, lp))

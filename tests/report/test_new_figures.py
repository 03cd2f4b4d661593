"""The figures issue 12 adds (bode, polar, forces, the friction-limited whirl) and the summary's
new parts, each against the numbers it draws. Hand-made inputs: no processing."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from figure_inputs import ECC

from rubexp import theory
from rubexp.analysis.eccentricity import response_band
from rubexp.report.fig_bently import BAND_K, plot_bode, plot_polar
from rubexp.report.fig_forces import plot_forces
from rubexp.report.fig_whirl import plot_whirl
from rubexp.report.summary_html import (
    WITHIN_BRACKET_NOTE,
    friction_text,
    transition_agreement,
)
from rubexp.rig import load_rig

CASE1 = load_rig("choi1994-case1")
CASE2 = load_rig("choi1994-case2")


def test_bode_draws_the_compensated_vectors_over_the_fit_and_its_band() -> None:
    """Measured: ``|z - R0|`` and ``b - arg(z - R0)`` (within 180 degrees of the fit's lag);
    theory: ``e |h|`` and ``-arg h`` with 1.96 standard uncertainties of the fit
    (1e-12: the same numbers, float round-off)."""
    fd = plot_bode(ECC, CASE1.name)
    v = np.array([complex(*p) for p in ECC["vectors_mm"]])
    c = v - complex(*ECC["slow_roll_vector_mm"])
    np.testing.assert_allclose(fd.measured["amplitude_mm"], np.abs(c), rtol=1e-12)
    np.testing.assert_allclose(fd.measured["raw_amplitude_mm"], np.abs(v), rtol=1e-12)
    lag = np.degrees(ECC["phase_rad"] - np.angle(c))
    np.testing.assert_allclose(np.cos(np.radians(fd.measured["lag_deg"] - lag)), 1.0,
                               atol=1e-12)
    fit = ECC["_fit"]
    f = fd.theory["fit_amplitude"][:, 0]
    band = response_band(f, fit.eccentricity_m, fit.natural_frequency_hz, fit.loss_factor,
                         fit.covariance)
    np.testing.assert_allclose(fd.theory["fit_amplitude"][:, 1],
                               np.abs(fit.predict(f) - fit.slow_roll_m) * 1e3, rtol=1e-9)
    np.testing.assert_allclose(fd.theory["fit_amplitude_high"][:, 1] -
                               fd.theory["fit_amplitude"][:, 1],
                               BAND_K * band.amplitude_std_m * 1e3, rtol=1e-9)
    np.testing.assert_allclose(fd.theory["fit_lag"][:, 1], np.degrees(band.lag_rad),
                               rtol=1e-12)
    # the measured lags lie on the fit (noise of 5 um on vectors of 0.05-2 mm)
    on_fit = np.interp(ECC["speeds_hz"], f, fd.theory["fit_lag"][:, 1])
    assert np.max(np.abs(fd.measured["lag_deg"] - on_fit)) < 15.0
    lines = {ln.get_gid(): ln.get_xydata() for ax in fd.figure.axes for ln in ax.get_lines()}
    np.testing.assert_array_equal(lines["measured:amplitude"][:, 1], fd.measured["amplitude_mm"])


def test_polar_draws_the_vectors_in_the_unbalance_frame() -> None:
    fd = plot_polar(ECC, CASE1.name)
    v = np.array([complex(*p) for p in ECC["vectors_mm"]])
    u = (v - complex(*ECC["slow_roll_vector_mm"])) * np.exp(-1j * ECC["phase_rad"])
    np.testing.assert_allclose(fd.measured["vector_mm"], np.column_stack([u.real, u.imag]),
                               rtol=1e-12, atol=1e-15)
    fit = ECC["_fit"]
    xy = fd.theory["fit"]
    r = np.hypot(xy[:, 0], xy[:, 1])
    # the fit's curve e h(f): starts at 0, and tends to -e above the critical
    assert r[0] < 1e-3 and xy[-1, 0] == pytest.approx(-fit.eccentricity_m * 1e3, rel=0.05)
    np.testing.assert_allclose(fd.theory["f_n"][0, 1], -fit.eccentricity_m * 1e3 /
                               fit.loss_factor, rtol=1e-9)
    # true polar axes (issue 26): the whole resonance loop (19 mm at f_n) in view on the left
    ax = fd.figure.axes[0]
    assert ax.name == "polar" and ax.get_ylim()[1] >= abs(fd.theory["f_n"][0, 1])


@pytest.mark.parametrize("plot", [plot_bode, plot_polar])
def test_bently_without_a_baseline_fit_says_so(plot) -> None:
    fd = plot({"source": "rig", "eccentricity_mm": 0.5}, CASE1.name)
    assert fd.measured == {} and "no baseline" in fd.notes[0]


def _forces_table() -> pd.DataFrame:
    roll = theory.rolling_whirl_hz(CASE1, np.array([4.5, 14.0, 20.0]))
    fr = theory.full_rub(CASE1, roll)
    return pd.DataFrame({
        "record": ["a", "b", "c", "d", "e"], "window": 0,
        "speed_hz": [2.0, 4.5, 7.0, 14.0, 20.0], "whirl_hz": [2.0, roll[0], -18.1, roll[1],
                                                            roll[2]],
        "regime": ["no_rub", "backward_rolling", "backward_slipping", "backward_rolling",
                   "backward_rolling"],
        "sweep_direction": ["up"] * 5,
        "normal_force_n": [0.0, fr.normal_force_n[0], 8.7, fr.normal_force_n[1],
                           fr.normal_force_n[2]],
        "normal_force_p5_n": [np.nan, 1.2, 6.9, 19.0, 36.0],
        "normal_force_p95_n": [np.nan, 1.5, 10.0, 22.0, 57.0],
        "friction_ratio": [np.nan, abs(fr.friction_ratio[0]), 0.26,
                           abs(fr.friction_ratio[1]), abs(fr.friction_ratio[2])],
        "kinetic_friction_ratio": [np.nan, np.nan, 0.302, np.nan, np.nan],
    })


def test_forces_figure_draws_the_table_over_eq_4_7_and_the_friction() -> None:
    df = _forces_table()
    friction = {"estimate": 0.303, "low": 0.26, "high": 0.346, "n_windows": 8}
    fd = plot_forces(df, CASE1, eccentricity_m=5e-4, friction=friction)
    np.testing.assert_array_equal(fd.measured["normal_force_n"], df["normal_force_n"])
    np.testing.assert_array_equal(fd.measured["normal_force_p95_n"],
                                  df["normal_force_p95_n"][1:])        # the windows in contact
    np.testing.assert_array_equal(fd.measured["friction_ratio"], df["friction_ratio"][1:])
    np.testing.assert_array_equal(fd.measured["kinetic_friction_ratio"], [0.302])
    # theory: Eq. 4-7 at the rolling whirl where rolling can exist (1e-12: round-off)
    n_roll = fd.theory["normal_rolling"]
    ok = np.isfinite(n_roll[:, 1])
    w = theory.rolling_whirl_hz(CASE1, n_roll[ok, 0])
    np.testing.assert_allclose(n_roll[ok, 1], theory.full_rub(CASE1, w).normal_force_n,
                               rtol=1e-12)
    np.testing.assert_allclose(fd.theory["ratio_rolling"][ok, 1],
                               np.abs(theory.full_rub(CASE1, w).friction_ratio), rtol=1e-12)
    # the table's rolling windows were made from the same Eq. 4-7: they lie on the line
    np.testing.assert_allclose(np.interp(df["speed_hz"][3:], n_roll[ok, 0], n_roll[ok, 1]),
                               df["normal_force_n"][3:], rtol=2e-3)
    w_f = theory.slipping_whirl_friction_hz(CASE1)
    n_f = fd.theory["normal_slipping_friction"]
    np.testing.assert_allclose(n_f[np.isfinite(n_f[:, 1]), 1],
                               theory.full_rub(CASE1, w_f).normal_force_n, rtol=1e-12)
    np.testing.assert_allclose(fd.theory["mu_rig"][:, 1], 0.3)
    np.testing.assert_allclose(fd.theory["mu_run"][:, 1], 0.303)
    np.testing.assert_allclose(fd.theory["mu_run_low"][:, 1], 0.26)
    np.testing.assert_allclose(fd.theory["mu_run_high"][:, 1], 0.346)
    labels = [t.get_text() for t in fd.figure.axes[1].get_legend().get_texts()]
    assert any("0.303 [0.26, 0.346]" in lab and "8 sliding windows" in lab for lab in labels)


def test_forces_figure_draws_the_stable_forward_synchronous_rub() -> None:
    """Case 2's forward whirl: the stable solutions of Sec. 5 (1e-12: round-off)."""
    df = _forces_table().assign(regime="forward_whirl")
    fd = plot_forces(df, CASE2, eccentricity_m=5e-4, friction=None)
    xy = fd.theory["normal_forward_a"]
    ok = np.isfinite(xy[:, 1])
    sync = theory.synchronous_full_rub(CASE2, xy[ok, 0], 0.3, eccentricity_m=5e-4)
    assert sync.stable[:, 0].all()
    np.testing.assert_allclose(xy[ok, 1], sync.normal_force_n[:, 0], rtol=1e-12)
    assert "no sliding window" in " ".join(fd.notes)


def test_whirl_figure_draws_the_friction_limited_whirl() -> None:
    """The rig's coefficient when it has one; the run's estimate when it has none (the box
    rigs, an experimenter's rig.toml), said so in the legend."""
    df = _forces_table()
    fd = plot_whirl(df, CASE1, friction_coefficient=0.2)           # the rig's 0.3 wins
    xy = fd.theory["backward_slipping_friction"]
    ok = np.isfinite(xy[:, 1])
    np.testing.assert_allclose(xy[ok, 1], theory.slipping_whirl_friction_hz(CASE1, 0.3),
                               rtol=1e-12)
    # from where the rotor can slip at it, a Omega >= C |w|, to the top of the slipping band
    start = CASE1.clearance_m * abs(xy[ok, 1][0]) / CASE1.contact_radius_m
    step = xy[1, 0] - xy[0, 0]
    assert abs(xy[ok, 0].min() - start) <= step
    assert xy[ok, 1][0] == pytest.approx(-18.23, abs=0.01)          # beside w_rs+ = 19.50
    rig = CASE1.replace(friction_coefficient=None)
    fd = plot_whirl(df, rig, friction_coefficient=0.25)
    xy = fd.theory["backward_slipping_friction"]
    np.testing.assert_allclose(xy[np.isfinite(xy[:, 1]), 1],
                               theory.slipping_whirl_friction_hz(rig, 0.25), rtol=1e-12)
    labels = [t.get_text() for t in fd.figure.axes[0].get_legend().get_texts()]
    assert any("0.25 (run's estimate)" in lab for lab in labels)
    none = plot_whirl(df, rig)
    assert "backward_slipping_friction" not in none.theory and "no friction" in none.notes[0]


def test_transition_rows_say_what_within_bracket_means() -> None:
    """Defect: ``within_bracket = no`` on every row, unexplained."""
    row = {"predicted_hz": 3.78, "measured_hz": 4.5, "bracket_low_hz": 4.0,
           "bracket_high_hz": 4.5, "within_bracket": False}
    assert transition_agreement(row) == ("predicted 3.78 Hz lies below the bracket "
                                         "4.00-4.50 Hz: measured +0.72 Hz off")
    assert transition_agreement({**row, "predicted_hz": 4.2, "within_bracket": True}) == \
        "agrees to the speed step"
    assert transition_agreement({**row, "measured_hz": math.nan}) == "not observed"
    assert "bracket" in WITHIN_BRACKET_NOTE and "speed step" in WITHIN_BRACKET_NOTE


def test_friction_text_compares_with_the_rig() -> None:
    est = {"estimate": 0.303, "low": 0.26, "high": 0.346, "n_windows": 8,
           "systematic_std": 0.015}
    text = friction_text(est, 0.3)
    assert "0.303" in text and "[0.260, 0.346]" in text and "8 sliding windows" in text
    assert "+1.0% from it, within the interval" in text
    assert "outside the interval" in friction_text({**est, "high": 0.29}, 0.3)
    assert "the whirl figure uses this value" in friction_text(est, None)
    assert "cannot be measured" in friction_text({"estimate": None, "n_windows": 0}, 0.3)
    assert "runout is unknown" in friction_text({**est, "systematic_std": None}, 0.3)
    assert "without the forces output" in friction_text(None, 0.3)


@pytest.mark.parametrize("figure", ["forces", "bode", "runout"])
def test_new_series_are_told_apart_without_colour(figure: str) -> None:
    from test_figures import _print_signature

    from rubexp.report.fig_runout import plot_runout

    df = _forces_table().assign(rotor_runout_mm=1.0, stator_runout_mm=0.5,
                                stator_noise_floor_mm=[0.6, 0.1, 0.1, 0.1, 0.1],
                                whirl_amplitude_mm=0.5, x1_forward_mm=0.3)
    fd = {"forces": lambda: plot_forces(df, CASE1, eccentricity_m=5e-4, friction={
              "estimate": 0.3, "low": 0.28, "high": 0.32, "n_windows": 3}),
          "bode": lambda: plot_bode(ECC, CASE1.name),
          "runout": lambda: plot_runout(df, CASE1, eccentricity_m=5e-4)}[figure]()
    for ax in fd.figure.axes:
        legend = ax.get_legend()
        if legend is None:
            continue
        sigs = [_print_signature(h) for h in legend.legend_handles]
        labels = [t.get_text() for t in legend.get_texts()]
        assert len(set(sigs)) == len(sigs), list(zip(labels, sigs, strict=True))

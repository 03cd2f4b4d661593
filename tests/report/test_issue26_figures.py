"""The defects of issue 26, each against the numbers and artists a figure or table draws.

Hand-made inputs (no processing, no simulation): a model dict shaped like the case-1 model's
``to_dict()``, the case-1 sample's run-up/coast-down shape, baseline fits, orbits.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from figure_inputs import ECC

from rubexp import theory
from rubexp.analysis.transitions import measured_transitions, transition_table
from rubexp.report.fig_bently import plot_bode, plot_polar
from rubexp.report.fig_spectra import (
    WindowArrays,
    keyphasor_indices,
    orbit_amplitude_mm,
    plot_cascade,
    plot_orbits,
    precession,
)
from rubexp.report.fig_whirl import plot_whirl
from rubexp.report.figures import plot_theory
from rubexp.report.summary_html import model_agreement, model_verdict
from rubexp.rig import load_rig

CASE1 = load_rig("choi1994-case1")
A_C = CASE1.contact_radius_m / CASE1.clearance_m
#: The case-1 model's transitions (rounded from `rubexp theory choi1994-case1 --model`).
MODEL = {
    "criterion": "model", "backward_rolling_from_hz": 4.20, "backward_rolling_to_hz": 5.92,
    "backward_slipping_from_hz": 5.92, "backward_slipping_whirl_hz": -17.93,
    "omega_slip_hz": 9.10, "backward_slipping_to_hz": 9.10, "rolling_down_to_hz": 8.71,
    "w_rs_plus_hz": 17.93, "free_contact_band_hz": [9.59, 16.29],
    "forward_whirl_bands_hz": [[9.62, 18.92]],
    "error_hz": {"backward_rolling_from_hz": 0.016, "backward_rolling_to_hz": 0.016,
                 "backward_slipping_from_hz": 0.016, "omega_slip_hz": 0.15,
                 "backward_slipping_to_hz": 0.15, "rolling_down_to_hz": 0.03,
                 "w_rs_plus_hz": 0.22, "free_contact_band_hz": [0.016, 0.016],
                 "forward_whirl_bands_hz": [0.016, 0.03]},
}


def _sample_table() -> pd.DataFrame:
    """The case-1 sample's regimes, 0.5 Hz steps: tapped at 4.5 Hz on the way up; the
    coast-down rolls from 20 Hz down to 9 Hz, partial rub, slipping, rolling to 4.5 Hz."""
    rows = []
    for s in np.arange(2.0, 20.01, 0.5):
        if s < 4.5:
            up = ("no_rub", s)
        elif s < 6:
            up = ("backward_rolling", -A_C * s)
        elif s < 9.5:
            up = ("backward_slipping", -18.0)
        elif s < 13.5:
            up = ("partial_rub", -18.5)
        else:
            up = ("backward_rolling", -A_C * s)
        if s >= 9:
            down = ("backward_rolling", -A_C * s)
        elif s >= 7.5:
            down = ("partial_rub", -16.0)
        elif s >= 6:
            down = ("backward_slipping", -18.0)
        elif s >= 4.5:
            down = ("backward_rolling", -A_C * s)
        else:
            down = ("no_rub", s)
        for d, (reg, w) in (("up", up), ("down", down)):
            rows.append({"record": f"{d}_{s:g}", "window": 0, "speed_hz": s, "whirl_hz": w,
                         "regime": reg, "sweep_direction": d})
    return pd.DataFrame(rows)


def test_rolling_onset_bracket_ignores_a_tap_and_uses_the_coast_down() -> None:
    """A no_rub speed before the first rolling one never tested rolling (the whirl was
    tapped); the coast-down's last rolling speed and the one below it bracket it."""
    m = measured_transitions(_sample_table())
    assert m.backward_rolling_from_hz == 4.5
    assert m.brackets["backward_rolling_from_hz"] == (4.0, 4.5)
    up_only = _sample_table()
    up_only = up_only[up_only["sweep_direction"] == "up"]
    assert measured_transitions(up_only).brackets["backward_rolling_from_hz"] == (None, 4.5)


def test_transition_rows_compare_with_the_model() -> None:
    """Each row: does the measurement agree with the model (its value, give or take its
    error, within the bracket), and how far the paper's criterion is from the model."""
    m = measured_transitions(_sample_table())
    predicted = theory.transitions(CASE1).to_dict()
    t = transition_table(m, predicted, MODEL).set_index("key")
    for key in ("backward_rolling_from_hz", "backward_rolling_to_hz",
                "backward_slipping_from_hz", "omega_slip_hz", "rolling_down_to_hz"):
        assert t.loc[key, "model_within_bracket"] is True, key
        assert t.loc[key, "model_hz"] == MODEL[key]
        assert t.loc[key, "paper_minus_model_hz"] == pytest.approx(
            t.loc[key, "predicted_hz"] - MODEL[key])
    # the paper's Omega_slip (10.40 Hz) lies above its bracket (9.0, 9.5)
    assert t.loc["omega_slip_hz", "within_bracket"] is False
    assert t.loc["free_contact_band_hz.low", "model_hz"] == 9.59
    assert t.loc["free_contact_band_hz.low", "model_error_hz"] == 0.016
    assert t.loc["w_rs_plus_hz", "model_within_bracket"] is None  # no bracket
    verdict = model_verdict(t.reset_index())
    assert verdict is not None and "5 of 5" in verdict
    # a model value off its bracket by more than its error is a disagreement, named
    off = dict(MODEL, omega_slip_hz=10.4)
    t2 = transition_table(m, predicted, off)
    row = t2.set_index("key").loc["omega_slip_hz"]
    assert row["model_within_bracket"] is False
    assert "above the bracket: the rig differs" in model_agreement(row.to_dict())
    near = dict(row.to_dict(), model_hz=9.7, model_error_hz=0.1)  # 0.1 Hz above (9.0, 9.5)
    assert "within one speed step" in model_agreement(near)
    assert "4 of 5" in model_verdict(t2) and "omega_slip_hz" in model_verdict(t2)
    # without the model, the table is today's
    assert "model_hz" not in transition_table(m, predicted).columns


def test_whirl_figure_draws_both_branches_of_the_hysteresis() -> None:
    """Defect: the whirl figure shaded 'backward rolling possible' only up to 10.4 Hz (the
    run-up's band) while the coast-down rolled from 20 Hz down to 9 Hz. Now a map above the
    plot has the run-up's and the coast-down's bands of the paper's criteria and of the
    model, and the model's rolling is drawn on each branch."""
    fd = plot_whirl(_sample_table(), CASE1, model=MODEL)
    lines = fd.theory
    top = float(lines["theory:1x"][-1, 0]) if "theory:1x" in lines else float(
        lines["1x"][-1, 0])
    t = theory.transitions(CASE1)
    up_roll = lines["map:paper:up:backward_rolling"]
    down_roll = lines["map:paper:down:backward_rolling"]
    step = top / 800
    # paper, run-up: rolling from 3.78 to 6.33 Hz only; coast-down: from 10.99 Hz to the top
    assert up_roll.shape == (1, 2) and abs(up_roll[0, 1] - t.backward_rolling_to_hz) <= step
    assert abs(down_roll[-1, 0] - t.rolling_down_to_hz) <= step
    assert down_roll[-1, 1] == pytest.approx(top)
    # the model: rolling 4.20-5.92 and slipping to 9.10 on the run-up; coast-down from 8.71
    np.testing.assert_allclose(lines["map:model:up:backward_rolling"], [[4.20, 5.92]])
    np.testing.assert_allclose(lines["map:model:up:backward_slipping"], [[5.92, 9.10]])
    np.testing.assert_allclose(lines["map:model:down:backward_rolling"], [[8.71, top]])
    down = lines["model:backward_rolling_down"]
    ok = np.isfinite(down[:, 1])
    assert down[ok, 0].min() == pytest.approx(8.71, abs=step)
    np.testing.assert_allclose(down[ok, 1], -A_C * down[ok, 0])
    slip = lines["model:backward_slipping_up"]
    assert np.nanmax(slip[:, 1]) == pytest.approx(-17.93)
    gids = {a.get_gid() for ax in fd.figure.axes for a in ax.get_children()}
    assert {"map:paper:down:backward_rolling", "map:model:down:backward_rolling",
            "model:backward_rolling_down"} <= gids
    # without a model the figure says so and draws the paper's rows only
    bare = plot_whirl(_sample_table(), CASE1)
    assert "map:model:up:backward_rolling" not in bare.theory and bare.notes


def test_polar_is_a_true_polar_plot_with_the_resonance_loop_in_view() -> None:
    """Defect: 'polar' was an in-phase/quadrature Cartesian plot whose view left out the
    resonance loop. Now angle = phase lag, radius = amplitude, and the loop is in view."""
    fd = plot_polar(ECC, CASE1.name)
    ax = fd.figure.axes[0]
    assert ax.name == "polar"
    vec = fd.measured["vector_mm"][:, 0] + 1j * fd.measured["vector_mm"][:, 1]
    np.testing.assert_allclose(fd.measured["amplitude_mm"], np.abs(vec), rtol=1e-12)
    np.testing.assert_allclose(np.exp(1j * fd.measured["lag_rad"]), np.exp(-1j * np.angle(vec)),
                               atol=1e-12)
    line = next(ln for ln in ax.get_lines() if ln.get_gid() == "measured:vector")
    np.testing.assert_allclose(line.get_xydata()[:, 1], fd.measured["amplitude_mm"])
    peak = float(np.max(fd.theory["fit_polar"][:, 1]))
    assert ax.get_ylim()[1] >= peak  # the whole loop (e / eta at f_n: 19 mm)
    # the fit at the natural frequency: lag 90 degrees, radius e / eta (the loop's top, to
    # the damping's 0.03 % shift of the peak)
    (theta, r), = next(ln for ln in ax.get_lines() if ln.get_gid() == "theory:f_n").get_xydata()
    assert math.degrees(theta) == pytest.approx(90.0, abs=1e-9)
    assert r == pytest.approx(abs(fd.theory["f_n"][0, 1])) and r == pytest.approx(peak, rel=1e-3)
    assert ax.get_theta_direction() == -1  # the lag turns against the spin


def test_peak_to_peak_amplitudes_are_twice_the_zero_peak_ones() -> None:
    """[report] amplitude = "pp": Bode and polar read peak-to-peak (a 1X circle's diameter),
    and their axes say so."""
    zp, pp = plot_bode(ECC, CASE1.name), plot_bode(ECC, CASE1.name, "pp")
    np.testing.assert_allclose(pp.measured["amplitude_mm"], 2 * zp.measured["amplitude_mm"])
    np.testing.assert_allclose(pp.theory["fit_amplitude"][:, 1],
                               2 * zp.theory["fit_amplitude"][:, 1])
    assert "peak-to-peak" in pp.figure.axes[0].get_ylabel()
    assert "0-peak" in zp.figure.axes[0].get_ylabel()
    pol = plot_polar(ECC, CASE1.name, "pp")
    np.testing.assert_allclose(pol.measured["amplitude_mm"],
                               2 * plot_polar(ECC, CASE1.name).measured["amplitude_mm"])
    rig = load_rig("choi1994-case1").replace(report_amplitude="pp")
    assert rig.to_dict()["report"] == {"amplitude": "pp"}
    assert "report" not in CASE1.to_dict()  # the default leaves rig.toml as it was
    with pytest.raises(Exception, match="report_amplitude"):
        CASE1.replace(report_amplitude="rms")


def _orbit_windows(fs: float = 1000.0) -> list[WindowArrays]:
    t = np.arange(2000) / fs
    out = []
    for i, (speed, whirl, r) in enumerate(((5.0, 5.0, 0.1e-3), (8.0, -18.0, 1.0e-3))):
        z = r * np.exp(2j * np.pi * whirl * t)
        out.append(WindowArrays(f"w{i}.h5", 0, speed, "no_rub" if i == 0 else
                                "backward_slipping",
                                {"rotor_orbit_m": z, "stator_orbit_m": 0.1 * z,
                                 "relative_orbit_m": 0.9 * z,
                                 "orbit_sample_rate_hz": np.asarray(fs)}))
    return out


def test_orbits_carry_a_keyphasor_mark_the_precession_and_the_chosen_amplitude() -> None:
    """Defect: orbits had no angle reference and no sense of precession, and 0-peak only."""
    wins = _orbit_windows()
    fd = plot_orbits(wins, CASE1)
    # once per revolution: 5 Hz over 2 s at 1 kHz -> 10 marks, 200 samples apart; a 1X
    # orbit's marks sit on one point, a subsynchronous whirl's move round
    marks = fd.measured["w0.h5/window_0/keyphasor"]
    assert marks.shape == (10, 2)
    np.testing.assert_allclose(marks, np.broadcast_to(marks[0], marks.shape), atol=1e-9)
    moving = fd.measured["w1.h5/window_0/keyphasor"]
    assert np.ptp(moving[:, 0]) > 0.5
    np.testing.assert_array_equal(keyphasor_indices(2000, 1000.0, 8.0), np.round(
        np.arange(0, 1999.5, 125.0)).astype(int))
    assert fd.measured["w0.h5/window_0/rotor/precession"].item() == "forward"
    assert fd.measured["w1.h5/window_0/rotor/precession"].item() == "backward"
    gids = {a.get_gid() for ax in fd.figure.axes for a in ax.get_children()}
    assert "precession:w1.h5/window_0/rotor" in gids and "keyphasor:w0.h5/window_0" in gids
    assert "backward" in fd.figure.axes[3].get_title(loc="left")
    assert fd.measured["w1.h5/window_0/rotor/amplitude_mm"].item() == pytest.approx(1.0)
    pp = plot_orbits(wins, CASE1.replace(report_amplitude="pp"))
    assert pp.measured["w1.h5/window_0/rotor/amplitude_mm"].item() == pytest.approx(
        2.0, rel=1e-3)
    assert "pp" in pp.figure.axes[3].get_title(loc="left")
    assert precession(np.exp(-1j * np.linspace(0, 6, 50))) == "backward"
    xy = np.column_stack([np.cos(np.linspace(0, 7, 700)), 0.5 * np.sin(np.linspace(0, 7, 700))])
    assert orbit_amplitude_mm(xy, "pp") == pytest.approx(2.0, rel=1e-3)


def test_cascade_draws_run_up_and_coast_down_apart() -> None:
    """Defect: the cascade overlaid run-up and coast-down on one baseline per speed."""
    f = np.linspace(-50, 50, 201)
    wins = []
    for d, whirl in (("up", -18.0), ("down", -31.0)):
        a = np.where(np.abs(f - whirl) < 0.6, 1e-3, 1e-6)
        wins.append(WindowArrays(f"{d}.h5", 0, 10.0, "", {
            "rotor_spectrum_freq_hz": f, "rotor_spectrum_amplitude_m": a}, {}, d))
    fd = plot_cascade(wins, CASE1)
    assert len(fd.figure.axes) == 2
    titles = [ax.get_title() for ax in fd.figure.axes]
    assert titles == ["run-up", "coast-down"]
    gids = [{ln.get_gid() for ln in ax.get_lines()} for ax in fd.figure.axes]
    assert "measured:up.h5/window_0" in gids[0] and "measured:up.h5/window_0" not in gids[1]
    assert "measured:down.h5/window_0" in gids[1]
    np.testing.assert_array_equal(fd.measured["direction:up"], [10.0])


def test_theory_page_names_the_rig_once_and_keeps_legends_off_the_curves() -> None:
    """Defect: the theory page's legends covered the curves near +20 Hz, and every panel
    repeated the rig's name. Now the name is in the page's title alone and each legend lies
    below its panel."""
    fd = plot_theory(CASE1)
    fig = fd.figure
    fig.canvas.draw()
    texts = [ax.get_title() for ax in fig.axes] + [t.get_text() for t in fig.texts]
    assert sum(CASE1.name in t for t in texts) == 1
    for ax in fig.axes:
        leg = ax.get_legend()
        assert leg is not None
        assert not leg.get_window_extent().overlaps(ax.get_window_extent()), ax.get_title()

"""The slipping branch of the runout and forces figures (issue 30), against the theory.

Case 1's sample showed slipping windows at about 2.3 mm (rotor) and 1.35 mm (stator) under a
branch drawn at -w_rs+, 4.1 and 4.0 mm. The figures now draw Eq. 7 at the friction-limited
whirl (with the rig's coefficient, else the run's measured one, as the legend says), the
paper's -w_rs+ branch labelled as the paper's, and the theory at each slipping window's
measured whirl; the components panel compares the rotor orbit's own whirl line with the
rotor's whirl radius (issue 26: it drew the relative orbit's line against it).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rubexp import theory
from rubexp.report.fig_forces import plot_forces
from rubexp.report.fig_runout import plot_runout
from rubexp.report.fig_whirl import speed_grid_hz, whirl_theory_lines
from rubexp.report.figures import ReportInputs, draw_figure
from rubexp.rig import load_rig

CASE1 = load_rig("choi1994-case1")
E = 0.5e-3


def _table() -> pd.DataFrame:
    """Case 1's sample at its slipping speeds (whirl, runouts, the rotor's whirl line and the
    relative orbit's at the clearance, as processed), a rolling window each side."""
    a_c = CASE1.contact_radius_m / CASE1.clearance_m
    rows = [  # speed, whirl, regime, rotor, stator, rotor whirl line, relative line, 1X
        (5.0, -a_c * 5.0, "backward_rolling", 1.34, 0.30, 1.31, 1.036, 0.018),
        (6.0, -18.04, "backward_slipping", 2.28, 1.31, 2.25, 1.034, 0.018),
        (7.0, -18.09, "backward_slipping", 2.33, 1.35, 2.27, 1.026, 0.060),
        (8.0, -17.95, "backward_slipping", 2.26, 1.32, 2.06, 0.980, 0.037),
        (12.0, -a_c * 12.0, "backward_rolling", 0.67, 0.61, 0.55, 1.036, 0.120),
    ]
    return pd.DataFrame([
        {"record": f"r{i}.h5", "window": 0, "speed_hz": sp, "whirl_hz": w, "regime": reg,
         "confidence": 0.9, "rotor_runout_mm": rot, "stator_runout_mm": sta,
         "stator_noise_floor_mm": 0.01, "rotor_whirl_line_mm": line,
         "whirl_amplitude_mm": rel, "x1_forward_mm": x1, "sweep_direction": "up",
         "normal_force_n": 8.5, "friction_ratio": 0.25}
        for i, (sp, w, reg, rot, sta, line, rel, x1) in enumerate(rows)])


def _labels(fd) -> list[str]:  # noqa: ANN001
    return [t.get_text() for ax in fd.figure.axes if ax.get_legend()
            for t in ax.get_legend().get_texts()]


def test_runout_draws_the_friction_limited_branch_and_the_papers() -> None:
    df = _table()
    fd = plot_runout(df, CASE1, eccentricity_m=E)
    w_f = theory.slipping_whirl_friction_hz(CASE1)
    assert w_f is not None
    want = theory.runouts_at_whirl(CASE1, w_f)
    speed = speed_grid_hz(df)
    mask = np.isfinite(whirl_theory_lines(CASE1, speed)["backward_slipping_friction"][:, 1])
    for who, r in (("rotor", want.rotor_whirl_m), ("stator", want.stator_whirl_m)):
        line = fd.theory[f"{who}_slipping_friction"]
        ok = np.isfinite(line[:, 1])
        # over the speeds the whirl figure draws that whirl at, at Eq. 7's value there
        np.testing.assert_array_equal(ok, mask)
        np.testing.assert_allclose(line[ok, 1], float(r) * 1e3, rtol=1e-12)
        # drawn as the 0-peak runout: that radius plus the 1X in contact
        total = fd.theory[f"{who}_slipping_friction_total"]
        x1 = theory.contact_1x_m(CASE1, line[ok, 0], E)
        np.testing.assert_allclose(total[ok, 1], line[ok, 1] + x1 * 1e3, rtol=1e-12)
        assert np.isnan(total[~ok, 1]).all()
        paper = fd.theory[f"{who}_slipping"]
        assert np.nanmax(paper[:, 1]) > 1.6 * float(r) * 1e3  # 4.1 and 4.0 mm: near the peak
    assert line[ok, 0].min() == pytest.approx(
        CASE1.clearance_m * abs(w_f) / CASE1.contact_radius_m, abs=speed[1] - speed[0])
    drawn = {ln.get_gid() for ax in fd.figure.axes[:2] for ln in ax.get_lines()}
    assert {"theory:rotor_slipping_friction_total",
            "theory:stator_slipping_friction_total"} <= drawn
    labels = _labels(fd)
    assert any("friction-limited whirl -18.23 Hz" in s and "0.3" in s and "rig.toml" in s
               and "+ 1X in contact" in s for s in labels), labels
    assert any(s.startswith("paper:") and "Eq. 7" in s for s in labels), labels
    # the theory at each slipping window's measured whirl, with the 1X in contact
    slip = df[df["regime"] == "backward_slipping"]
    at = theory.runouts_at_whirl(CASE1, slip["whirl_hz"].to_numpy(),
                                 slip["speed_hz"].to_numpy(), eccentricity_m=E)
    np.testing.assert_allclose(fd.theory["rotor_at_measured_whirl"][:, 1],
                               at.rotor_runout_m * 1e3, rtol=1e-12)
    np.testing.assert_allclose(fd.theory["stator_at_measured_whirl"][:, 1],
                               at.stator_runout_m * 1e3, rtol=1e-12)
    # the table's points sit at those marks within 4 %, not at the paper's branch
    np.testing.assert_allclose(slip["rotor_runout_mm"], at.rotor_runout_m * 1e3, rtol=0.04)


def test_runout_uses_the_runs_friction_when_the_rig_has_none() -> None:
    bare = CASE1.replace(friction_coefficient=None)
    df = _table()
    fd = plot_runout(df, bare, eccentricity_m=E, friction_coefficient=0.25)
    w_f = theory.slipping_whirl_friction_hz(bare, 0.25)
    assert w_f is not None
    line = fd.theory["rotor_slipping_friction"]
    np.testing.assert_allclose(np.unique(line[np.isfinite(line[:, 1]), 1]),
                               float(theory.runouts_at_whirl(bare, w_f).rotor_whirl_m) * 1e3,
                               rtol=1e-12)
    assert any("0.25" in s and "run's estimate" in s for s in _labels(fd))
    # the report hands the run's estimate over
    inputs = ReportInputs(rig=bare, results=df, eccentricity_m=E,
                          run_level={"friction_coefficient": {"estimate": 0.25}})
    drawn = draw_figure("runout", inputs)
    np.testing.assert_array_equal(drawn.theory["rotor_slipping_friction"], line)
    # neither: no branch, and the figure's notes say why
    none = plot_runout(df, bare, eccentricity_m=E)
    assert "rotor_slipping_friction" not in none.theory
    assert any("no friction coefficient" in n for n in none.notes)
    assert not any("friction-limited" in s for s in _labels(none))


def test_components_compare_the_rotors_whirl_line_with_the_rotors_whirl() -> None:
    """The measured whirl line is the rotor orbit's (2.25 mm at 6 Hz), not the relative
    orbit's at the clearance (1.03 mm), over the rotor's whirl radius without the 1X."""
    df = _table()
    fd = plot_runout(df, CASE1, eccentricity_m=E)
    comp = fd.measured["whirl_component"]
    np.testing.assert_array_equal(comp[:, 1], df["rotor_whirl_line_mm"])
    gids = {ln.get_gid(): ln for ln in fd.figure.axes[2].get_lines()}
    y = np.asarray(gids["measured:whirl_component"].get_ydata(), dtype=float)
    assert not np.isin(df["whirl_amplitude_mm"], y).any()
    fric = np.asarray(gids["theory:whirl_slipping_friction"].get_ydata(), dtype=float)
    w_f = theory.slipping_whirl_friction_hz(CASE1)
    assert w_f is not None
    np.testing.assert_allclose(np.unique(fric[np.isfinite(fric)]),
                               float(theory.full_rub(CASE1, w_f).rotor_runout_m) * 1e3,
                               rtol=1e-12)
    marks = np.asarray(gids["theory:whirl_at_measured_whirl"].get_ydata(), dtype=float)
    slip = df[df["regime"] == "backward_slipping"]
    np.testing.assert_allclose(
        marks, theory.full_rub(CASE1, slip["whirl_hz"].to_numpy()).rotor_runout_m * 1e3,
        rtol=1e-12)
    # results made before the rotor's whirl line: nothing drawn, and said so
    old = plot_runout(df.drop(columns="rotor_whirl_line_mm"), CASE1, eccentricity_m=E)
    assert "whirl_component" not in old.measured
    assert any("rotor_whirl_line_mm" in n for n in old.notes)


def test_forces_mark_the_theory_at_each_measured_whirl() -> None:
    """N and the T / N each slipping window's whirl needs: a whirl slower than the
    friction-limited one needs less than mu (case 1: 0.25 at -18.04 Hz against 0.3)."""
    df = _table()
    fd = plot_forces(df, CASE1, eccentricity_m=E, friction={"estimate": 0.29})
    slip = df[df["regime"] == "backward_slipping"]
    fr = theory.full_rub(CASE1, slip["whirl_hz"].to_numpy())
    np.testing.assert_allclose(fd.theory["normal_at_measured_whirl"][:, 1],
                               fr.normal_force_n, rtol=1e-12)
    ratio = fd.theory["ratio_at_measured_whirl"][:, 1]
    np.testing.assert_allclose(ratio, np.abs(fr.friction_ratio), rtol=1e-12)
    assert ratio[0] == pytest.approx(0.25, abs=0.005) and (ratio < 0.3).all()
    labels = _labels(fd)
    # the rig has a coefficient: it is the one used, and the legend says so
    assert any("friction-limited whirl" in s and "rig.toml" in s for s in labels), labels
    assert any(s.startswith("paper: N") for s in labels), labels


def test_summary_compares_slipping_runouts_and_names_the_cause() -> None:
    import numpy as np
    import pandas as pd

    from rubexp import theory
    from rubexp.report.fig_slipping import slipping_runout_text
    from rubexp.rig import load_rig

    rig = load_rig("choi1994-case1")
    w_f = theory.slipping_whirl_friction_hz(rig, 0.3)
    speeds = np.array([6.0, 7.0, 8.0])

    def table(whirl: np.ndarray) -> pd.DataFrame:
        r = theory.runouts_at_whirl(rig, whirl, speeds)
        return pd.DataFrame({"speed_hz": speeds, "whirl_hz": whirl,
                             "regime": ["backward_slipping"] * 3,
                             "rotor_runout_mm": r.rotor_runout_m * 1e3,
                             "stator_runout_mm": r.stator_runout_m * 1e3})

    # runouts exactly on the branch: within 10 %, no cause needed
    on = slipping_runout_text(table(np.full(3, w_f)), rig, 0.3, "rig.toml")
    assert on is not None and "All within 10 %" in on and "+0.0%" in on
    # slower slips (as a stick-slip cycle gives): off the branch, on their own whirl, and
    # the text says they slip slower than the friction-limited whirl
    slow = slipping_runout_text(table(np.full(3, w_f + 0.4)), rig, 0.3, "rig.toml")
    assert slow is not None and "Beyond 10 %" in slow and "slower than" in slow
    assert "at each window's measured whirl +0.0% to +0.0%" in slow
    # a slip near the rolling whirl lies on another branch and is left out of the comparison
    mixed = table(np.array([w_f, w_f, -59.0]))
    assert "1 more slip(s)" in (slipping_runout_text(mixed, rig, 0.3, "rig.toml") or "")
    assert slipping_runout_text(table(np.full(3, w_f)), rig, None, "") is None

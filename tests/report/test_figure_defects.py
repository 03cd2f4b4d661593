"""The figure defects of issue 12, each against the numbers and artists a figure draws.

Hand-made tables (no processing): the values that made each defect show on the samples.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rubexp import theory
from rubexp.report.fig_common import BELOW_FLOOR_COLOR, DIRECTION_MARKER
from rubexp.report.fig_runout import plot_runout
from rubexp.report.fig_spectra import WindowArrays, plot_orbits
from rubexp.report.fig_whirl import plot_whirl
from rubexp.report.figures import plot_theory
from rubexp.report.theory_figures import THEORY_FIGURES
from rubexp.rig import load_rig

CASE1 = load_rig("choi1994-case1")
CASE2 = load_rig("choi1994-case2")


def _table(rig=CASE1) -> pd.DataFrame:
    """Case 1's sample at its run-up's characteristic speeds, each seen up and down: the
    highest rotor runout 3.58 mm (19.5 Hz slipping), which put the axes' top at 4.11 mm, just
    under the slipping line at 4.12 mm."""
    a_c = rig.contact_radius_m / rig.clearance_m
    rows = [  # speed, whirl, regime, rotor, stator, floor, whirl amp, 1X
        (2.0, 2.0, "no_rub", 0.03, 0.19, 0.22, 0.02, 0.02),
        (4.5, -a_c * 4.5, "backward_rolling", 1.18, 0.15, 0.066, 1.15, 0.07),
        (7.0, -18.1, "backward_slipping", 2.33, 1.34, 0.029, 2.27, 0.1),
        (12.0, -19.0, "partial_rub", 1.43, 1.32, 0.013, 1.09, 0.2),
        (16.0, -a_c * 16.0, "backward_rolling", 0.99, 0.83, 0.008, 0.59, 0.5),
        (19.5, -59.2, "backward_slipping", 3.58, 3.42, 0.006, 0.6, 2.98),
    ]
    out = []
    for i, (sp, w, reg, rot, sta, floor, wa, x1) in enumerate(rows):
        for j, direction in enumerate(("up", "down")):
            out.append({"record": f"r{i}{direction}.h5", "window": 0, "speed_hz": sp,
                        "whirl_hz": w, "regime": reg, "confidence": 0.9 - 0.01 * j,
                        "rotor_runout_mm": rot, "stator_runout_mm": sta,
                        "stator_noise_floor_mm": floor, "whirl_amplitude_mm": wa,
                        "rotor_whirl_line_mm": wa,
                        "x1_forward_mm": x1, "sweep_direction": direction})
    return pd.DataFrame(out)


def _theory_lines(ax) -> dict[str, np.ndarray]:
    return {ln.get_gid(): ln.get_xydata() for ln in ax.get_lines()
            if (ln.get_gid() or "").startswith("theory:")}


def _assert_inside_and_off_the_frame(ax) -> None:
    """Every theory line shows (some point inside the axes, so the PDF, which clips at the
    frame, holds it) and none runs along the top edge (two neighbouring points within 4 % of
    it over 2 % of the x range: the PNG draws such a line on the frame)."""
    top = ax.get_ylim()[1]
    x0, x1 = ax.get_xlim()
    for gid, xy in _theory_lines(ax).items():
        x, y = xy[:, 0], xy[:, 1]
        fin = np.isfinite(y) & (x >= x0) & (x <= x1)
        if gid == "theory:clearance" or not fin.any():
            continue
        assert np.any(y[fin] < 0.96 * top), (gid, "not inside the axes")
        near = fin & (np.abs(y - top) <= 0.04 * top)
        run_start = None
        for k in range(len(y)):
            if near[k] and run_start is None:
                run_start = k
            if run_start is not None and (not near[k] or k == len(y) - 1):
                end = k if near[k] else k - 1
                assert x[end] - x[run_start] < 0.02 * (x1 - x0), (gid, "on the frame")
                run_start = None


def test_theory_lines_leave_no_line_on_the_frame() -> None:
    """Defect: the rotor panel's slipping line at 4.12 mm sat on the frame (axes top 4.11 mm)
    and was missing from the PDF."""
    fd = plot_runout(_table(), CASE1, eccentricity_m=0.5e-3)
    slip = fd.theory["rotor_slipping"][:, 1]
    ax_r = fd.figure.axes[0]
    assert np.nanmax(slip) == pytest.approx(4.12, abs=0.01)
    assert ax_r.get_ylim()[1] >= 1.1 * np.nanmax(slip)            # drawn whole, with room
    for ax in fd.figure.axes:
        _assert_inside_and_off_the_frame(ax)
    for rig in (CASE1, CASE2):
        for ax in plot_whirl(_table(rig), rig).figure.axes:
            _assert_inside_and_off_the_frame(ax)


def test_legend_lists_only_lines_that_are_drawn() -> None:
    """Defect: case 2's runout legend listed a slipping line that case 2 never has."""
    fd = plot_runout(_table(CASE2), CASE2, eccentricity_m=0.5e-3)
    assert np.isnan(fd.theory["rotor_slipping"][:, 1]).all()      # no slipping on case 2
    for ax in fd.figure.axes:
        legend = ax.get_legend()
        labels = [t.get_text() for t in legend.get_texts()]
        # no slipping branch; the theory at the table's own slipping windows (case 1's
        # values here) is drawn, as a mark at each
        assert not any("slipping" in lab for lab in labels if lab.startswith("theory")
                       and "measured whirl" not in lab), labels
        for line in ax.get_lines():
            if line.get_label() in labels:
                assert np.isfinite(np.asarray(line.get_ydata(), dtype=float)).any()


def test_cascade_legend_lists_only_lines_that_are_drawn() -> None:
    """The same on the cascade, whose lines run along x (the whirl) and were kept because
    their y (the speed) is finite."""
    from rubexp.report.fig_spectra import plot_cascade

    f = np.linspace(-50, 50, 201)
    wins = [WindowArrays(f"r{i}.h5", 0, s, "backward_rolling",
                         {"rotor_spectrum_freq_hz": f,
                          "rotor_spectrum_amplitude_m": 1e-4 * np.exp(-(f + 3 * s) ** 2)})
            for i, s in enumerate((5.0, 10.0, 15.0))]
    fd = plot_cascade(wins, CASE2)
    ax = fd.figure.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert not any("slipping" in lab for lab in labels), labels
    for line in ax.get_lines():
        if line.get_label() in labels and (line.get_gid() or "").startswith("theory:"):
            xy = line.get_xydata()
            assert np.isfinite(xy).all(axis=1).any()


def _windows() -> list[WindowArrays]:
    t = np.linspace(0, 1, 600)
    out = []
    for i, (w, r, stator, floor) in enumerate(((2.0, 2e-5, 0.15e-3, 0.22), (-15.5, 1.1e-3,
                                                                            0.15e-3, 0.066))):
        z = r * np.exp(2j * np.pi * w * t)
        zs = stator * np.exp(2j * np.pi * (w * t + 0.1 * np.sin(7 * t)))
        out.append(WindowArrays(f"r{i}.h5", 0, 2.0 + 2.5 * i, "backward_rolling",
                                {"rotor_orbit_m": z, "stator_orbit_m": zs,
                                 "relative_orbit_m": z - zs},
                                {"stator_runout_mm": stator * 1e3,
                                 "stator_noise_floor_mm": floor}))
    return out


def test_orbit_legend_covers_no_orbit_and_the_noise_is_grey() -> None:
    """Defect: the relative orbit's legend lay over the orbit and the clearance circle; and a
    stator orbit of integrated accelerometer noise (0.15 mm against a 0.22 mm floor) was
    drawn as motion."""
    fd = plot_orbits(_windows(), CASE1)
    fig = fd.figure
    fig.canvas.draw()
    assert all(ax.get_legend() is None for ax in fig.axes)
    (legend,) = fig.legends
    box = legend.get_window_extent()
    for ax in fig.axes:
        assert not box.overlaps(ax.get_window_extent()), "legend over a panel"
    # the first window's stator orbit is noise: grey, with the floor circle drawn
    assert fd.measured["r0.h5/window_0/stator_below_floor"].item() is True
    assert fd.measured["r1.h5/window_0/stator_below_floor"].item() is False
    stator0 = next(ln for ln in fig.axes[1].get_lines()
                   if ln.get_gid() == "measured:r0.h5/window_0/stator")
    assert stator0.get_color() == BELOW_FLOOR_COLOR
    ring = fd.theory["r0.h5/window_0/noise_floor"]
    np.testing.assert_allclose(np.hypot(ring[:, 0], ring[:, 1]), 0.22)
    stator1 = next(ln for ln in fig.axes[4].get_lines()
                   if ln.get_gid() == "measured:r1.h5/window_0/stator")
    assert stator1.get_color() == "black"


def _overlapping_texts(fig) -> list[str]:
    """Texts inside the axes (annotations, not titles or tick labels) whose box holds a
    vertex of a drawn curve, in display coordinates."""
    fig.canvas.draw()
    bad = []
    for ax in fig.axes:
        curves = [ln for ln in ax.get_lines() if len(ln.get_xydata()) > 2]
        for text in ax.texts:
            box = text.get_window_extent()
            for ln in curves:
                xy = ax.transData.transform(ln.get_xydata())
                ok = np.isfinite(xy).all(axis=1)
                inside = ((xy[ok, 0] >= box.x0) & (xy[ok, 0] <= box.x1)
                          & (xy[ok, 1] >= box.y0) & (xy[ok, 1] <= box.y1))
                if inside.any():
                    bad.append(text.get_text())
    return bad


def test_theory_labels_do_not_run_across_curves() -> None:
    """Defect: the rotated w_rs labels of the theory figure ran across the curves; the
    crossings are now named in the legends, at the numbers of the theory."""
    fd = plot_theory(CASE1)
    assert _overlapping_texts(fd.figure) == []
    assert not any(t.get_rotation() for ax in fd.figure.axes for t in ax.texts)
    plus, minus = theory.crossing_frequencies(CASE1)
    labels = [t.get_text() for t in fd.figure.axes[0].get_legend().get_texts()]
    assert f"w_rs+ = {plus:.2f} Hz" in labels and f"w_rs- = {minus:.2f} Hz" in labels


def test_coast_down_markers_ring_the_run_up_markers() -> None:
    """Defect: a coast-down marker on a run-up marker (the same value both ways) hid under
    it. Now it is open, larger and drawn above, so it rings the filled one."""
    fd = plot_whirl(_table(), CASE1)
    lines = {ln.get_gid(): ln for ln in fd.figure.axes[0].get_lines()}
    up, down = lines["measured:backward_rolling:up"], lines["measured:backward_rolling:down"]
    np.testing.assert_array_equal(up.get_xydata(), down.get_xydata())  # coincident points
    assert down.get_fillstyle() == "none" and up.get_fillstyle() == "full"
    assert down.get_zorder() > up.get_zorder()
    assert down.get_markersize() >= 1.5 * up.get_markersize()
    assert down.get_markersize() == DIRECTION_MARKER["down"]["markersize"]


def _drawn_texts(fig) -> list:
    """The texts a figure draws: titles, axis labels, tick labels inside the view, legend
    entries, annotations."""
    out = [t for t in fig.texts]
    for leg in fig.legends:
        out.extend(leg.get_texts())
    for ax in fig.axes:
        out.extend([ax.title, ax._left_title, ax._right_title, ax.xaxis.label,
                    ax.yaxis.label, *ax.texts])
        if ax.get_legend() is not None:
            out.extend(ax.get_legend().get_texts())
        for axis, (lo, hi) in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            lo, hi = min(lo, hi), max(lo, hi)
            for tick in axis.get_major_ticks():
                if lo <= tick.get_loc() <= hi:
                    out.append(tick.label1)
    return [t for t in out if t.get_visible() and t.get_text()]


def _texts_off_the_canvas(fig) -> list[str]:
    fig.canvas.draw()
    c = fig.bbox
    bad = []
    for t in _drawn_texts(fig):
        b = t.get_window_extent()
        if b.x0 < c.x0 - 1 or b.x1 > c.x1 + 1 or b.y0 < c.y0 - 1 or b.y1 > c.y1 + 1:
            bad.append(t.get_text())
    return bad


@pytest.mark.parametrize("name", sorted(THEORY_FIGURES))
def test_theory_figure_texts_stay_on_the_canvas(name: str) -> None:
    """Defect: the ``regimes`` figure's title was clipped (wider than its axes, which the
    long tick labels narrow). Every text of every theory figure lies within the canvas."""
    assert _texts_off_the_canvas(THEORY_FIGURES[name](CASE1).figure) == []


def test_report_figure_texts_stay_on_the_canvas() -> None:
    from rubexp.report.fig_bently import plot_polar

    for fd in (plot_runout(_table(), CASE1, eccentricity_m=5e-4), plot_whirl(_table(), CASE1),
               plot_orbits(_windows(), CASE1), plot_theory(CASE1)):
        assert _texts_off_the_canvas(fd.figure) == [], fd.name
    from figure_inputs import ECC

    assert _texts_off_the_canvas(plot_polar(ECC, CASE1.name).figure) == []


def test_stator_points_below_the_noise_floor_are_grey() -> None:
    """Defect: the stator runout at low speed showed integrated accelerometer noise (0.19 mm at
    2 Hz) as motion. The floor is drawn (the table's values, per window) and every point at
    or below it is grey."""
    df = _table()
    fd = plot_runout(df, CASE1, eccentricity_m=0.5e-3)
    below = fd.measured["stator_below_floor"]
    np.testing.assert_array_equal(below, df["stator_runout_mm"] <= df["stator_noise_floor_mm"])
    assert below.sum() == 2                                        # the two 2 Hz windows
    floor = fd.measured["noise_floor"]
    np.testing.assert_array_equal(floor[:, 0], np.sort(df["speed_hz"].to_numpy()))
    np.testing.assert_array_equal(floor[:, 1], df.sort_values("speed_hz", kind="stable")[
        "stator_noise_floor_mm"])
    floor_at = dict(zip(df["speed_hz"], df["stator_noise_floor_mm"], strict=False))
    n_grey = 0
    for ln in fd.figure.axes[1].get_lines():
        gid = ln.get_gid() or ""
        if not gid.startswith("measured:"):
            continue
        above = ln.get_ydata() > np.array([floor_at[x] for x in ln.get_xdata()])
        if gid.startswith("measured:floor:"):
            assert ln.get_color() == BELOW_FLOOR_COLOR and not above.any()
            n_grey += len(above)
        else:
            assert ln.get_color() == "black" and above.all()
    assert n_grey == 2


def test_runout_components_explain_the_rise_above_14_hz() -> None:
    """Defect: nothing explained the rise to 3 mm above 14 Hz. The components panel draws the
    table's whirl and 1X lines over their theory: the 1X of full rub is the unbalance force
    on rotor and stator together, ``M_r e Omega^2 / |D_r + D_s|`` (computed here from the
    theory's dynamic stiffness, 1e-12: float round-off), and the total runout line is the
    rolling radius plus that 1X."""
    df = _table()
    e = 0.5e-3
    fd = plot_runout(df, CASE1, eccentricity_m=e)
    x1 = fd.theory["x1_contact"]
    ok = np.isfinite(x1[:, 1])
    sp = x1[ok, 0]
    d = theory.dynamic_stiffness(CASE1, sp)
    want = CASE1.rotor_mass_kg * e * (2 * np.pi * sp) ** 2 / np.abs(d.rotor + d.stator)
    np.testing.assert_allclose(x1[ok, 1], want * 1e3, rtol=1e-12)
    assert np.interp(20.0, sp, x1[ok, 1]) == pytest.approx(2.42, abs=0.01)  # the 2.4
    total = fd.theory["rotor_rolling_total"]
    roll = fd.theory["rotor_rolling"]
    np.testing.assert_allclose(total[ok, 1], roll[ok, 1] + x1[ok, 1], rtol=1e-12)
    # measured: the whirl line where it is not the 1X, the 1X everywhere, as in the table
    whirl = fd.measured["whirl_component"]
    not_1x = np.abs(df["whirl_hz"] - df["speed_hz"]) > 0.02 * df["speed_hz"]
    np.testing.assert_array_equal(whirl[:, 1], df.loc[not_1x, "rotor_whirl_line_mm"])
    np.testing.assert_array_equal(fd.measured["x1_component"][:, 1], df["x1_forward_mm"])
    comp = fd.figure.axes[2]
    gids = {ln.get_gid() for ln in comp.get_lines()}
    assert {"theory:x1_contact", "theory:whirl_rolling", "measured:x1_component",
            "measured:whirl_component"} <= gids


@pytest.mark.parametrize("rig", [CASE1, CASE2], ids=["case1", "case2"])
def test_theory_legends_cover_the_fewest_curve_points(rig) -> None:
    """The theory panels' legends sit where they cover the fewest points of the curves
    (every 2 pixels along them); matplotlib's "best", which weighs only the vertices, put
    case 2's runout legend over a resonance peak."""
    from rubexp.report.fig_common import LEGEND_PLACES, legend_overlap
    from rubexp.report.theory_figures import plot_runout as theory_runout

    plot = theory_runout(rig)
    ax = plot.ax
    placed = legend_overlap(ax)
    handles, labels = ax.get_legend_handles_labels()
    counts = [legend_overlap(ax, ax.legend(handles, labels, loc=loc, fontsize="small"))
              for loc in (*LEGEND_PLACES, "best")]
    assert placed == min(counts)

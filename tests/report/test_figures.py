"""The report's figure functions: what they plot equals the table given and the theory model.

Hand-made inputs (no processing), so every expected value is known exactly.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rubexp import theory
from rubexp.report.fig_runout import plot_runout
from rubexp.report.fig_spectra import (
    WindowArrays,
    cascade_scale_hz_per_mm,
    choose_orbit_windows,
    plot_cascade,
    plot_orbits,
)
from rubexp.report.fig_whirl import plot_whirl
from rubexp.report.figures import outputs_for, plot_theory, resolve_figures
from rubexp.rig import load_rig

RIG = load_rig("choi1994-case1")
A_OVER_C = RIG.contact_radius_m / RIG.clearance_m


def _table() -> pd.DataFrame:
    speeds = np.array([3.0, 5.0, 8.0, 12.0, 14.0, 12.0, 8.0])
    regimes = ["no_rub", "backward_rolling", "backward_slipping", "partial_rub",
               "partial_rub", "backward_rolling", "backward_slipping"]
    whirl = np.array([3.0, -A_OVER_C * 5, -19.4, 12.0, 14.0, -A_OVER_C * 12, -19.3])
    return pd.DataFrame({
        "record": [f"r{i}.h5" for i in range(7)], "window": 0, "speed_hz": speeds,
        "whirl_hz": whirl, "regime": regimes, "confidence": np.linspace(0.6, 0.9, 7),
        "rotor_runout_mm": np.linspace(0.2, 1.4, 7), "stator_runout_mm": np.linspace(0, .3, 7),
        "sweep_direction": ["up"] * 5 + ["down"] * 2,
    })


def _lines(ax) -> dict[str, np.ndarray]:
    return {ln.get_gid(): ln.get_xydata() for ln in ax.get_lines() if ln.get_gid()}


def test_whirl_points_equal_the_table_and_lines_equal_the_theory() -> None:
    df = _table()
    fd = plot_whirl(df, RIG)
    np.testing.assert_array_equal(fd.measured["speed_hz"], df["speed_hz"])
    np.testing.assert_array_equal(fd.measured["whirl_hz"], df["whirl_hz"])
    lines = _lines(fd.figure.axes[0])
    # every table row is drawn once, under its regime and direction
    drawn = np.concatenate([xy for gid, xy in lines.items() if gid.startswith("measured:")])
    assert sorted(map(tuple, drawn)) == sorted(zip(df["speed_hz"], df["whirl_hz"], strict=True))
    up = lines["measured:backward_rolling:up"]
    np.testing.assert_array_equal(up, [[5.0, -A_OVER_C * 5]])
    # theory: rolling line is -a Omega / C exactly (1e-12: float round-off only) where drawn
    roll = lines["theory:backward_rolling"]
    ok = np.isfinite(roll[:, 1])
    np.testing.assert_allclose(roll[ok, 1], theory.rolling_whirl_hz(RIG, roll[ok, 0]),
                               rtol=1e-12)
    t = theory.transitions(RIG)
    # drawn from 3.78 Hz (backward rolling from), grid step 0.0185 Hz bounds the edge error
    step = roll[1, 0] - roll[0, 0]
    assert abs(roll[ok, 0].min() - t.backward_rolling_from_hz) <= step
    slip = lines["theory:backward_slipping"]
    sok = np.isfinite(slip[:, 1])
    np.testing.assert_allclose(slip[sok, 1], -t.w_rs_plus_hz, rtol=1e-12)
    assert abs(slip[sok, 0].min() - t.backward_slipping_from_hz) <= step
    assert abs(slip[sok, 0].max() - t.omega_slip_hz) <= step
    # coast-down only: slipping below the end of rolling on the way down (10.99 Hz)
    down = lines["theory:backward_slipping_down"]
    dok = np.isfinite(down[:, 1])
    assert abs(down[dok, 0].max() - t.rolling_down_to_hz) <= step
    assert not (sok & dok).any()
    np.testing.assert_array_equal(lines["theory:1x"][:, 0], lines["theory:1x"][:, 1])
    # the figure's title (over the regime map above the plot) names the rig, once
    titles = [a.get_title() for a in fd.figure.axes] + [t.get_text() for t in fd.figure.texts]
    assert sum("choi1994-case1" in t for t in titles) == 1


def test_runout_points_and_theory() -> None:
    df = _table()
    fd = plot_runout(df, RIG)
    np.testing.assert_array_equal(fd.measured["rotor_runout_mm"], df["rotor_runout_mm"])
    np.testing.assert_array_equal(fd.measured["stator_runout_mm"], df["stator_runout_mm"])
    rotor = _lines(fd.figure.axes[0])
    xy = rotor["theory:rotor_rolling"]
    ok = np.isfinite(xy[:, 1])
    fr = theory.full_rub(RIG, theory.rolling_whirl_hz(RIG, xy[ok, 0]))
    np.testing.assert_allclose(xy[ok, 1], fr.rotor_runout_m * 1e3, rtol=1e-12)
    free = rotor["theory:rotor_free"]
    np.testing.assert_allclose(free[:, 1], np.abs(theory.jeffcott_response(RIG, free[:, 0]))
                               * 1e3, rtol=1e-12)
    band_lo = fd.theory["rotor_band_min"]
    sel = np.isfinite(band_lo[:, 1])
    lo, _ = theory.runout_band(RIG, band_lo[sel, 0])
    np.testing.assert_allclose(band_lo[sel, 1], lo * 1e3, rtol=1e-12)
    np.testing.assert_allclose(rotor["theory:clearance"][:, 1], RIG.clearance_m * 1e3)
    stator = _lines(fd.figure.axes[1])
    np.testing.assert_allclose(stator["theory:stator_rolling"][ok, 1],
                               fr.stator_runout_m * 1e3, rtol=1e-12)


def test_runout_without_eccentricity_says_so() -> None:
    import dataclasses

    rig = dataclasses.replace(RIG, eccentricity_m=None)
    fd = plot_runout(_table(), rig)
    assert "rotor_free" not in fd.theory and fd.notes


def _windows() -> list[WindowArrays]:
    f = np.linspace(-50, 50, 201)
    out = []
    for i, (s, w) in enumerate(((5.0, -15.5), (8.0, -19.5), (12.0, 12.0))):
        amp = 1e-3 * (i + 1) * np.exp(-0.5 * ((f - w) / 0.8) ** 2)
        t = np.linspace(0, 1, 400)
        z = 1e-3 * np.exp(2j * np.pi * w * t)
        out.append(WindowArrays(f"r{i}.h5", 0, s, "backward_rolling",
                                {"rotor_spectrum_freq_hz": f, "rotor_spectrum_amplitude_m": amp,
                                 "rotor_orbit_m": z, "stator_orbit_m": 0.1 * z,
                                 "relative_orbit_m": 0.9 * z}))
    return out


def test_cascade_lines_equal_the_spectra() -> None:
    wins = _windows()
    fd = plot_cascade(wins, RIG, freq_limit_hz=40.0)
    scale = cascade_scale_hz_per_mm(wins)
    # largest line (3 mm) spans 2.5 speed steps: median step of (3, 4) Hz = 3.5 Hz
    assert scale == pytest.approx(2.5 * 3.5 / 3.0)
    lines = _lines(fd.figure.axes[0])
    for w in wins:
        xy = lines[f"measured:{w.key}"]
        f = w.arrays["rotor_spectrum_freq_hz"]
        sel = np.abs(f) <= 40.0
        np.testing.assert_array_equal(xy[:, 0], f[sel])
        np.testing.assert_allclose((xy[:, 1] - w.speed_hz) / scale,
                                   w.arrays["rotor_spectrum_amplitude_m"][sel] * 1e3,
                                   rtol=1e-12, atol=1e-15)
    roll = lines["theory:backward_rolling"]
    ok = np.isfinite(roll[:, 0])
    np.testing.assert_allclose(roll[ok, 0], theory.rolling_whirl_hz(RIG, roll[ok, 1]),
                               rtol=1e-12)


def test_orbits_and_clearance_circle() -> None:
    wins = _windows()[:2]
    fd = plot_orbits(wins, RIG)
    for w in wins:
        for who in ("rotor", "stator", "relative"):
            z = w.arrays[f"{who}_orbit_m"]
            np.testing.assert_allclose(fd.measured[f"{w.key}/{who}"],
                                       np.column_stack([z.real, z.imag]) * 1e3, rtol=1e-12)
    circle = fd.theory["clearance"]
    np.testing.assert_allclose(np.hypot(circle[:, 0], circle[:, 1]), RIG.clearance_m * 1e3)


def test_choose_orbit_windows() -> None:
    df = _table()
    # one per regime, most confident: rolling -> r5 (conf 0.85 > r1), slipping -> r6
    chosen = choose_orbit_windows(df)
    assert chosen == [("r0.h5", 0), ("r4.h5", 0), ("r5.h5", 0), ("r6.h5", 0)]
    assert choose_orbit_windows(df, ["r2"]) == [("r2.h5", 0)]
    from rubexp._validate import RubexpError

    with pytest.raises(RubexpError, match="records.*nope"):
        choose_orbit_windows(df, ["nope"])


def test_theory_figure_lines_equal_the_model() -> None:
    fd = plot_theory(RIG)
    xy = fd.theory["stiffness:rotor"]
    np.testing.assert_allclose(xy[:, 1], np.abs(theory.dynamic_stiffness(RIG, xy[:, 0]).rotor),
                               rtol=1e-12)
    xy = fd.theory["forces:normal_force"]
    np.testing.assert_allclose(xy[:, 1], theory.full_rub(RIG, xy[:, 0]).normal_force_n,
                               rtol=1e-12)
    assert len(fd.figure.axes) == 4


def test_figure_needs() -> None:
    assert outputs_for("whirl") == ("speed", "whirl", "regime")
    assert outputs_for(["theory"]) == ()
    assert outputs_for("orbits,cascade") == ("speed", "spectra")
    assert resolve_figures(None) == ("whirl", "runout", "forces", "cascade", "orbits", "bode",
                                     "polar", "theory")
    assert outputs_for("forces") == ("speed", "regime", "forces")
    assert outputs_for("bode,polar") == ("eccentricity",)
    from rubexp._validate import RubexpError

    with pytest.raises(RubexpError, match="figure"):
        resolve_figures(["whirl", "nyquist"])


def _print_signature(handle) -> tuple:
    """What tells a legend entry apart on a black-and-white print (colour left out)."""
    from matplotlib.collections import PathCollection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if isinstance(handle, Line2D):
        face = handle.get_markerfacecolor()
        face = face if isinstance(face, str) else tuple(np.ravel(face))
        filled = face not in ("none", (0, 0, 0, 0))
        # the dash sequence itself (custom dashes all report linestyle "--"); matplotlib keeps
        # it in a private attribute, hence the fallback
        offset, dashes = getattr(handle, "_unscaled_dash_pattern", (0, None))
        return ("line", handle.get_linestyle(), None if dashes is None else tuple(dashes),
                handle.get_linewidth(), handle.get_marker(), filled)
    if isinstance(handle, Patch):
        return ("patch", handle.get_hatch(), handle.get_fill())
    if isinstance(handle, PathCollection):
        return ("points", id(handle.get_paths()[0]) if handle.get_paths() else None)
    return (type(handle).__name__,)


@pytest.mark.parametrize("figure", ["whirl", "runout"])
def test_every_series_is_told_apart_without_colour(figure: str) -> None:
    df = _table()
    fd = plot_whirl(df, RIG) if figure == "whirl" else plot_runout(df, RIG, eccentricity_m=5e-4)
    for ax in fd.figure.axes:
        legend = ax.get_legend()
        if legend is None:
            continue
        handles = legend.legend_handles
        sigs = [_print_signature(h) for h in handles]
        labels = [t.get_text() for t in legend.get_texts()]
        assert len(set(sigs)) == len(sigs), list(zip(labels, sigs, strict=True))
        assert "(" in ax.get_ylabel()  # units on every y axis
    # units on the (shared) x axis, and the rig's name in the title
    assert "(" in fd.figure.axes[-1].get_xlabel() or "(" in fd.figure.axes[0].get_xlabel()
    assert RIG.name in fd.figure.axes[0].get_title() or RIG.name in fd.figure.texts[0].get_text()

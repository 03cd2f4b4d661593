"""Runout against rotor speed (the paper's Figs. 11 and 13): rotor and stator, over theory, and
the rotor's whirl and 1X components that make it up.

Theory: Eq. 7 at the rolling whirl ``-a Omega / C`` where rolling can exist; for slipping,
Eq. 7 at the friction-limited slipping whirl (``T / N = mu``, :mod:`rubexp.theory.runout`;
with the rig's friction coefficient, else the run's measured one, as the legend says) and
at the paper's ``-w_rs+``, where the radii are near their peak; for each slipping window,
Eq. 7 at the whirl it was measured to slip at, plus the 1X in contact (a mark beside each
point: the theory at the state the rig was in); the beat band that the eccentricity opens
around rolling (Eq. 11-12, swept over the unbalance phase); the free (stator-free) Jeffcott
response; the clearance. In full rub the unbalance drives rotor and stator together at 1X
(the sum of Eq. 1-2, where the contact force cancels, ``D_r Z_r + D_s Z_s = U``, with the
relative orbit at the clearance carrying no 1X): ``Z_1X = U / D_rs(Omega)``,
``U = M_r e Omega^2`` with the run's fitted eccentricity. It resonates at the coupled natural
frequency ``w_rs+``, which is why the runout of a rolling rotor rises towards it (case 1: 1X
2.4 mm at 20 Hz while the whirl stays at 0.6 mm); the total 0-peak runout is then about the
sum of the two radii.

The stator panel draws the accelerometers' noise floor (``stator_noise_floor_mm``: the runout
their noise alone gives after double integration) and greys out the windows below it. The
components panel draws the rotor orbit's own line at the whirl (``rotor_whirl_line_mm``) over
the theory's rotor whirl radius, and its forward 1X over the theory's 1X.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from rubexp.report.fig_common import (
    BELOW_FLOOR_COLOR,
    FigureData,
    clear_top,
    finish_axes,
    new_figure,
    plot_theory_line,
    report_style,
    theory_line_style,
)
from rubexp.report.fig_slipping import (
    MEASURED_WHIRL_MARK,
    PAPER_SLIPPING_LABEL,
    PAPER_SLIPPING_STYLE,
    friction_for_theory,
    slipping_at_measured_whirl,
    slipping_friction_label,
)
from rubexp.report.fig_whirl import measured_points, scatter_by_regime, speed_grid_hz
from rubexp.rig import Rig

__all__ = ["plot_runout", "runout_theory_lines", "synchronous_in_contact_m"]

NEEDS: tuple[str, ...] = ("speed", "runout", "regime", "eccentricity")
_MM = 1e3
#: The rotor orbit's line at the whirl (the whirl component of the rotor runout).
WHIRL_LINE_COLUMN = "rotor_whirl_line_mm"


def synchronous_in_contact_m(rig: Rig, speed_hz: np.ndarray, eccentricity_m: float
                             ) -> np.ndarray:
    """``|U / D_rs(Omega)|`` (m): the 1X radius of rotor and stator carried together in full
    rub by the unbalance ``U = M_r e Omega^2`` (:func:`rubexp.theory.contact_1x_m`)."""
    from rubexp import theory

    return theory.contact_1x_m(rig, speed_hz, eccentricity_m)


def runout_theory_lines(rig: Rig, speed_hz: np.ndarray, eccentricity_m: float | None = None,
                        friction_coefficient: float | None = None
                        ) -> tuple[dict[str, np.ndarray], tuple[str, ...]]:
    """Theory runouts over a speed grid, each an (n, 2) array of (speed Hz, runout mm).

    Parameters
    ----------
    rig : Rig
    speed_hz : ndarray
    eccentricity_m : float, optional
        Defaults to the rig's.
    friction_coefficient : float, optional
        For the friction-limited slipping whirl; defaults to the rig's.

    Returns
    -------
    lines : dict
        ``rotor_rolling``, ``stator_rolling`` (Eq. 7 at ``-a Omega / C``),
        ``rotor_slipping_friction``, ``stator_slipping_friction`` (Eq. 7 at the
        friction-limited slipping whirl, over the speeds of the whirl figure's line of it;
        only with a coefficient and a root; with an eccentricity also
        ``rotor_slipping_friction_total``, ``stator_slipping_friction_total``, the 1X in
        contact added), ``rotor_slipping``, ``stator_slipping`` (the paper's Eq. 7 at
        ``-w_rs+``), and when an
        eccentricity is known ``rotor_band_min``, ``rotor_band_max`` (beat band around
        rolling), ``rotor_free`` (``|z|`` of the Jeffcott response), ``x1_contact`` (the
        1X of full rub, :func:`synchronous_in_contact_m`, where rolling can exist) and
        ``rotor_rolling_total``, ``stator_rolling_total`` (rolling plus that 1X: the two
        radii added); NaN outside the speeds where each applies.
    notes : tuple of str
        What was left out and why.
    """
    from rubexp import theory
    from rubexp.report.fig_whirl import whirl_theory_lines

    speed = np.asarray(speed_hz, dtype=float)
    up = theory.regimes_at(rig, speed, direction="up")
    down = theory.regimes_at(rig, speed, direction="down")
    rolling_ok = np.asarray(up["backward_rolling"]) | np.asarray(down["backward_rolling"])
    slip_ok = np.asarray(up["backward_slipping"]) | np.asarray(down["backward_slipping"])
    w_roll = np.asarray(theory.rolling_whirl_hz(rig, speed))
    roll = theory.full_rub(rig, w_roll)
    w_rs_plus, _ = theory.crossing_frequencies(rig)
    slip = theory.full_rub(rig, np.full(speed.shape, -w_rs_plus))

    def line(y_m: np.ndarray, mask: np.ndarray) -> np.ndarray:
        return np.column_stack([speed, np.where(mask, np.asarray(y_m) * _MM, np.nan)])

    lines = {
        "rotor_rolling": line(roll.rotor_runout_m, rolling_ok),
        "stator_rolling": line(roll.stator_runout_m, rolling_ok),
        "rotor_slipping": line(slip.rotor_runout_m, slip_ok),
        "stator_slipping": line(slip.stator_runout_m, slip_ok),
    }
    w_f = whirl_theory_lines(rig, speed, friction_coefficient).get(
        "backward_slipping_friction")
    e = eccentricity_m if eccentricity_m is not None else rig.eccentricity_m
    if w_f is not None:  # one decision of where the friction-limited slipping applies
        ok = np.isfinite(w_f[:, 1])
        fric = theory.runouts_at_whirl(rig, np.where(ok, w_f[:, 1], 0.0), speed,
                                       eccentricity_m=e)
        lines["rotor_slipping_friction"] = line(fric.rotor_whirl_m, ok)
        lines["stator_slipping_friction"] = line(fric.stator_whirl_m, ok)
        if e is not None:
            lines["rotor_slipping_friction_total"] = line(fric.rotor_runout_m, ok)
            lines["stator_slipping_friction_total"] = line(fric.stator_runout_m, ok)
    notes: list[str] = []
    if e is None:
        notes.append("no eccentricity known (no baseline fit, none in rig.toml): "
                     "no eccentricity band, no free response and no 1X in contact")
        return lines, tuple(notes)
    sel = rolling_ok & (speed > 0)
    lo = np.full(speed.shape, np.nan)
    hi = np.full(speed.shape, np.nan)
    if sel.any():
        b_lo, b_hi = theory.runout_band(rig, speed[sel], eccentricity_m=e)
        lo[sel], hi[sel] = np.asarray(b_lo), np.asarray(b_hi)
    lines["rotor_band_min"] = np.column_stack([speed, lo * _MM])
    lines["rotor_band_max"] = np.column_stack([speed, hi * _MM])
    free = np.abs(theory.jeffcott_response(rig, speed, eccentricity_m=e))
    lines["rotor_free"] = np.column_stack([speed, free * _MM])
    x1 = theory.contact_1x_m(rig, speed, e)
    lines["x1_contact"] = line(x1, rolling_ok)
    lines["rotor_rolling_total"] = line(roll.rotor_runout_m + x1, rolling_ok)
    lines["stator_rolling_total"] = line(roll.stator_runout_m + x1, rolling_ok)
    return lines, tuple(notes)


def plot_runout(results: pd.DataFrame, rig: Rig, ax: Any = None, *,
                eccentricity_m: float | None = None, friction_coefficient: float | None = None,
                friction_source: str = "run's estimate") -> FigureData:
    """Rotor (top) and stator (middle) runout against rotor speed, and the rotor's whirl and
    1X components (bottom), measured over theory.

    Parameters
    ----------
    results : DataFrame
        Results table (``speed_hz``, ``rotor_runout_mm``, ``stator_runout_mm``, ``regime``;
        ``whirl_hz``, ``rotor_whirl_line_mm``, ``x1_forward_mm``, ``stator_noise_floor_mm``
        when present).
    rig : Rig
    ax : sequence of three matplotlib Axes, optional
        (rotor, stator, components) axes to draw into.
    eccentricity_m : float, optional
        The run's eccentricity (baseline fit); defaults to the rig's.
    friction_coefficient : float, optional
        The run's measured coefficient, for the friction-limited slipping whirl when the rig
        has none (the legend says which is used).
    friction_source : str
        What ``friction_coefficient`` is, for the legend.

    Returns
    -------
    FigureData
        ``measured``: ``speed_hz``, ``rotor_runout_mm``, ``regime``, ``direction``;
        ``stator_speed_hz``, ``stator_runout_mm``, ``stator_below_floor`` (bool) and
        ``noise_floor`` ((speed, mm) as drawn); ``whirl_component`` (the rotor orbit's line
        at the whirl) and ``x1_component`` ((speed, mm) as drawn); ``theory``: the lines of
        :func:`runout_theory_lines` and the marks of
        :func:`~rubexp.report.fig_slipping.slipping_at_measured_whirl` (mm).
    """
    with report_style():
        return _draw_runout(results, rig, ax, eccentricity_m,
                            friction_for_theory(rig, friction_coefficient, friction_source))


def _draw_runout(results: pd.DataFrame, rig: Rig, ax: Any, eccentricity_m: float | None,
                 friction: tuple[float | None, str]) -> FigureData:
    if ax is None:
        fig, axes = new_figure(3, 1, width_in=9.0, height_in=9.5, sharex=True)
        ax_r, ax_s, ax_c = axes[0, 0], axes[1, 0], axes[2, 0]
    else:
        ax_r, ax_s, ax_c = ax
        fig = ax_r.figure
    speed = speed_grid_hz(results)
    mu, mu_source = friction
    lines, theory_notes = runout_theory_lines(rig, speed, eccentricity_m, mu)
    notes = list(theory_notes)
    if "rotor_slipping_friction" not in lines:
        notes.append("no friction-limited slipping branch: " + (
            "no friction coefficient (none in rig.toml, none measured)" if mu is None
            else "the theory has no slipping at that whirl for this rig"))
    marks = slipping_at_measured_whirl(results, rig, eccentricity_m)
    c_mm = rig.clearance_m * _MM
    measured: dict[str, np.ndarray] = {}
    # --- rotor
    if "rotor_band_min" in lines:
        lo, hi = lines["rotor_band_min"][:, 1], lines["rotor_band_max"][:, 1]
        if np.isfinite(lo).any():
            ax_r.fill_between(speed, lo, hi, facecolor="0.85", edgecolor="0.5", hatch="//",
                              linewidth=0.3, label="theory: rolling with eccentricity (beat "
                              "band)", gid="theory:rotor_band", zorder=1)
        plot_theory_line(ax_r, speed, lines["rotor_free"][:, 1],
                         label="theory: free rotor (Jeffcott)", gid="theory:rotor_free",
                         **theory_line_style(2))
        plot_theory_line(ax_r, speed, lines["rotor_rolling_total"][:, 1],
                         label="theory: rolling + 1X in contact (radii added)",
                         gid="theory:rotor_rolling_total", **theory_line_style(3))
        plot_theory_line(ax_s, speed, lines["stator_rolling_total"][:, 1],
                         label="theory: rolling + 1X in contact (radii added)",
                         gid="theory:stator_rolling_total", **theory_line_style(3))
    for a, who in ((ax_r, "rotor"), (ax_s, "stator")):
        plot_theory_line(a, speed, lines[f"{who}_rolling"][:, 1],
                         label="theory: backward rolling (Eq. 7)", gid=f"theory:{who}_rolling",
                         **theory_line_style(0))
        # the 0-peak runout: the whirl radius plus the 1X in contact when it is known
        for key, eq in ((f"{who}_slipping_friction_total", "Eq. 7 + 1X in contact"),
                        (f"{who}_slipping_friction", "Eq. 7")):
            if key in lines:
                plot_theory_line(a, speed, lines[key][:, 1],
                                 label=slipping_friction_label(rig, mu, mu_source, eq=eq),
                                 gid=f"theory:{key}", **theory_line_style(1))
                break
        plot_theory_line(a, speed, lines[f"{who}_slipping"][:, 1], label=PAPER_SLIPPING_LABEL,
                         gid=f"theory:{who}_slipping", **PAPER_SLIPPING_STYLE)
        xy = marks[f"{who}_at_measured_whirl"]
        if len(xy):
            a.plot(xy[:, 0], xy[:, 1], label="theory at each slipping window's measured "
                   "whirl (Eq. 7 + 1X in contact)", gid=f"theory:{who}_at_measured_whirl",
                   **MEASURED_WHIRL_MARK)
    ax_r.axhline(c_mm, color="black", linewidth=0.8, linestyle=(0, (1, 2)),
                 label=f"clearance C = {c_mm:.3g} mm", gid="theory:clearance")
    pts_r = measured_points(results, "rotor_runout_mm")
    scatter_by_regime(ax_r, pts_r, "rotor_runout_mm")
    top_r = max(1.6 * c_mm, float(np.nanmax(pts_r["rotor_runout_mm"], initial=0.0)))
    ax_r.set_ylim(0.0, clear_top(top_r, [lines[k] for k in lines if k.startswith("rotor")]))
    measured.update({
        "speed_hz": pts_r["speed_hz"].to_numpy(),
        "rotor_runout_mm": pts_r["rotor_runout_mm"].to_numpy(),
        "regime": pts_r["regime"].to_numpy(), "direction": pts_r["direction"].to_numpy()})
    # --- stator, with the noise floor
    pts_s = measured_points(results, "stator_runout_mm")
    floor_s = _noise_floor(results, pts_s)
    below = pts_s["stator_runout_mm"].to_numpy() <= floor_s
    scatter_by_regime(ax_s, pts_s[~below], "stator_runout_mm")
    if below.any():
        scatter_by_regime(ax_s, pts_s[below], "stator_runout_mm", series="floor:",
                          color=BELOW_FLOOR_COLOR,
                          label="below the noise floor: noise, not motion (grey)")
    if np.isfinite(floor_s).any():
        order = np.argsort(pts_s["speed_hz"].to_numpy(), kind="stable")
        fx, fy = pts_s["speed_hz"].to_numpy()[order], floor_s[order]
        ax_s.fill_between(fx, 0.0, fy, step="mid", facecolor="0.88", edgecolor="0.35",
                          linewidth=0.8, label="accelerometer noise floor: the runout of the "
                          f"noise alone ({np.nanmax(fy):.2g} mm at {fx[np.nanargmax(fy)]:.3g} "
                          "Hz)", gid="measured:noise_floor", zorder=0.5)
        measured["noise_floor"] = np.column_stack([fx, fy])
    else:
        notes.append("no stator noise floor in the results (process with the "
                     "forces output)")
    stator_lines = [lines[k] for k in lines if k.startswith("stator")]
    top_s = max(0.1 * c_mm, float(np.nanmax(pts_s["stator_runout_mm"], initial=0.0)))
    ax_s.set_ylim(0.0, clear_top(top_s, stator_lines))
    measured.update({"stator_speed_hz": pts_s["speed_hz"].to_numpy(),
                     "stator_runout_mm": pts_s["stator_runout_mm"].to_numpy(),
                     "stator_below_floor": below})
    # --- components of the rotor orbit
    comp_lines = _draw_components(ax_c, results, lines, speed, measured,
                                  slipping_friction_label(rig, mu, mu_source, "whirl, "),
                                  marks["whirl_at_measured_whirl"], notes)
    ax_s.set_xlim(0.0, speed[-1])
    finish_axes(ax_r, xlabel="", ylabel="rotor runout, 0-peak (mm)",
                title="Runout against rotor speed", rig_name=rig.name, legend_loc="outside")
    finish_axes(ax_s, xlabel="", ylabel="stator runout, 0-peak (mm)", legend_loc="outside")
    finish_axes(ax_c, xlabel="rotor speed $\\Omega$ (Hz)",
                ylabel="rotor orbit components, radius (mm)", legend_loc="outside")
    lines.update(comp_lines)
    lines.update({k: v for k, v in marks.items()
                  if k.split("_")[0] in ("rotor", "stator", "whirl")})
    return FigureData("runout", fig, measured, lines, tuple(notes))


def _noise_floor(results: pd.DataFrame, pts: pd.DataFrame) -> np.ndarray:
    """The noise floor of each stator point (NaN where the results have none)."""
    if "stator_noise_floor_mm" not in results.columns:
        return np.full(len(pts), np.nan)
    df = pd.DataFrame({
        "speed_hz": pd.to_numeric(results["speed_hz"], errors="coerce"),
        "runout": pd.to_numeric(results["stator_runout_mm"], errors="coerce"),
        "floor": pd.to_numeric(results["stator_noise_floor_mm"], errors="coerce")})
    df = df[np.isfinite(df["speed_hz"]) & np.isfinite(df["runout"])].reset_index(drop=True)
    return df["floor"].to_numpy(dtype=float)  # measured_points keeps the same rows in order


def _draw_components(ax: Any, results: pd.DataFrame, lines: dict[str, np.ndarray],
                     speed: np.ndarray, measured: dict[str, np.ndarray], friction_label: str,
                     marks: np.ndarray, notes: list[str]) -> dict[str, np.ndarray]:
    """The rotor orbit's line at the whirl and its forward 1X, each over the theory of the
    same quantity: the rotor's whirl radius (Eq. 7) and the 1X."""
    sp = pd.to_numeric(results["speed_hz"], errors="coerce").to_numpy(dtype=float)
    if "rotor_band_min" in lines and np.isfinite(lines["rotor_band_min"][:, 1]).any():
        ax.fill_between(speed, lines["rotor_band_min"][:, 1], lines["rotor_band_max"][:, 1],
                        facecolor="0.85", edgecolor="0.5", hatch="//", linewidth=0.3,
                        label="theory: whirl, rolling with eccentricity (Eq. 11-12 band)",
                        gid="theory:whirl_band", zorder=1)
    plot_theory_line(ax, speed, lines["rotor_rolling"][:, 1],
                     label="theory: whirl, backward rolling (Eq. 7)",
                     gid="theory:whirl_rolling", **theory_line_style(0))
    if "rotor_slipping_friction" in lines:
        plot_theory_line(ax, speed, lines["rotor_slipping_friction"][:, 1],
                         label=friction_label, gid="theory:whirl_slipping_friction",
                         **theory_line_style(1))
    plot_theory_line(ax, speed, lines["rotor_slipping"][:, 1],
                     label="paper: whirl, slipping locked at $-\\omega_{rs}^+$ (Eq. 7)",
                     gid="theory:whirl_slipping", **PAPER_SLIPPING_STYLE)
    if len(marks):
        ax.plot(marks[:, 0], marks[:, 1], label="theory: whirl at each slipping window's "
                "measured whirl (Eq. 7)", gid="theory:whirl_at_measured_whirl",
                **MEASURED_WHIRL_MARK)
    if "x1_contact" in lines:
        plot_theory_line(ax, speed, lines["x1_contact"][:, 1],
                         label="theory: 1X in full rub, $|U / D_{rs}(\\Omega)|$",
                         gid="theory:x1_contact", **theory_line_style(4))
        plot_theory_line(ax, speed, lines["rotor_free"][:, 1],
                         label="theory: 1X of the free rotor (Jeffcott)",
                         gid="theory:x1_free", **theory_line_style(2))
    data_top = 0.1
    if WHIRL_LINE_COLUMN in results.columns and "whirl_hz" in results.columns:
        wa = pd.to_numeric(results[WHIRL_LINE_COLUMN], errors="coerce").to_numpy(float)
        wh = pd.to_numeric(results["whirl_hz"], errors="coerce").to_numpy(float)
        # a whirl that is the 1X itself is drawn once, as the 1X
        ok = np.isfinite(sp) & np.isfinite(wa) & (np.abs(wh - sp) > 0.02 * np.abs(sp))
        xy = np.column_stack([sp[ok], wa[ok]])
        ax.plot(xy[:, 0], xy[:, 1], linestyle="none", marker="o", color="black",
                markersize=4.5, label="measured: rotor orbit's line at the whirl",
                gid="measured:whirl_component", zorder=3)
        measured["whirl_component"] = xy
        data_top = max(data_top, float(np.max(xy[:, 1], initial=0.0)))
    else:
        notes.append(f"no {WHIRL_LINE_COLUMN} in the results (processed by an older rubexp): "
                     "the rotor's whirl line is not drawn")
    if "x1_forward_mm" in results.columns:
        x1 = pd.to_numeric(results["x1_forward_mm"], errors="coerce").to_numpy(float)
        ok = np.isfinite(sp) & np.isfinite(x1)
        xy = np.column_stack([sp[ok], x1[ok]])
        ax.plot(xy[:, 0], xy[:, 1], linestyle="none", marker="s", fillstyle="none",
                color="black", markersize=6.5, markeredgewidth=0.9,
                label="measured forward 1X line", gid="measured:x1_component", zorder=3.5)
        measured["x1_component"] = xy
        data_top = max(data_top, float(np.max(xy[:, 1], initial=0.0)))
    comp = {"whirl_rolling": lines["rotor_rolling"], "whirl_slipping": lines["rotor_slipping"]}
    if "rotor_slipping_friction" in lines:
        comp["whirl_slipping_friction"] = lines["rotor_slipping_friction"]
    if "x1_contact" in lines:
        comp.update(x1_free=lines["rotor_free"])
    ax.set_ylim(0.0, clear_top(data_top, [*comp.values(), lines.get("x1_contact",
                                                                    np.empty((0, 2)))]))
    return comp

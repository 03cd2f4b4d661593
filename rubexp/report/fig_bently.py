"""The Bently plots of the stator-free baseline: Bode (1X amplitude and phase lag against speed)
and polar (the same vectors in the complex plane), over the Jeffcott fit.

The vectors are the baseline's 1X vectors in one shaft-angle reference
(``run.json["eccentricity"]["vectors_mm"]``), slow-roll compensated: the fitted slow-roll
vector ``R0`` (the probes' runout) is subtracted, leaving the unbalance response
``e exp(i b) h(f)``, ``h = f^2 / (f_n^2 - f^2 + i eta f_n f)``. The gear has no
once-per-revolution mark, so the phase is referred to the fitted unbalance direction ``b``:
the lag is ``b - arg(z - R0)``, 0 at slow roll, 90 degrees at the critical speed, 180 above.
The Bode band is 1.96 standard uncertainties of the fit
(:func:`rubexp.analysis.eccentricity.response_band`, from the fit's covariance).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from rubexp.report.fig_common import (
    FigureData,
    clear_top,
    finish_axes,
    new_figure,
    report_style,
    theory_line_style,
)

__all__ = ["BentlyData", "bently_data", "plot_bode", "plot_polar", "amplitude_factor"]

#: Coverage factor of the band (95 % for a normal error).
BAND_K = 1.96


def amplitude_factor(amplitude: str) -> tuple[float, str]:
    """The factor from a 0-peak amplitude to the one shown and its name: ``("0-peak")`` 1,
    ``("pp")`` 2 (peak-to-peak of a 1X vector's circle, as Bently instruments read it)."""
    from rubexp._validate import check_option
    from rubexp.rig import REPORT_AMPLITUDES

    check_option(amplitude, REPORT_AMPLITUDES, "amplitude")
    return (2.0, "peak-to-peak") if amplitude == "pp" else (1.0, "0-peak")


class BentlyData:
    """The compensated baseline vectors and the fit, from ``run.json["eccentricity"]``.

    Attributes
    ----------
    speed_hz : ndarray
    vector_mm : complex ndarray
        Slow-roll compensated 1X vectors, in the unbalance frame (multiplied by
        ``exp(-i b)``).
    raw_amplitude_mm : ndarray
        ``|z|`` before compensation.
    lag_deg : ndarray
        ``-arg`` of ``vector_mm``, unwrapped to lie within 180 degrees of the fit's lag.
    eccentricity_mm, natural_frequency_hz, loss_factor : float
    covariance : (6, 6) ndarray
        Of the fit's parameters, SI (``run.json``'s ``covariance``).
    """

    def __init__(self, ecc: Mapping[str, Any]) -> None:
        self.ecc = ecc
        self.speed_hz = np.asarray(ecc["speeds_hz"], dtype=float)
        v = np.asarray([complex(a, b) for a, b in ecc["vectors_mm"]])
        r0 = complex(*ecc["slow_roll_vector_mm"])
        b = float(ecc["phase_rad"])
        self.raw_amplitude_mm = np.abs(v)
        self.vector_mm = (v - r0) * np.exp(-1j * b)
        self.eccentricity_mm = float(ecc["eccentricity_mm"])
        self.natural_frequency_hz = float(ecc["natural_frequency_hz"])
        self.natural_frequency_std_hz = float(ecc.get("natural_frequency_std_hz", np.nan))
        self.loss_factor = float(ecc["loss_factor"])
        self.slow_roll_mm = abs(r0)
        self.covariance = np.asarray(ecc["covariance"], dtype=float)
        model_lag = self.band(self.speed_hz).lag_rad
        lag = -np.angle(self.vector_mm)
        lag = model_lag + np.angle(np.exp(1j * (lag - model_lag)))  # within pi of the fit
        self.lag_deg = np.degrees(lag)

    def grid_hz(self, n: int = 600) -> np.ndarray:
        """Speeds for the fitted curves: 0 to 10 % past the fastest point or 1.3 f_n."""
        top = max(1.1 * float(self.speed_hz.max()), 1.3 * self.natural_frequency_hz)
        return np.linspace(0.0, top, n)[1:]

    def band(self, speed_hz: np.ndarray) -> Any:
        """The fit's response and its uncertainty at ``speed_hz`` (m, rad; the anisotropic
        fit's forward response where it found two natural frequencies)."""
        from rubexp.analysis.eccentricity_aniso import run_json_band

        return run_json_band(speed_hz, self.ecc)


def bently_data(ecc: Mapping[str, Any] | None) -> BentlyData | None:
    """:class:`BentlyData` from ``run.json["eccentricity"]``, None without a baseline fit."""
    need = ("speeds_hz", "vectors_mm", "slow_roll_vector_mm", "phase_rad", "covariance",
            "eccentricity_mm", "natural_frequency_hz", "loss_factor")
    if not isinstance(ecc, Mapping) or ecc.get("source") != "baseline_fit" or \
            any(ecc.get(k) is None for k in need):
        return None
    return BentlyData(ecc)


def _no_fit(name: str, rig_name: str) -> FigureData:
    fig, axes = new_figure(width_in=6.0, height_in=2.0)
    ax = axes[0, 0]
    ax.set_axis_off()
    ax.text(0.5, 0.5, "no baseline fit: no stator-free records to draw", ha="center",
            va="center", transform=ax.transAxes)
    ax.set_title(f"{'Bode' if name == 'bode' else 'Polar'} plot - {rig_name}")
    return FigureData(name, fig, {}, {}, ("no baseline Jeffcott fit (no baseline/ records, "
                                          "or too few aligned)",))


def plot_bode(ecc: Mapping[str, Any] | None, rig_name: str, amplitude: str = "0-peak"
              ) -> FigureData:
    """Bode plot of the baseline: compensated 1X amplitude (top) and phase lag (bottom).

    ``amplitude`` is ``"0-peak"`` or ``"pp"`` (peak-to-peak, twice it: rig.toml's
    ``[report] amplitude``).

    Returns
    -------
    FigureData
        ``measured``: ``speed_hz``, ``amplitude_mm``, ``raw_amplitude_mm`` (as shown: 0-peak
        or peak-to-peak), ``lag_deg``; ``theory``: ``fit_amplitude``, ``fit_amplitude_low``,
        ``fit_amplitude_high``, ``fit_lag``, ``fit_lag_low``, ``fit_lag_high`` as (speed Hz,
        mm or degrees).
    """
    with report_style():
        data = bently_data(ecc)
        if data is None:
            return _no_fit("bode", rig_name)
        return _draw_bode(data, rig_name, amplitude)


def _draw_bode(d: BentlyData, rig_name: str, amplitude: str = "0-peak") -> FigureData:
    k, kind = amplitude_factor(amplitude)
    fig, axes = new_figure(2, 1, width_in=8.0, height_in=6.0, sharex=True)
    ax_a, ax_p = axes[0, 0], axes[1, 0]
    f = d.grid_hz()
    band = d.band(f)
    amp, amp_u = k * band.amplitude_m * 1e3, k * BAND_K * band.amplitude_std_m * 1e3
    lag, lag_u = np.degrees(band.lag_rad), BAND_K * np.degrees(band.lag_std_rad)
    theory = {"fit_amplitude": np.column_stack([f, amp]),
              "fit_amplitude_low": np.column_stack([f, amp - amp_u]),
              "fit_amplitude_high": np.column_stack([f, amp + amp_u]),
              "fit_lag": np.column_stack([f, lag]),
              "fit_lag_low": np.column_stack([f, lag - lag_u]),
              "fit_lag_high": np.column_stack([f, lag + lag_u])}
    fit_label = (f"Jeffcott fit: e = {d.eccentricity_mm:.3g} mm, f_n = "
                 f"{d.natural_frequency_hz:.2f} Hz, $\\eta$ = {d.loss_factor:.3g}")
    for ax, key in ((ax_a, "fit_amplitude"), (ax_p, "fit_lag")):
        ax.fill_between(f, theory[f"{key}_low"][:, 1], theory[f"{key}_high"][:, 1],
                        facecolor="0.85", edgecolor="0.55", hatch="//", linewidth=0.3,
                        label=f"fit uncertainty ({BAND_K:g} $\\sigma$)", gid=f"theory:{key}_band",
                        zorder=1)
        ax.plot(f, theory[key][:, 1], label=fit_label, gid=f"theory:{key}",
                **theory_line_style(0))
        ax.axvline(d.natural_frequency_hz, color="0.4", linestyle=":", linewidth=0.9,
                   label=f"f_n = {d.natural_frequency_hz:.2f} Hz", gid="theory:f_n")
    a = k * np.abs(d.vector_mm)
    raw = k * d.raw_amplitude_mm
    ax_a.plot(d.speed_hz, raw, linestyle="none", marker="x", color="0.5",
              markersize=5, label="measured 1X, as measured", gid="measured:raw_amplitude",
              zorder=3)
    ax_a.plot(d.speed_hz, a, linestyle="none", marker="o", color="black", markersize=5,
              label=f"measured 1X, slow roll ({k * d.slow_roll_mm * 1e3:.3g} um {kind}) "
                    "subtracted",
              gid="measured:amplitude", zorder=4)
    ax_p.plot(d.speed_hz, d.lag_deg, linestyle="none", marker="o", color="black",
              markersize=5, label="measured 1X, slow roll subtracted", gid="measured:lag",
              zorder=4)
    top = max(float(np.max(a)), float(np.max(raw)))
    ax_a.set_ylim(0.0, clear_top(top, [theory[k] for k in theory if "amplitude" in k]))
    ax_p.set_ylim(-20.0, 200.0)
    ax_p.set_yticks([0, 45, 90, 135, 180])
    ax_a.set_xlim(0.0, f[-1])
    finish_axes(ax_a, xlabel="", ylabel=f"1X amplitude, {kind} (mm)",
                title="Bode plot of the stator-free baseline", rig_name=rig_name,
                legend_loc="outside")
    finish_axes(ax_p, xlabel="rotor speed $\\Omega$ (Hz)",
                ylabel="phase lag behind the unbalance (deg)", legend_loc="outside")
    measured = {"speed_hz": d.speed_hz, "amplitude_mm": a, "raw_amplitude_mm": raw,
                "lag_deg": d.lag_deg}
    return FigureData("bode", fig, measured, theory)


def plot_polar(ecc: Mapping[str, Any] | None, rig_name: str, amplitude: str = "0-peak"
               ) -> FigureData:
    """Polar plot of the baseline: the compensated 1X vectors on polar axes, angle = phase lag
    behind the unbalance (0 at the top, lag clockwise: against the spin), radius = amplitude
    (0-peak, or peak-to-peak with ``amplitude="pp"``), over the Jeffcott fit's whole
    resonance loop.

    Returns
    -------
    FigureData
        ``measured``: ``speed_hz``, ``vector_mm`` ((x, y) mm, 0-peak, in the unbalance
        frame), ``lag_rad`` and ``amplitude_mm`` (as drawn); ``theory``: ``fit`` ((x, y) mm
        of the fitted response over speed, 0-peak), ``fit_polar`` ((lag rad, amplitude mm) as
        drawn) and ``f_n`` (its point at the natural frequency, (x, y) mm 0-peak).
    """
    with report_style():
        data = bently_data(ecc)
        if data is None:
            return _no_fit("polar", rig_name)
        return _draw_polar(data, rig_name, amplitude)


def _draw_polar(d: BentlyData, rig_name: str, amplitude: str = "0-peak") -> FigureData:
    k, kind = amplitude_factor(amplitude)
    # left: the whole resonance loop (its top e / eta at f_n, 19 mm on case 1); right: the
    # same axes zoomed onto the measured vectors, which lie far inside it
    fig, axes = new_figure(1, 2, width_in=11.0, height_in=6.2,
                           subplot_kw={"projection": "polar"})
    fn, eta = d.natural_frequency_hz, d.loss_factor
    # out to 5 f_n, where the response nears its limit -e
    f = np.linspace(0.0, max(5.0 * fn, 1.1 * float(d.speed_hz.max())), 3000)[1:]
    curve = d.eccentricity_mm * f**2 / (fn**2 - f**2 + 1j * eta * fn * f)
    at_fn = d.eccentricity_mm / (1j * eta)
    if d.ecc.get("anisotropic"):  # the forward response of the two axes
        fb = d.band(np.append(f, fn))
        z = fb.amplitude_m * 1e3 * np.exp(-1j * fb.lag_rad)
        curve, at_fn = z[:-1], complex(z[-1])
    fit_xy = np.column_stack([curve.real, curve.imag])
    fit_polar = np.column_stack([np.unwrap(-np.angle(curve)), k * np.abs(curve)])
    lag = -np.angle(d.vector_mm)
    amp = k * np.abs(d.vector_mm)
    tops = (1.08 * max(k * abs(at_fn), float(np.max(amp))), 1.25 * float(np.max(amp)))
    for i, (ax, top) in enumerate(zip(axes[0], tops, strict=True)):
        ax.set_theta_zero_location("N")
        ax.set_theta_direction(-1)  # lag grows against the spin (x towards y: anticlockwise)
        ax.plot(fit_polar[:, 0], fit_polar[:, 1], gid="theory:fit" if i == 0 else "_",
                label=f"Jeffcott fit: e = {d.eccentricity_mm:.3g} mm, f_n = {fn:.2f} Hz, "
                      f"$\\eta$ = {eta:.3g}", **theory_line_style(0))
        ax.plot(lag, amp, linestyle="none", marker="o", color="black", markersize=5,
                label="measured 1X, slow roll subtracted (speed in Hz)",
                gid="measured:vector" if i == 0 else "measured:vector_zoom", zorder=4)
        ax.plot([-np.angle(at_fn)], [k * abs(at_fn)], linestyle="none", marker="D",
                color="0.3", markersize=6, fillstyle="none", label=f"fit at f_n = {fn:.2f} Hz",
                gid="theory:f_n" if i == 0 else "_", zorder=3)
        ax.set_rlim(0.0, top)
        ax.set_rlabel_position(200.0)
        ax.set_thetagrids(range(0, 360, 45), [f"{a} deg" for a in range(0, 360, 45)],
                          fontsize="small")
        ax.tick_params(axis="y", labelsize="small")
        ax.set_title("the whole resonance loop" if i == 0 else "zoomed onto the measured "
                     "vectors", fontsize="small")
    for j, (t, r, s) in enumerate(zip(lag, amp, d.speed_hz, strict=True)):
        axes[0, 1].annotate(f"{s:.1f}", (t, r), xytext=(3, 5 if j % 2 == 0 else -11),
                            textcoords="offset points", fontsize=7, color="0.25")
    fig.suptitle(f"Polar plot of the stator-free baseline - {rig_name}\nangle: phase lag "
                 f"behind the unbalance (deg, against the spin); radius: 1X amplitude, {kind} "
                 "(mm)", fontsize="medium")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=2, fontsize="small",
               frameon=False)
    measured = {"speed_hz": d.speed_hz,
                "vector_mm": np.column_stack([d.vector_mm.real, d.vector_mm.imag]),
                "lag_rad": lag, "amplitude_mm": amp}
    return FigureData("polar", fig, measured,
                      {"fit": fit_xy, "fit_polar": fit_polar,
                       "f_n": np.array([[at_fn.real, at_fn.imag]])})

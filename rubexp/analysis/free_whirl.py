"""Out of contact a rotor whirls only as a free rotor can, and a stator moves only as a free
stator can: the checks on ``no_rub`` windows (pure).

A rotor that touches nothing is a linear system driven by its unbalance: its steady motion is
the 1X, with what its probes read off the shaft's track at 2X, 3X ... (runout), and anything
else is free vibration at its natural frequency, ``+-f_n``, decaying at ``zeta omega_n``. A
window judged out of contact whose rotor orbit *whirls* (one sense beyond its noise and
beyond :data:`LINE_ORBIT_DIRECTIVITY`, not a line orbit such as mains pickup on both probes or
an anisotropic rotor's free mode) at a line that is neither a multiple of the
speed nor within the free whirl's band about ``f_n`` is driven by a force the rotor alone
cannot give. The contact was misjudged (the clearance in ``rig.toml``, or the scale of a
proximeter or an accelerometer, puts the relative orbit inside a clearance it rolls on), or
the rig has an excitation its model lacks. Its ``no_rub`` is then not trusted: the
confidence is capped at 0.5 (``flag_unexplained_whirl``, :data:`rubexp.pipeline.caps.FLAG_CAPS`)
with the reason, and the run warns.

The band about ``f_n``: ``K_SIGMA`` combined standard uncertainties of the line's frequency
(Cramer-Rao, :func:`rubexp.analysis.whirl.free_line`) and of ``f_n`` (the baseline fit's; 0
for the value in ``rig.toml``), plus the free whirl's half-power half-width
``zeta f_n = eta f_n / 2`` (it decays within the window), plus one bin ``1 / T`` (the peak of a
line that decays within the window may sit a bin off).

A stator is moved by the rotor only through the contact. Out of it, what moves it is its own
free vibration (the ringing after a contact, at its natural frequency ``f_s``) or the shaft's
1X reaching it through the base (the unbalance is the one force a free rotor exerts; runout
lines at 2X, 3X ... are patterns on the shaft's track that push nothing). A window judged out
of contact whose stator moves at the rotor orbit's strongest line, in the rotor's sense (its
line beats its mirror by ``K_SIGMA`` of its noise) and beyond the stator's noise floor
(``stator_noise_floor_mm``: the runout that accelerometer noise alone stays below in 95 % of
windows, a bound on the whole band's noise that no line of noise reaches), neither within a
bin of the 1X nor within the free band about ``f_s`` (``eta_s f_s / 2`` plus one bin), is
pushed by its rotor: ``flag_stator_driven``, with the same cap and consequences as above. It
sees what the rotor's check cannot: a slip whirl that sits on 2X or 3X, or one at the rotor's
natural frequency (a rotor's free whirl there is a transient; a stator pushed along is not).

The other way round, a rotor rolls on the bore only while it touches it: rolling without slip
whirls backward at ``-(a / C) Omega``, and no bouncing contact holds that ratio. A
``partial_rub`` window whose whirl sits at it, within ``K_SIGMA`` of the rig's stated
tolerances on ``a`` and ``C`` (``contact_radius_tolerance``, ``clearance_tolerance``) and of
the whirl's own uncertainty, is rolling; its relative orbit, which leaves the clearance part
of each turn, is not the circle of radius ``C`` that rolling traces but an ellipse (axis ratio
``|directivity|``): the axes' scales differ (a proximeter's or an accelerometer's), or the
bore is not round. ``flag_rolling_off_clearance``, with the same cap and consequences.

And a free rotor's 1X is what the stator-free (baseline) runs measured: the fitted unbalance
response. Where it exceeds the clearance by ``K_SIGMA`` of its uncertainty (and by the
clearance's tolerance), the rotor cannot turn free: a ``no_rub`` window there has misjudged
its contact (``flag_free_orbit_beyond_clearance``): the clearance in ``rig.toml``, or the
scales, which the fit shares with the run (a proximeter scale halved halves both, and still
leaves a rubbing rotor's 1X, held at the bore, below its free response).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from rubexp._validate import as_float
from rubexp.analysis.kinematics import K_SIGMA
from rubexp.analysis.whirl import FREE_LINE_COLUMNS, at_mains

if TYPE_CHECKING:
    from rubexp.analysis.eccentricity import JeffcottFit
    from rubexp.analysis.eccentricity_aniso import BaselineFit

#: A free mode of a rotor on anisotropic supports is a line orbit along a principal axis (its
#: directivity 0), at that axis' own natural frequency (``f_n (K_y / K_x)^(+-1/4)`` about the
#: geometric mean a rig file states), off the band about ``f_n`` that an isotropic rotor keeps
#: to. The probes' gain mismatch and misalignment (a few % and degrees) make a line look
#: elliptic by up to this directivity; a line within it is no whirl (a rub whirls at +-1).
LINE_ORBIT_DIRECTIVITY = 0.1

__all__ = ["LINE_ORBIT_DIRECTIVITY", "free_band_hz", "unexplained_whirl", "driven_stator",
           "rolling_off_clearance", "free_orbit_beyond_clearance"]


def free_band_hz(natural_frequency_hz: float, natural_frequency_std_hz: float,
                 loss_factor: float, line_sigma_hz: float, duration_s: float) -> float:
    """Half-width (Hz) of the band about ``f_n`` where a free whirl's line may lie."""
    return (K_SIGMA * math.hypot(line_sigma_hz, natural_frequency_std_hz)
            + 0.5 * loss_factor * natural_frequency_hz + 1.0 / duration_s)


def unexplained_whirl(row: Mapping[str, Any], natural_frequency_hz: float,
                      natural_frequency_std_hz: float, loss_factor: float, *,
                      fitted: bool = True, hum_below_mm: float = 0.0) -> str | None:
    """Why a window judged out of contact whirls as no free rotor does, or None.

    ``row`` holds the window's ``regime``, ``t_start_s``, ``t_end_s``, ``speed_hz`` and the
    columns of :func:`rubexp.analysis.whirl.free_line`; only ``no_rub`` windows are judged.
    ``fitted``: the natural frequency is the baseline fit's (else rig.toml's, which the
    reason then names among what to check). A line at the mains frequency smaller than
    ``hum_below_mm`` is the cables' hum (:func:`rubexp.analysis.whirl.at_mains`), no whirl.

    Examples
    --------
    >>> row = {"regime": "no_rub", "t_start_s": 0.0, "t_end_s": 2.0, "speed_hz": 10.0,
    ...        "rotor_free_line_hz": -30.9, "rotor_free_line_sigma_hz": 0.001,
    ...        "rotor_free_line_mm": 0.5, "rotor_free_line_mirror_mm": 0.01,
    ...        "rotor_free_line_sigma_mm": 0.001, "rotor_free_line_order": 0.0}
    >>> unexplained_whirl(row, 11.7, 0.01, 0.02).split(",")[0]
    'a backward whirl of 0.5 mm at -30.9 Hz (2.64 f_n)'
    >>> unexplained_whirl({**row, "rotor_free_line_hz": -11.75}, 11.7, 0.01, 0.02) is None
    True
    """
    if row.get("regime") != "no_rub" or not (natural_frequency_hz > 0):
        return None
    f, sf, own, mirror, sigma, order = (as_float(row.get(c)) for c in FREE_LINE_COLUMNS)
    duration = as_float(row.get("t_end_s")) - as_float(row.get("t_start_s"))
    if not all(math.isfinite(v) for v in (f, sf, own, mirror, sigma, order, duration)) \
            or sigma <= 0 or duration <= 0 or order != 0:
        return None  # no line, or one the shaft carries (a multiple of the speed)
    if own - mirror < max(K_SIGMA * sigma, LINE_ORBIT_DIRECTIVITY * (own + mirror)):
        return None  # not a whirl beyond its noise (a line orbit, or noise)
    if own < hum_below_mm and at_mains(f, 1.0 / duration):
        return None  # the cables' mains hum, no motion
    band = free_band_hz(natural_frequency_hz, natural_frequency_std_hz, loss_factor, sf,
                        duration)
    if abs(abs(f) - natural_frequency_hz) <= band:
        return None  # free whirl at the natural frequency (after a contact, a tap)
    sense = "forward" if f > 0 else "backward"
    check = ("[clearance] radial_mm and the sensors' scales" if fitted else
             "[clearance] radial_mm, the sensors' scales and [rotor] natural_frequency_hz, "
             "which no baseline fit measured")
    return (f"a {sense} whirl of {own:.3g} mm at {f:.4g} Hz ({abs(f) / natural_frequency_hz:.3g} "
            f"f_n), not at the rotor's natural frequency {natural_frequency_hz:.4g} Hz "
            f"+- {band:.2g} Hz nor a multiple of the speed: no free rotor whirls so, the contact "
            f"is misjudged (check {check})")


def driven_stator(row: Mapping[str, Any], stator_natural_frequency_hz: float,
                  stator_loss_factor: float) -> str | None:
    """Why the stator of a window judged out of contact moves as only a push moves it, or
    None (see the module notes).

    ``row`` holds the window's ``regime``, ``t_start_s``, ``t_end_s``, ``speed_hz``, the
    columns of :func:`rubexp.analysis.whirl.stator_sense_mm` and ``stator_noise_floor_mm``;
    only ``no_rub`` windows with all of them are judged.

    Examples
    --------
    >>> row = {"regime": "no_rub", "t_start_s": 0.0, "t_end_s": 2.0, "speed_hz": 6.0,
    ...        "stator_sense_hz": -18.04, "stator_same_sense_mm": 1.26,
    ...        "stator_other_sense_mm": 0.01, "stator_sense_sigma_mm": 0.001,
    ...        "stator_noise_floor_mm": 0.0093}
    >>> driven_stator(row, 25.0, 0.05).split(",")[0]
    'the stator moves 1.26 mm at -18.04 Hz with its rotor (135 x its noise floor)'
    >>> driven_stator({**row, "stator_sense_hz": 6.1}, 25.0, 0.05) is None  # the 1X
    True
    >>> driven_stator({**row, "stator_sense_hz": -24.0}, 25.0, 0.05) is None  # ringing
    True
    """
    if row.get("regime") != "no_rub" or not (stator_natural_frequency_hz > 0):
        return None
    f, same, other, sigma, floor, speed = (as_float(row.get(c)) for c in (
        "stator_sense_hz", "stator_same_sense_mm", "stator_other_sense_mm",
        "stator_sense_sigma_mm", "stator_noise_floor_mm", "speed_hz"))
    duration = as_float(row.get("t_end_s")) - as_float(row.get("t_start_s"))
    if not all(math.isfinite(v) for v in (f, same, other, sigma, floor, speed, duration)) \
            or duration <= 0 or floor <= 0:
        return None
    bin_hz = 1.0 / duration
    if abs(abs(f) - abs(speed)) <= bin_hz:
        return None  # the 1X (either sense): the unbalance, through the base
    band = 0.5 * stator_loss_factor * stator_natural_frequency_hz + bin_hz
    if abs(abs(f) - stator_natural_frequency_hz) <= band:
        return None  # the stator's own free vibration (ringing after a contact)
    if same <= floor or same - other < K_SIGMA * sigma:
        return None  # within the noise, or not turning with the rotor
    return (f"the stator moves {same:.3g} mm at {f:.4g} Hz with its rotor "
            f"({same / floor:.3g} x its noise floor), away from the 1X and from its natural "
            f"frequency {stator_natural_frequency_hz:.4g} Hz +- {band:.2g} Hz: out of contact "
            "nothing pushes a stator so, the contact is misjudged (check [clearance] radial_mm "
            "and the sensors' scales)")


def rolling_off_clearance(row: Mapping[str, Any], rolling_ratio: float,
                          ratio_tolerance: float) -> str | None:
    """Why a ``partial_rub`` window rolls as only a continuous contact does, or None (see the
    module notes).

    ``row`` holds the window's ``regime``, ``speed_hz``, ``whirl_hz``, ``whirl_sigma_hz`` and
    ``directivity``; ``rolling_ratio`` is the rig's ``a / C`` and ``ratio_tolerance`` its
    relative standard uncertainty.

    Examples
    --------
    >>> row = {"regime": "partial_rub", "speed_hz": 9.0, "whirl_hz": -27.812,
    ...        "whirl_sigma_hz": 4e-5, "directivity": -0.69}
    >>> rolling_off_clearance(row, 3.0918, 0.0206).split(":")[0]
    'the whirl -27.81 Hz is the rolling whirl -(a/C) Omega = -27.83 Hz (-0.05 % off)'
    >>> rolling_off_clearance({**row, "whirl_hz": -17.8}, 3.0918, 0.0206) is None  # slips
    True
    """
    if row.get("regime") != "partial_rub" or not (rolling_ratio > 0):
        return None
    speed, whirl, sigma, d = (as_float(row.get(c)) for c in (
        "speed_hz", "whirl_hz", "whirl_sigma_hz", "directivity"))
    if not all(math.isfinite(v) for v in (speed, whirl, sigma)) or speed <= 0 or whirl >= 0:
        return None
    rolling = -rolling_ratio * speed
    off = whirl / rolling - 1.0
    if abs(off) > K_SIGMA * math.hypot(ratio_tolerance, sigma / abs(rolling)):
        return None  # a bouncing or slipping whirl
    shape = (f"an ellipse of axis ratio {abs(d):.2g}" if math.isfinite(d) and abs(d) < 0.99
             else "no circle of radius C")
    return (f"the whirl {whirl:.4g} Hz is the rolling whirl -(a/C) Omega = {rolling:.4g} Hz "
            f"({100 * off:+.2f} % off): it rolls, which takes a continuous contact, yet its "
            f"relative orbit is {shape}: check the scales of prox_x against prox_y and of "
            "acc_x against acc_y (or the bore is not round)")


def free_orbit_beyond_clearance(row: Mapping[str, Any], fit: JeffcottFit | BaselineFit | None,
                                clearance_m: float, clearance_tolerance: float) -> str | None:
    """Why a ``no_rub`` window cannot be out of contact at its speed, or None (see the module
    notes).

    ``fit`` is the run's baseline fit (None without one: nothing is judged; on anisotropic
    supports the free orbit is an ellipse, judged by its larger axis); ``row`` holds
    ``regime`` and ``speed_hz``.
    """
    speed = as_float(row.get("speed_hz"))
    if row.get("regime") != "no_rub" or fit is None or not (speed > 0):
        return None
    pred, std = fit.free_radius(speed)  # the 1X ellipse's semi-major axis
    limit = clearance_m * (1.0 + clearance_tolerance)
    if not (math.isfinite(pred) and math.isfinite(std)) or pred - K_SIGMA * std <= limit:
        return None
    return (f"at {speed:.4g} Hz the free rotor's 1X (the baseline fit's) is "
            f"{pred * 1e3:.3g} +- {std * 1e3:.2g} mm, beyond the clearance {clearance_m * 1e3:.3g} "
            "mm: it cannot turn free there, the contact is misjudged (check [clearance] "
            "radial_mm and the sensors' scales)")

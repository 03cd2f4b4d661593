"""The run's checks of each window's regime against what its motion allows
(:mod:`rubexp.analysis.free_whirl`), applied to the rows of a run (in place).

Each check judges one window at a time from its row and the rig (a reason, or None); a window
it judges gets the check's flag, the reason added to ``reasons`` and its confidence capped
(:data:`rubexp.pipeline.caps.FLAG_CAPS`), and is kept out of the run's fits
(:data:`~rubexp.pipeline.caps.KEPT_OUT_OF_FITS`); the run gets one warning per check that
judged any window, and ``run.json`` a count under the check's key. A check whose columns the
outputs asked for do not give is not run (and sets no flag).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, MutableMapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from rubexp.pipeline.caps import FLAG_CAPS, flag_window
from rubexp.pipeline.settings import ProcessSettings
from rubexp.rig import Rig

if TYPE_CHECKING:
    from rubexp.analysis.eccentricity import JeffcottFit

__all__ = ["WindowCheck", "window_checks", "apply_window_checks"]


@dataclass(frozen=True)
class WindowCheck:
    """One check: its flag, the ``run.json`` key of its counts and the name of the count of
    the windows it judged, the regime it judges, the columns it reads, what the run's warning
    says of the windows it judged, the judge, and what ``run.json`` adds."""

    flag: str
    key: str
    count: str
    regime: str
    columns: tuple[str, ...]
    finding: str
    judge: Callable[[Mapping[str, Any]], str | None]
    summary: Mapping[str, Any]


def window_checks(rig: Rig, settings: ProcessSettings, run_level: Mapping[str, Any],
                  fit: JeffcottFit | None = None) -> tuple[WindowCheck, ...]:
    """The checks of a run (the natural frequency the baseline fit's when it measured one,
    else the rig's; ``fit``: the baseline fit, for the free rotor's 1X)."""
    from rubexp.analysis import free_whirl as fw

    ecc = run_level.get("eccentricity") or {}
    fn, fn_std, eta = rig.rotor_natural_frequency_hz, 0.0, rig.rotor_loss_factor
    fitted = ecc.get("source") == "baseline_fit" and isinstance(
        ecc.get("natural_frequency_hz"), (int, float))
    if fitted:  # the baseline fit's measured values, with the fit's uncertainty
        fn = ecc["natural_frequency_hz"]
        fn_std = ecc.get("natural_frequency_std_hz") or 0.0
        eta = ecc.get("loss_factor") or eta
    # anisotropic supports: a free whirl at either axis' natural frequency (same damping
    # coefficient, so the same half-power half-width eta f_n / 2 about each)
    freqs = ([ecc["natural_frequency_low_hz"], ecc["natural_frequency_high_hz"]]
             if fitted and ecc.get("anisotropic") else [fn])

    def unexplained(r: Mapping[str, Any]) -> str | None:
        why = None
        for f in freqs:
            why = fw.unexplained_whirl(r, f, fn_std, eta if f == fn else eta * fn / f,
                                       fitted=fitted)
            if why is None:
                return None
        return why

    fs, eta_s = rig.stator_natural_frequency_hz, rig.stator_loss_factor
    ratio = rig.contact_radius_m / rig.clearance_m
    ratio_tol = math.hypot(settings.contact_radius_tolerance, settings.clearance_tolerance)
    return (
        WindowCheck(
            "flag_unexplained_whirl", "free_whirl_check", "n_unexplained", "no_rub",
            ("rotor_free_line_hz",),
            "judged out of contact whirl as no free rotor does",
            unexplained,
            {"natural_frequency_hz": fn,
             "natural_frequency_source": "baseline_fit" if fitted else "rig",
             **({"natural_frequencies_hz": freqs} if len(freqs) > 1 else {})}),
        WindowCheck(
            "flag_stator_driven", "driven_stator_check", "n_driven", "no_rub",
            ("stator_noise_floor_mm", "stator_sense_hz"),
            "judged out of contact have a stator that moves with its rotor",
            lambda r: fw.driven_stator(r, fs, eta_s), {"stator_natural_frequency_hz": fs}),
        WindowCheck(
            "flag_rolling_off_clearance", "rolling_check", "n_rolling", "partial_rub",
            ("whirl_hz", "regime"), "judged in partial contact roll on the bore",
            lambda r: fw.rolling_off_clearance(r, ratio, ratio_tol),
            {"rolling_ratio": ratio, "rolling_ratio_tolerance": ratio_tol}),
        WindowCheck(
            "flag_free_orbit_beyond_clearance", "free_orbit_check", "n_beyond", "no_rub",
            ("speed_hz", "regime"),  # (flags nothing without a baseline fit)
            "judged out of contact turn where a free rotor's 1X exceeds the clearance",
            lambda r: fw.free_orbit_beyond_clearance(r, fit, rig.clearance_m,
                                                     settings.clearance_tolerance),
            {"clearance_mm": rig.clearance_m * 1e3}),
    )


def apply_window_checks(rows: Sequence[MutableMapping[str, Any]],
                        checks: Sequence[WindowCheck], run_level: dict[str, Any]
                        ) -> list[str]:
    """Run ``checks`` on ``rows`` (in place; counts into ``run_level``); the run's warnings."""
    warnings: list[str] = []
    for check in checks:
        if not any(all(c in r for c in check.columns) for r in rows):
            continue
        bad: list[tuple[Mapping[str, Any], str]] = []
        for r in rows:
            why = check.judge(r)
            r[check.flag] = False
            if why is not None:
                flag_window(r, check.flag, why)
                bad.append((r, why))
        run_level[check.key] = {
            f"n_{check.regime}": sum(1 for r in rows if r.get("regime") == check.regime),
            check.count: len(bad), **check.summary}
        if bad:
            first, why = bad[0]
            warnings.append(
                f"{len(bad)} window(s) {check.finding} (first {first['record']}: {why}); "
                f"confidence capped at {FLAG_CAPS[check.flag][0]:g}, kept out of the "
                "transitions")
    return warnings

"""The run's pass over its windows: the contact judged again with the run's accelerometer floor.

An accelerometer's noise is a property of the sensor and its gain: the same in every record
of a run. A record's own estimate of it (the white floor of its acceleration above the
motion) is raised by impacts, which is exactly when it matters: an inflated noise lowers the
contact threshold until a partial rub's separations pass for noise. The run's floor is the
25th percentile of its windows' floors (a sweep spends most of its records in steady states:
at least a quarter of them are free of impacts); each window's noise uses the smaller of its
own floor and the run's. Then the contact is judged again from the window's stored radius
statistics and the regime decided again; everything else of the window is as computed.
Windows without a measured stator, or from runs of fewer than 4 stator windows, keep their
own judgement.

Then the run checks its rolling tests against its own contact radius
(:func:`rolling_reference`). The rolling test ``|w| r = a Omega`` carries the stated
tolerance of ``a`` (``contact_radius_tolerance``, 0.5 %), which dominates a window's slip
uncertainty (its measured part is a few 0.01 %); but an error of ``a`` is the same in every
window of the run, not a random one. Where the run has rolling windows (at least
:data:`MIN_ROLLING`), their median slip is that error as this run shows it (its uncertainty
the median's, from the windows' measured uncertainties and their scatter). Each full backward
window's slip is taken against it too (``slip_vs_run``), with the measured uncertainty and the
reference's in place of the tolerance; the regime stays the tolerance's decision, and its
confidence is lowered when the two disagree (a 0.9 % slip, 1.8 tolerances from rolling but
15 measured uncertainties, was called rolling at 0.88). A reference beyond ``K_SIGMA``
tolerances is not used, with a warning: that is a wrong ``a`` in ``rig.toml`` (or a run that
slips throughout), not an error within the stated one; every full backward window's rolling
test then rests on a contact radius the run contradicts (``flag_contact_radius_off``, its
confidence capped, kept out of the fits).

A wrong enough ``a`` leaves no window rolling to measure it with: each rolling window slips
by the same ``1 - a_true / a``. A slipping whirl follows the rotor's dynamics (it stays near
a natural frequency of the coupled system), not the speed, so its slip changes with the
speed many times its measured uncertainty from one speed to the next; only rolling keeps the
whirl a fixed multiple of the speed. So without :data:`MIN_ROLLING` rolling windows, the
largest group of full backward windows whose slips agree within ``K_SIGMA`` of their measured
uncertainties, at :data:`MIN_ROLLING` or more distinct speeds, is the run's rolling (source
``common_slip``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, MutableMapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rubexp.analysis.classify import classify_regime
from rubexp.analysis.contact import judge_contact
from rubexp.analysis.features import RubFeatures
from rubexp.analysis.kinematics import K_SIGMA
from rubexp.pipeline.products.regime import WindowContact
from rubexp.pipeline.settings import ProcessSettings
from rubexp.pipeline.verdict import Entry, Ledger, kinematic_decision
from rubexp.rig import Rig

__all__ = ["MIN_WINDOWS", "MIN_ROLLING", "RollingReference", "run_accelerometer_floor",
           "reassess_regimes", "rolling_reference", "calibrate_rolling"]

#: Fewest stator windows for a run-level accelerometer floor.
MIN_WINDOWS = 4
#: Fewest rolling windows for the run to measure its contact radius's error.
MIN_ROLLING = 3
#: Standard error of a median of n normal values: this times sigma / sqrt(n).
_MEDIAN_EFFICIENCY = math.sqrt(math.pi / 2)
_FLOOR_PERCENTILE = 25.0


def run_accelerometer_floor(contacts: Mapping[str, Mapping[str, np.ndarray]]) -> float | None:
    """The run's accelerometer white floor (m/s^2 per sample), or None with too few windows."""
    parts = [WindowContact.noise_parts(a) for a in contacts.values() if "contact_noise" in a]
    floors = [p.acc_floor for p in parts if p.stator_noise and p.acc_floor > 0]
    if len(floors) < MIN_WINDOWS:
        return None
    return float(np.percentile(floors, _FLOOR_PERCENTILE))


def reassess_regimes(rows: Sequence[MutableMapping[str, Any]],
                     contacts: Mapping[str, Mapping[str, np.ndarray]], rig: Rig,
                     settings: ProcessSettings, ledger: Ledger | None = None) -> float | None:
    """Judge every window's contact and regime again with the run's accelerometer floor.

    ``rows`` are updated in place (the contact features, and the verdict: ``regime``,
    ``confidence``, ``reasons``, ``flag_low_confidence``, through ``ledger``'s logs);
    ``contacts`` maps ``<record>/window_<k>`` to the arrays of :meth:`WindowContact.arrays`.
    Returns the run's floor (None when not used).
    """
    ledger = Ledger() if ledger is None else ledger
    floor = run_accelerometer_floor(contacts)
    if floor is None:
        return None
    C = rig.clearance_m
    for row in rows:
        key = f"{row['record']}/window_{row['window']}"
        if "regime" not in row or key not in contacts or "contact_noise" not in contacts[key]:
            continue
        stats, _ = WindowContact.from_arrays(contacts[key])
        p = WindowContact.noise_parts(contacts[key])
        sig = p.white_m if not p.stator_noise else math.hypot(
            p.white_m, min(p.lowband_m, p.path_factor * min(p.acc_floor, floor)))
        c = judge_contact(stats, C, sig, clearance_tolerance=settings.clearance_tolerance,
                          scale_sigma_m=WindowContact.scale_sigma(contacts[key]))
        f = dataclasses.replace(
            RubFeatures.from_row(row), contact_fraction=c.fraction,
            contact_threshold_ratio=c.threshold_m / C,
            contact_low_ratio=c.low_m / C, contact_high_ratio=c.high_m / C,
            noise_ratio=c.sigma_rho_m / C, contact_state=c.state, contact_confidence=c.confidence,
            contact_consistency=c.consistency)
        ledger.decide(row, kinematic_decision(f, row))
        row.update(f.columns())
    return floor


@dataclass(frozen=True)
class RollingReference:
    """The slip of a run's rolling windows against the rig's contact radius.

    Attributes
    ----------
    slip : float
        Their median slip: the relative error of ``a`` (and of whatever else is common to
        the run's rolling test) as this run shows it.
    sigma : float
        Its standard uncertainty.
    n_windows : int
        The rolling windows it rests on.
    used : bool
        False when it lies beyond ``K_SIGMA`` stated tolerances (then not applied).
    source : str
        ``"rolling"`` (the windows judged rolling) or ``"common_slip"`` (windows of one
        slip at several speeds: see the module notes).
    speeds_hz : tuple of float
        The lowest and highest speed of those windows.
    scatter : float
        How far one rolling window's slip strays from theirs (the robust standard deviation
        of their slips): what a window's own comparison with the reference must allow for,
        beside ``sigma`` (the reference's own, the median's).
    """

    slip: float
    sigma: float
    n_windows: int
    used: bool
    source: str = "rolling"
    speeds_hz: tuple[float, float] = (math.nan, math.nan)
    scatter: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _measured_sigma(slip: float, sigma: float, tolerance: float) -> float:
    """A window's slip uncertainty without the contact radius's stated tolerance."""
    part = (1.0 - slip) * tolerance
    return math.sqrt(max(sigma * sigma - part * part, 0.0))


def _slip(row: Mapping[str, Any]) -> tuple[float, float]:
    s, sig = row.get("feature_slip"), row.get("feature_slip_sigma")
    try:
        return float(s), float(sig)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan, math.nan


def _full_backward(rows: Sequence[Mapping[str, Any]], tolerance: float, regimes: tuple[str, ...]
                   ) -> list[tuple[float, float, float]]:
    """``(slip, measured sigma, speed)`` of the full backward windows of ``regimes``."""
    out = []
    for row in rows:
        if row.get("regime") not in regimes or row.get("feature_contact_state") != "full":
            continue
        x, sig = _slip(row)
        speed = float(row.get("speed_hz", math.nan))
        if math.isfinite(x) and math.isfinite(sig) and sig > 0:
            out.append((x, _measured_sigma(x, sig, tolerance), speed))
    return out


def _distinct(speeds: Sequence[float]) -> int:
    """How many speeds differ from their neighbours by more than 1 % (the set points)."""
    v = sorted(x for x in speeds if math.isfinite(x) and x > 0)
    return sum(1 for i, x in enumerate(v) if i == 0 or x > 1.01 * v[i - 1])


def _common_slip(windows: Sequence[tuple[float, float, float]]
                 ) -> list[tuple[float, float, float]]:
    """The largest group of windows whose slips agree with one of them within ``K_SIGMA``
    of both measured uncertainties, if it spans :data:`MIN_ROLLING` distinct speeds."""
    best: list[tuple[float, float, float]] = []
    for xj, mj, _ in windows:
        group = [w for w in windows if abs(w[0] - xj) <= K_SIGMA * math.hypot(w[1], mj)]
        if len(group) > len(best):
            best = group
    return best if _distinct([w[2] for w in best]) >= MIN_ROLLING else []


def rolling_reference(rows: Sequence[Mapping[str, Any]], tolerance: float
                      ) -> RollingReference | None:
    """The run's rolling reference from its ``backward_rolling`` windows, else from the full
    backward windows of one slip at several speeds (None with fewer than
    :data:`MIN_ROLLING` of either)."""
    source = "rolling"
    windows = _full_backward(rows, tolerance, ("backward_rolling",))
    if len(windows) < MIN_ROLLING:
        source = "common_slip"
        windows = _common_slip(_full_backward(rows, tolerance,
                                              ("backward_rolling", "backward_slipping")))
        if len(windows) < MIN_ROLLING:
            return None
    a = np.asarray([w[0] for w in windows])
    ref = float(np.median(a))
    scatter = 1.4826 * float(np.median(np.abs(a - ref)))
    sigma = _MEDIAN_EFFICIENCY * max(float(np.median([w[1] for w in windows])),
                                     scatter) / math.sqrt(a.size)
    speeds = [w[2] for w in windows]
    return RollingReference(ref, sigma, int(a.size), abs(ref) <= K_SIGMA * tolerance, source,
                            (min(speeds), max(speeds)), scatter)


def calibrate_rolling(rows: Sequence[MutableMapping[str, Any]], settings: ProcessSettings,
                      source: str, ledger: Ledger | None = None
                      ) -> tuple[RollingReference | None, list[tuple[str, str]]]:
    """Check every full backward window's rolling test against the run's rolling reference
    (``rows`` updated in place: ``confidence``, ``reasons``, ``slip_vs_run`` and
    ``slip_vs_run_sigma``). Returns the reference and the warnings (``(source, message)``).

    The regime stays the one the stated tolerance gives (the decision the user's rig file
    allows); the reference only says how far to trust it: a window whose slip against the
    run's own rolling windows decides otherwise keeps the complement of that decision's
    confidence, one that agrees the smaller of the two.
    """
    ledger = Ledger() if ledger is None else ledger
    tol = settings.contact_radius_tolerance
    ref = rolling_reference(rows, tol)
    off = ref is not None and not ref.used
    full_ids = {id(r) for r in rows if r.get("regime") in ("backward_rolling",
                                                            "backward_slipping")
                and r.get("feature_contact_state") == "full"}
    for row in rows:
        if "regime" in row and not (off and id(row) in full_ids):
            ledger.flag(row, "contact_radius", False)
    if ref is None:
        return None, []
    full = [r for r in rows if r.get("regime") in ("backward_rolling", "backward_slipping")
            and r.get("feature_contact_state") == "full"]
    if not ref.used:
        who = (f"the run's {ref.n_windows} rolling windows slip" if ref.source == "rolling"
               else f"{ref.n_windows} windows from {ref.speeds_hz[0]:.4g} to "
                    f"{ref.speeds_hz[1]:.4g} Hz slip alike (only rolling keeps the whirl a "
                    "fixed multiple of the speed; a slipping one follows the dynamics), by")
        why = (f"{who} {100 * ref.slip:+.2f} % +- {100 * ref.sigma:.2f} % against the "
               f"contact radius of rig.toml, beyond {K_SIGMA:g} x its tolerance "
               f"({100 * tol:g} %): the run rolls on a = {1 - ref.slip:.4g} x rig.toml's")
        for row in full:
            ledger.flag(row, "contact_radius", True, why, ref.slip, K_SIGMA * tol)
        return ref, [(source, f"{why}: check [rotor] contact_radius_mm (and [clearance] "
                      f"radial_mm); slips judged against the rig's value, the {len(full)} "
                      "full backward windows' confidence capped")]
    for row in full:
        x, sig = _slip(row)
        if not (math.isfinite(x) and math.isfinite(sig) and sig > 0):
            continue
        scale = (1.0 - x) / (1.0 - ref.slip)
        slip = 1.0 - scale
        # one window against the reference: its own uncertainty, the reference's, and how
        # far the run's rolling windows stray from it one by one (a prediction, not the mean)
        sigma = math.hypot(_measured_sigma(x, sig, tol), ref.sigma, ref.scatter) * scale
        d = classify_regime(dataclasses.replace(RubFeatures.from_row(row), slip=slip,
                                                slip_sigma=sigma,
                                                rolling_ratio=scale))
        agree = d.regime == row["regime"]
        # the slip test's own confidence (the contact's is in the window's log already)
        slip_conf = next((t.confidence for t in d.tests if t.name == "slip_z"), d.confidence)
        bound = slip_conf if agree else 1.0 - slip_conf
        why = (f"against the run's {ref.n_windows} rolling windows (theirs "
               f"{100 * ref.slip:+.2f} % +- {100 * ref.sigma:.2f} %) the slip is "
               f"{100 * slip:+.2f} % +- {100 * sigma:.2f} %: "
               + ("the same decision" if agree else f"{d.regime.replace('backward_', '')}"))
        row.update({"slip_vs_run": slip, "slip_vs_run_sigma": sigma})
        ledger.add(row, Entry("slip_vs_run", "cap", slip / sigma if sigma > 0 else math.nan,
                              K_SIGMA, bound, reason=why))
    return ref, []

"""The slipping branch the runout and forces figures share: the friction coefficient it is drawn
with (the rig's, else the run's measured one, said in the legend), its labels and styles, and
the theory at each slipping window's measured whirl (:mod:`rubexp.theory.runout`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from rubexp.rig import Rig

__all__ = ["slipping_at_measured_whirl", "friction_for_theory", "slipping_friction_label",
           "slipping_runout_text",
           "PAPER_SLIPPING_LABEL", "PAPER_SLIPPING_STYLE", "MEASURED_WHIRL_MARK"]

_MM = 1e3


def slipping_at_measured_whirl(results: pd.DataFrame, rig: Rig,
                               eccentricity_m: float | None = None) -> dict[str, np.ndarray]:
    """Eq. 7 at each backward-slipping window's measured whirl, plus the 1X in contact.

    Returns
    -------
    dict
        ``rotor_at_measured_whirl``, ``stator_at_measured_whirl`` ((speed Hz, 0-peak mm) per
        window, the 1X of :func:`rubexp.theory.contact_1x_m` added when an eccentricity is
        known), ``whirl_at_measured_whirl`` (the rotor's whirl radius alone, mm) and
        ``normal_at_measured_whirl``, ``ratio_at_measured_whirl`` (N and the ``T / N`` that
        whirl needs); only where that whirl admits full rub (``N > 0``); empty arrays
        without such windows.
    """
    from rubexp import theory

    cols = {c: pd.to_numeric(results[c], errors="coerce").to_numpy(dtype=float)
            for c in ("speed_hz", "whirl_hz") if c in results.columns}
    if len(cols) < 2 or "regime" not in results.columns:
        sel = np.zeros(len(results), dtype=bool)
    else:
        sel = ((results["regime"].astype(str) == "backward_slipping").to_numpy()
               & np.isfinite(cols["speed_hz"]) & (cols["whirl_hz"] < 0))
    sp = cols["speed_hz"][sel] if sel.any() else np.empty(0)
    w = cols["whirl_hz"][sel] if sel.any() else np.empty(0)
    e = eccentricity_m if eccentricity_m is not None else rig.eccentricity_m
    r = theory.runouts_at_whirl(rig, w, sp, eccentricity_m=e)
    ok = r.admissible  # N > 0: else no full rub at that whirl, nothing to compare with
    sp = sp[ok]

    def at(y: np.ndarray) -> np.ndarray:
        return np.column_stack([sp, np.asarray(y)[ok]])

    return {"rotor_at_measured_whirl": at(r.rotor_runout_m * _MM),
            "stator_at_measured_whirl": at(r.stator_runout_m * _MM),
            "whirl_at_measured_whirl": at(r.rotor_whirl_m * _MM),
            "normal_at_measured_whirl": at(r.normal_force_n),
            "ratio_at_measured_whirl": at(np.abs(r.friction_ratio))}


def friction_for_theory(rig: Rig, friction_coefficient: float | None,
                        source: str = "run's estimate") -> tuple[float | None, str]:
    """The coefficient of the friction-limited slipping whirl and where it came from: the
    rig's (``rig.toml``), else ``friction_coefficient`` (the run's measured one)."""
    if rig.friction_coefficient is not None:
        return rig.friction_coefficient, "rig.toml"
    return friction_coefficient, source


def slipping_friction_label(rig: Rig, mu: float | None, source: str, what: str = "",
                            eq: str = "Eq. 7") -> str:
    """Legend label of the friction-limited slipping branch: its whirl, coefficient, source."""
    from rubexp import theory

    if mu is None:
        return f"theory: {what}slipping at the friction-limited whirl (no coefficient)"
    w = theory.slipping_whirl_friction_hz(rig, mu)
    at = "" if w is None else f" {w:.2f} Hz"
    return (f"theory: {what}slipping at the friction-limited whirl{at} "
            f"(T/N = $\\mu$ = {mu:.3g}, {source}; {eq})")


#: Legend label of the paper's slipping branch.
PAPER_SLIPPING_LABEL = "paper: slipping locked at $-\\omega_{rs}^+$ (Eq. 7)"
#: Style of the paper's slipping branch (grey, fine dots: beside the friction-limited one).
PAPER_SLIPPING_STYLE: dict[str, Any] = {"color": "0.45", "linestyle": (0, (1, 1.5)),
                                        "linewidth": 1.2}
#: Style of the marks of the theory at each slipping window's measured whirl.
MEASURED_WHIRL_MARK: dict[str, Any] = {"linestyle": "none", "marker": "x", "markersize": 6.5,
                                       "markeredgewidth": 1.3, "color": "#D55E00",
                                       "zorder": 3.6}


def slipping_runout_text(results: pd.DataFrame, rig: Rig, friction_coefficient: float | None,
                         source: str, eccentricity_m: float | None = None) -> str | None:
    """The summary's comparison of the measured slipping runouts with the theory.

    Each backward-slipping window's rotor and stator runouts against the friction-limited
    branch (Eq. 7 plus the 1X in contact at the window's speed) and against the same
    equations at the window's own measured whirl; where the branch misses by more than 10 %
    the text says whether the windows slip slower than the friction-limited whirl (a mean
    ``T / N`` below the coefficient: the contact sticks part of the time), which is what moves
    their runouts along the steep Eq. 7 near ``w_rs+``. None without slipping windows or a
    coefficient.
    """
    from rubexp import theory

    need = {"speed_hz", "whirl_hz", "regime", "rotor_runout_mm", "stator_runout_mm"}
    if friction_coefficient is None or not need <= set(results.columns):
        return None
    w_f = theory.slipping_whirl_friction_hz(rig, friction_coefficient)
    num = {c: pd.to_numeric(results[c], errors="coerce").to_numpy(dtype=float)
           for c in need - {"regime"}}
    sel = ((results["regime"].astype(str) == "backward_slipping").to_numpy()
           & np.isfinite(num["speed_hz"]) & (num["whirl_hz"] < 0)
           & np.isfinite(num["rotor_runout_mm"]) & np.isfinite(num["stator_runout_mm"]))
    if w_f is None or not sel.any():
        return None
    # the branch is the band of whirls about w_f in which full rub is admissible (N > 0); a
    # slip whirling outside it (e.g. near the rolling whirl, above w_s) is another branch
    lo, hi = _admissible_band_hz(rig, w_f)
    other = sel & ~((np.abs(num["whirl_hz"]) >= lo) & (np.abs(num["whirl_hz"]) <= hi))
    sel &= ~other
    if not sel.any():
        return None
    e = eccentricity_m if eccentricity_m is not None else rig.eccentricity_m
    sp, w = num["speed_hz"][sel], num["whirl_hz"][sel]
    branch = theory.runouts_at_whirl(rig, np.full(sp.shape, w_f), sp, eccentricity_m=e)
    own = theory.runouts_at_whirl(rig, w, sp, eccentricity_m=e)
    parts = []
    worst = 0.0
    for name, col, b, o in (("rotor", "rotor_runout_mm", branch.rotor_runout_m,
                             own.rotor_runout_m),
                            ("stator", "stator_runout_mm", branch.stator_runout_m,
                             own.stator_runout_m)):
        m = num[col][sel]
        d_b = m / (b * _MM) - 1.0
        d_o = (m / (o * _MM) - 1.0)[own.admissible]
        worst = max(worst, float(np.nanmax(np.abs(d_b))))
        own_txt = (f", at each window's measured whirl {np.nanmin(d_o):+.1%} to "
                   f"{np.nanmax(d_o):+.1%}" if d_o.size else "")
        parts.append(f"{name} {np.nanmin(d_b):+.1%} to {np.nanmax(d_b):+.1%} from the "
                     f"friction-limited branch{own_txt}")
    text = (f"Slipping runouts of {int(sel.sum())} backward-slipping window(s) against Eq. 7 "
            f"plus the 1X in contact (friction-limited whirl {w_f:.2f} Hz at mu = "
            f"{friction_coefficient:.3g}, {source}): " + "; ".join(parts) + ".")
    if other.any():
        wo = num["whirl_hz"][other]
        text += (f" {int(other.sum())} more slip(s) at {wo.min():.2f} to {wo.max():.2f} Hz "
                 f"whirl outside this branch's band ({-hi:.2f} to {-lo:.2f} Hz, where full rub "
                 "is admissible about the friction-limited whirl) and are not compared.")
    if worst <= 0.10:
        return text + " All within 10 % of the friction-limited branch."
    slower = float(np.median(np.abs(w))) < abs(w_f)
    ratio = ""
    if "kinetic_friction_ratio" in results.columns:
        k = pd.to_numeric(results["kinetic_friction_ratio"], errors="coerce").to_numpy(
            dtype=float)[sel]
        k = k[np.isfinite(k)]
        if k.size:
            ratio = f" (measured T/N {k.min():.2f} to {k.max():.2f})"
    cause = (f" Beyond 10 %: the windows slip at {w.min():.2f} to {w.max():.2f} Hz{ratio}, "
             + ("slower than the friction-limited whirl, so their mean T/N is below mu (the "
                "contact sticks part of each cycle, or the unbalance slows the slip), and "
                "near w_rs+ the runouts of Eq. 7 change steeply with the whirl."
                if slower else
                "faster than the friction-limited whirl; near w_rs+ the runouts of Eq. 7 "
                "change steeply with the whirl."))
    return text + cause


def _admissible_band_hz(rig: Rig, whirl_hz: float) -> tuple[float, float]:
    """``(low, high)`` |whirl| of the band about ``whirl_hz`` where full rub has ``N > 0``."""
    from rubexp import theory

    mag = abs(whirl_hz)
    grid = np.linspace(0.0, 4.0 * mag, 4001)[1:]
    ok = np.asarray(theory.runouts_at_whirl(rig, -grid).admissible, dtype=bool)
    k = int(np.argmin(np.abs(grid - mag)))
    if not ok[k]:
        return mag, mag
    below = np.flatnonzero(~ok[:k])
    above = np.flatnonzero(~ok[k:])
    low = grid[below[-1] + 1] if below.size else grid[0]
    high = grid[k + above[0] - 1] if above.size else grid[-1]
    return float(low), float(high)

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

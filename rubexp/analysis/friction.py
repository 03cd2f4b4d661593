"""The run's friction coefficient from its sliding windows (a pure function).

Each sliding window's kinetic friction ratio and its uncertainty come from
:func:`rubexp.analysis.forces.window_force_columns`; :func:`friction_coefficient` combines
them into the run's estimate with a 95 % interval (``run.json["friction_coefficient"]``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rubexp._validate import check_number

__all__ = ["FrictionEstimate", "FRICTION_METHOD", "SLIDING_REGIMES", "friction_coefficient"]


@dataclass(frozen=True)
class FrictionEstimate:
    """The run's kinetic friction coefficient (``run.json["friction_coefficient"]``).

    Attributes
    ----------
    estimate : float or None
        Weighted mean of the sliding windows' kinetic friction ratios (None without any).
    low, high : float or None
        Its 95 % interval.
    std : float or None
        Its standard uncertainty: the windows' own, or their scatter when that is larger,
        and the common ``systematic_std``.
    n_windows : int
        Sliding windows with a kinetic friction ratio.
    systematic_std : float
        The part common to every window (the proximeters' 1X runout, which turns the contact
        normal by up to ``runout / C`` and stays put in a forward synchronous whirl, where
        the contact radius does not show it).
    rig_value : float or None
        ``rig.toml``'s coefficient, for comparison.
    regimes : tuple of str
        The regimes whose windows were used.
    """

    estimate: float | None
    low: float | None
    high: float | None
    n_windows: int
    std: float | None = None
    systematic_std: float = 0.0
    rig_value: float | None = None
    regimes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The ``run.json`` entry."""
        return {"estimate": self.estimate, "low": self.low, "high": self.high,
                "n_windows": self.n_windows, "std": self.std,
                "systematic_std": self.systematic_std, "coverage": 0.95,
                "rig_value": self.rig_value, "regimes": list(self.regimes),
                "method": FRICTION_METHOD}


#: How :func:`friction_coefficient` estimates (written beside the values in run.json).
FRICTION_METHOD = ("weighted mean over the sliding windows (backward slipping, forward whirl) "
                   "of sum(V T) / sum(|V| N) on their sliding samples, weights "
                   "1 / kinetic_friction_ratio_std^2; 95 % interval from the windows' "
                   "uncertainties, or from their scatter when it is larger (Birge ratio), "
                   "and the slow-roll runout over C in common")
#: Regimes whose contact slides, so that their friction is the kinetic coefficient.
SLIDING_REGIMES: tuple[str, ...] = ("backward_slipping", "forward_whirl")


def friction_coefficient(kinetic_ratios: Sequence[float], stds: Sequence[float], *,
                         systematic_std: float = 0.0, rig_value: float | None = None,
                         regimes: Sequence[str] = SLIDING_REGIMES) -> FrictionEstimate:
    """The run's friction coefficient from its sliding windows' kinetic friction ratios.

    The inverse-variance weighted mean of the windows' values, with ``stds`` their
    ``kinetic_friction_ratio_std``: a window whose relative orbit is misplaced (the contact
    radius scatters) or whose slip is barely resolved weighs little. Its standard
    uncertainty is ``1 / sqrt(sum w)``, scaled up by the Birge ratio ``sqrt(chi^2 / (n - 1))``
    when the windows scatter more than their uncertainties say; the 95 % interval is 1.96 of
    it (Student's t with ``n - 1`` degrees of freedom once the scatter sets it), with
    ``systematic_std``, common to the windows and so not averaged down, added in quadrature,
    and cut off at zero. The windows' uncertainties are upper bounds, so the interval is
    conservative when they set it.
    """
    pairs = [(float(v), float(u)) for v, u in zip(kinetic_ratios, stds, strict=True)
             if v is not None and u is not None and math.isfinite(v) and math.isfinite(u)
             and u > 0]
    rv = None if rig_value is None else float(rig_value)
    regs = tuple(regimes)
    sys_std = check_number(systematic_std, "systematic_std", nonnegative=True)
    if not pairs:
        return FrictionEstimate(None, None, None, 0, None, sys_std, rv, regs)
    x = np.array([p[0] for p in pairs])
    w = 1.0 / np.array([p[1] for p in pairs]) ** 2
    n = int(x.size)
    est = float(np.sum(w * x) / np.sum(w))
    se = 1.0 / math.sqrt(float(np.sum(w)))
    k = 1.959963984540054
    if n >= 2:
        birge = math.sqrt(float(np.sum(w * (x - est) ** 2)) / (n - 1))
        if birge > 1:
            se *= birge
            # Student's t quantile (what scipy.stats.t.ppf computes), without importing
            # scipy.stats (a second of the command's start)
            from scipy.special import stdtrit

            k = float(stdtrit(n - 1, 0.975))
    se = math.hypot(se, sys_std)
    # a friction coefficient is not negative: the interval's part below zero holds no
    # possible value (cut off, the interval still covers the true one as often)
    return FrictionEstimate(est, max(0.0, est - k * se), est + k * se, n, se, sys_std, rv, regs)

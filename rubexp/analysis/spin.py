"""The spin check: a rotor's 1X whirls forward, so a run whose 1X whirls backward has its spin
(or its probes) the wrong way round (pure).

The unbalance force turns with the shaft, and so does whatever the probes read off the shaft's
track (mechanical and electrical runout): the synchronous (1X) orbit of a rotor is forward.
An isotropic rotor's is a forward circle; anisotropic supports make it an ellipse, still
forward (``F >= B``) except between the two split criticals, and a line orbit at worst
(``F = B``). Rub does not turn it: the paper's rolling and slipping whirls are lines of their
own beside a forward 1X. So when most of a run's windows show ``B > F`` beyond their noise,
the orbit is mirrored: ``acquisition.spin`` in ``rig.toml`` is the reverse of the rotor's
(or the x and y probes are swapped, or one of them is wired reversed). Every whirl direction,
every regime and the friction forces are then mirrored too.

The test, from each window's own uncertainty: ``z_k = (B_k - F_k) / sigma_k`` with ``sigma_k``
the line noise beside the 1X (:func:`rubexp.analysis.whirl.line_noise_mm`), clipped to
``+-K_SIGMA`` so that no single window (a split critical's large backward ellipse) decides, and
summed as ``Z = sum z_k / sqrt(n)``. Under the least favourable correct spin (a line orbit in
every window, ``F = B``) each ``z_k`` is at most unit normal and the clipped sum has variance
below 1, so ``Z > K_SIGMA`` has a false-alarm rate below ``Phi(-K_SIGMA)`` (0.13 %); a forward
1X drives ``Z`` the other way. A reversed spin gives ``z_k = +K_SIGMA`` for every window whose
1X stands 3 sigma clear of its noise: two such windows already pass the threshold.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from rubexp.analysis.kinematics import K_SIGMA

__all__ = ["SpinCheck", "spin_check", "SPIN_COLUMNS"]

#: The columns the check reads from each window's row.
SPIN_COLUMNS = ("x1_forward_mm", "x1_backward_mm", "x1_sigma_mm")


@dataclass(frozen=True)
class SpinCheck:
    """What a run's 1X lines say of its spin.

    Attributes
    ----------
    n_windows : int
        Windows with a 1X and its noise (the others are left out).
    n_forward, n_backward : int
        Windows whose 1X is forward (``F > B``), backward (``B > F``).
    z : float
        ``sum clip((B - F) / sigma, -K, K) / sqrt(n)``: positive where the 1X whirls backward.
    reversed : bool
        ``z > K_SIGMA``: the 1X whirls backward beyond chance (the spin is the reverse).
    """

    n_windows: int
    n_forward: int
    n_backward: int
    z: float
    reversed: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (``run.json["spin_check"]``)."""
        out = asdict(self)
        out["z"] = round(self.z, 3) if math.isfinite(self.z) else None
        out["threshold"] = K_SIGMA
        out["method"] = ("1X backward minus forward amplitude over its line noise, clipped to "
                         f"+-{K_SIGMA:g}, summed / sqrt(n); reversed beyond {K_SIGMA:g}")
        return out

    def message(self, spin: str) -> str:
        """The one-line failure for ``rig.toml`` (``spin``: its ``acquisition.spin``)."""
        other = "y_to_x" if spin == "x_to_y" else "x_to_y"
        return (f"acquisition.spin = {spin!r}, but the rotor's 1X whirls backward in "
                f"{self.n_backward} of {self.n_windows} windows (forward in {self.n_forward}; "
                f"z = {self.z:.1f} > {K_SIGMA:g}): an unbalance response whirls forward, so the "
                f"spin is {other!r} or the x and y probes are swapped or one is reversed; "
                "whirl directions, regimes and forces are mirrored (confidence 0)")


def spin_check(rows: Iterable[Mapping[str, Any]]) -> SpinCheck | None:
    """The spin check over the rows of a run (see the module); None when no row has a 1X
    with its noise (``--only`` without the whirl, results made before ``x1_sigma_mm``)."""
    cols = [[], [], []]  # type: list[list[float]]
    for r in rows:
        vals = [r.get(c) for c in SPIN_COLUMNS]
        if all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals) \
                and float(vals[2]) > 0:  # type: ignore[arg-type]
            for c, v in zip(cols, vals, strict=True):
                c.append(float(v))  # type: ignore[arg-type]
    if not cols[0]:
        return None
    f, b, s = (np.asarray(c) for c in cols)
    n = f.size
    z = float(np.sum(np.clip((b - f) / s, -K_SIGMA, K_SIGMA)) / math.sqrt(n))
    return SpinCheck(n_windows=n, n_forward=int(np.sum(f > b)), n_backward=int(np.sum(b > f)),
                     z=z, reversed=z > K_SIGMA)

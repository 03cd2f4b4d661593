"""The sense checks: a rotor's 1X whirls forward, and a rubbing rotor drives its stator round
with it, so a run whose 1X whirls backward has its spin (or its probes) the wrong way round,
and one whose stator whirls against the rotor has its accelerometers mirrored (pure).

The unbalance force turns with the shaft, and so does whatever the probes read off the shaft's
track (mechanical and electrical runout): the synchronous (1X) orbit of a rotor is forward.
An isotropic rotor's is a forward circle; anisotropic supports make it an ellipse, still
forward (``F >= B``) except between the two split criticals, and a line orbit at worst
(``F = B``). Rub does not turn it: the paper's rolling and slipping whirls are lines of their
own beside a forward 1X. So when most of a run's windows show ``B > F`` beyond their noise,
the orbit is mirrored: ``acquisition.spin`` in ``rig.toml`` is the reverse of the rotor's
(or the x and y probes are swapped, or one of them is wired reversed). Every whirl direction,
every regime and the friction forces are then mirrored too.

The same holds for the stator against the rotor. The contact force pushes the stator along the
contact normal (and drags it along the slip): where the rotor whirls round the bore at ``f``
(signed), the force turns at ``f`` and so does the stator's response (an isotropic stator's
forced orbit is a circle of the same sense; anisotropic supports make an ellipse, of the
other sense only between their split criticals). At the rotor orbit's strongest line ``f``
the stator's line at ``f`` (``S``) then exceeds its mirror at ``-f`` (``M``) where the rub
drives it, and is even with it where it does not (noise; partial rub's impacts in one
direction, a line force). A stator whose mirror line wins is mirrored against the rotor: its
accelerometers' x and y are swapped, or one is wired reversed, and the relative orbit (the
contact, the regimes, the forces) is wrong. :func:`stator_sense_check` tests ``(M - S)``
exactly as :func:`spin_check` tests ``(B - F)``.

The test, from each window's own uncertainty, over the windows whose two lines together
stand out of the noise (``F + B >= 2 K_SIGMA sigma``; a window of noise alone says nothing of
the sense): ``z_k = (B_k - F_k) / sigma_k`` with ``sigma_k`` the line noise beside the 1X
(:func:`rubexp.analysis.whirl.line_noise_mm`), clipped to ``+-K_SIGMA`` so that no single
window (a split critical's large backward ellipse) decides, and summed as
``Z = sum z_k / sqrt(n)``. Under the least favourable correct sense (a line orbit in every
window, ``F = B``) each ``z_k`` is at most unit normal, and the selection, made on the sum of
the two lines, leaves their difference alone (the two are uncorrelated); the clipped sum has
variance below 1, so ``Z > K_SIGMA`` has a false-alarm rate below ``Phi(-K_SIGMA)`` (0.13 %;
a selection on the larger line instead would keep the windows whose noise made one line
large, and raised it to 2 % in the tests). The right sense drives ``Z`` the other way. A
reversed one gives ``z_k = +K_SIGMA`` for every window whose line stands ``2 K_SIGMA`` clear of
its mirror: two such windows already pass the threshold.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from rubexp._validate import as_float
from rubexp.analysis.kinematics import K_SIGMA

__all__ = ["SpinCheck", "spin_check", "stator_sense_check", "SPIN_COLUMNS",
           "STATOR_SENSE_COLUMNS"]

#: The columns the spin check reads from each window's row: the 1X's own-sense line, its
#: mirror line, and their noise.
SPIN_COLUMNS = ("x1_forward_mm", "x1_backward_mm", "x1_sigma_mm")
#: The same for the stator's sense: its lines at the rotor's strongest line and its mirror.
STATOR_SENSE_COLUMNS = ("stator_same_sense_mm", "stator_other_sense_mm",
                        "stator_sense_sigma_mm")


@dataclass(frozen=True)
class SpinCheck:
    """What a run's lines say of its sense: the rotor's 1X (``subject="rotor"``) or the stator
    against the rotor (``subject="stator"``).

    Attributes
    ----------
    subject : {"rotor", "stator"}
    n_windows : int
        Windows with both lines and their noise, the two together ``2 K_SIGMA`` above it
        (the others are left out).
    n_forward, n_backward : int
        Windows whose own-sense line wins (the rotor's 1X forward, the stator with the
        rotor), whose mirror line wins.
    z : float
        ``sum clip((mirror - own) / sigma, -K, K) / sqrt(n)``: positive where the mirror wins.
    reversed : bool
        ``z > K_SIGMA``: the mirror line wins beyond chance.
    """

    subject: str
    n_windows: int
    n_forward: int
    n_backward: int
    z: float
    reversed: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (``run.json["spin_check"]``, ``run.json["stator_sense_check"]``)."""
        out = asdict(self)
        out["z"] = round(self.z, 3) if math.isfinite(self.z) else None
        out["threshold"] = K_SIGMA
        own, mirror = (("1X forward", "backward") if self.subject == "rotor" else
                       ("the stator's line at the rotor's strongest line", "at its mirror"))
        out["method"] = (f"{own} against {mirror} over its line noise: (mirror - own) / sigma "
                         f"clipped to +-{K_SIGMA:g}, summed / sqrt(n); reversed beyond "
                         f"{K_SIGMA:g}")
        return out

    def message(self, spin: str) -> str:
        """The one-line failure (``spin``: the rig's ``acquisition.spin``)."""
        tally = (f"in {self.n_backward} of {self.n_windows} windows (with it in "
                 f"{self.n_forward}; z = {self.z:.1f} > {K_SIGMA:g})")
        if self.subject == "stator":
            return ("the stator whirls against the rotor at the rotor's strongest line "
                    f"{tally}: a rubbing rotor drives the stator round with it, so the "
                    "accelerometers' x and y are swapped or one is reversed against the "
                    "proximeters'; the relative orbit, contact, regimes and forces are wrong "
                    "(confidence 0)")
        other = "y_to_x" if spin == "x_to_y" else "x_to_y"
        return (f"acquisition.spin = {spin!r}, but the rotor's 1X whirls backward "
                f"{tally}: an unbalance response whirls forward, so the spin is {other!r} or "
                "the x and y probes are swapped or one is reversed; whirl directions, "
                "regimes and forces are mirrored (confidence 0)")


def _sense(rows: Iterable[Mapping[str, Any]], columns: tuple[str, str, str], subject: str
           ) -> SpinCheck | None:
    vals = np.array([[as_float(r.get(c)) for c in columns] for r in rows],
                    dtype=float).reshape(-1, 3)
    vals = vals[np.all(np.isfinite(vals), axis=1) & (vals[:, 2] > 0)]
    if not vals.shape[0]:
        return None
    own, mirror, s = vals.T
    keep = own + mirror >= 2 * K_SIGMA * s  # a line to tell the sense by (see the module)
    own, mirror, s = own[keep], mirror[keep], s[keep]
    n = own.size
    if n == 0:
        return SpinCheck(subject=subject, n_windows=0, n_forward=0, n_backward=0, z=0.0,
                         reversed=False)
    z = float(np.sum(np.clip((mirror - own) / s, -K_SIGMA, K_SIGMA)) / math.sqrt(n))
    return SpinCheck(subject=subject, n_windows=n, n_forward=int(np.sum(own > mirror)),
                     n_backward=int(np.sum(mirror > own)), z=z, reversed=z > K_SIGMA)


def spin_check(rows: Iterable[Mapping[str, Any]]) -> SpinCheck | None:
    """The spin check over the rows of a run (see the module); None when no row has a 1X
    with its noise (``--only`` without the whirl, results made before ``x1_sigma_mm``)."""
    return _sense(rows, SPIN_COLUMNS, "rotor")


def stator_sense_check(rows: Iterable[Mapping[str, Any]]) -> SpinCheck | None:
    """The stator's sense against the rotor's over the rows of a run (see the module); None
    when no row has the stator's lines (no stator measured)."""
    return _sense(rows, STATOR_SENSE_COLUMNS, "stator")

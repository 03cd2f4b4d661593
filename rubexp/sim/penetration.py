"""How far the penalty contact lets the rotor into the stator, and when that is too far.

The simulator's contact is a penalty spring ``N = k_c delta`` (plus damping) on the
penetration ``delta = |z_r - z_s| - C``; it stands for the rigid ring of the paper's model. The
penetration is that stand-in's error, and it is an error of the geometry: in contact the
rotor's centre runs at ``C + delta`` from the stator's instead of ``C``, so everything the ring
sets moves by ``delta / C``: the rolling whirl is ``-a Omega / (C + delta)``, the runouts and
the normal force of Eq. 4-7 scale with the contact radius ``C + delta``.

How large it gets follows from the contact's own mode ``w_c = sqrt(k_c / m_rs)``
(``1/m_rs = 1/M_r + 1/M_s``) against the frequency ``w`` of the motion it constrains:

- sustained contact (full rub at whirl ``w``): ``N ~ |D_rs(w)| C`` with ``D_rs`` the series
  dynamic stiffness of rotor and stator, ``~ m_rs w^2`` at high whirl, so
  ``delta / C ~ (w / w_c)^2`` and ``delta ~ 1 / k_c``;
- an impact at normal speed ``v_n ~ w C``: ``delta = v_n / w_c``, so ``delta / C ~ w / w_c``
  and ``delta ~ 1 / sqrt(k_c)``.

Two measures, from the output samples: the largest penetration at any sample in contact,
``p = max(delta) / C`` (an impact's peak, or the steady value), and the sustained one, ``p_s``:
the largest mean of ``delta`` (0 out of contact) over a labelling window
(:data:`~rubexp.sim.labels.DEFAULT_WINDOW_S`), which is what shifts the relative radius that a
steady analysis of the window sees (a brief spike at a regime change does not).

:data:`WARN_PENETRATION_FRACTION` (3 %), on ``p_s``: a :class:`PenetrationWarning`. Beyond it
the simulated rig differs from the rig it describes (a clearance ``C + delta``) by more than
the accuracy at which rubexp's rigid-ring theory reproduces the paper (transition speeds within
3 %), so such a simulation no longer checks that theory at the theory's own accuracy, and a
rolling whirl sits more than 3 % below ``a Omega / C``. By the first scaling above the contact
mode is then less than ``1 / sqrt(0.03) = 5.8`` times the whirl's frequency.
:data:`WARN_IMPACT_FRACTION` (17 %), on ``p``: the same separation of the contact mode by the
impact scaling, ``p ~ w / w_c < 1 / 5.8``. A record that warns is still a legitimate compliant
contact (the analysis measures the relative radius, it does not assume ``C``; 1e6 N/m contacts
with 1-7 % compliance are test cases); the warning says how far it is from a rigid ring. The
default ``k_c = 1e7 N/m`` stays below 0.5 % sustained and 4 % at impacts on the paper's rigs.

:data:`REFUSE_PENETRATION_FRACTION` (100 %), on ``p``: a :class:`~rubexp._validate.SettingsError`
naming ``contact_stiffness_n_m`` and a value that would work. At ``delta = C`` the penalty's error
is as large as the clearance it models: the rotor goes as far into the stator as the room it had,
the relative orbit is bounded by the penalty spring and the structure instead of by the ring, and
by both scalings above ``w_c`` has come down to the frequency of the motion itself: the contact
spring resonates with the motion instead of constraining it, a spring-coupled pair of masses, not
a contact.

The stiffness suggested brings both measures under their warning levels, each with its scaling
(``p_s ~ 1 / k_c``, ``p ~ 1 / sqrt(k_c)``, the slower of the two for the peak).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from rubexp._validate import SettingsError
from rubexp.sim.labels import DEFAULT_WINDOW_S

__all__ = ["WARN_PENETRATION_FRACTION", "WARN_IMPACT_FRACTION", "REFUSE_PENETRATION_FRACTION",
           "PenetrationWarning", "Penetration", "measure_penetration", "stiffness_needed",
           "check_penetration"]

#: Sustained penetration (window mean), as a fraction of C, above which the simulator warns.
WARN_PENETRATION_FRACTION = 0.03
#: Peak penetration at any sample above which it warns: the same contact-mode separation.
WARN_IMPACT_FRACTION = math.sqrt(WARN_PENETRATION_FRACTION)
#: Peak penetration from which it refuses: the penalty contact is no contact model any more.
REFUSE_PENETRATION_FRACTION = 1.0


class PenetrationWarning(UserWarning):
    """The penalty contact let the rotor more than a few % of C into the stator."""


@dataclass(frozen=True)
class Penetration:
    """How far the rotor went into the stator, from a motion's output samples.

    Attributes
    ----------
    max_m : float
        Largest ``|z_r - z_s| - C`` at a sample in contact (0 without contact).
    max_fraction : float
        The same as a fraction of C.
    sustained_fraction : float
        Largest window mean of the penetration (0 out of contact), as a fraction of C (NaN
        when unknown, e.g. for a diverged integration).
    """

    max_m: float
    max_fraction: float
    sustained_fraction: float


def measure_penetration(relative_m: np.ndarray, in_contact: np.ndarray, clearance_m: float,
                        sample_rate_hz: float, window_s: float = DEFAULT_WINDOW_S
                        ) -> Penetration:
    """Peak and sustained penetration of a motion (see the module notes)."""
    contact = np.asarray(in_contact, dtype=bool)
    if not contact.any():
        return Penetration(0.0, 0.0, 0.0)
    pen = np.where(contact, np.maximum(np.abs(np.asarray(relative_m)) - clearance_m, 0.0), 0.0)
    n = pen.size
    w = max(1, min(n, int(round(window_s * sample_rate_hz))))
    c = np.concatenate(([0.0], np.cumsum(pen)))
    sustained = float(np.max((c[w:] - c[:-w]) / w))
    peak = float(np.max(pen))
    return Penetration(peak, peak / clearance_m, sustained / clearance_m)


def stiffness_needed(contact_stiffness_n_m: float, penetration: Penetration) -> float:
    """A contact stiffness that brings both measures under their warning levels, rounded up
    to two significant digits (``p_s ~ 1 / k_c``; ``p ~ 1 / sqrt(k_c)``)."""
    k = float(contact_stiffness_n_m)
    sustained = penetration.sustained_fraction
    factor = max(1.0, sustained / WARN_PENETRATION_FRACTION if math.isfinite(sustained) else 0.0,
                 (penetration.max_fraction / WARN_IMPACT_FRACTION) ** 2)
    need = k * factor
    if factor == 1.0:
        return k
    mag = 10.0 ** (math.floor(math.log10(need)) - 1)
    return math.ceil(need / mag) * mag


def check_penetration(penetration: Penetration, *, contact_stiffness_n_m: float,
                      clearance_m: float, where: str = "simulate_motion",
                      stacklevel: int = 2) -> None:
    """Refuse or warn on a motion's penetration (see the module notes for the levels).

    Raises
    ------
    SettingsError
        Peak at or above :data:`REFUSE_PENETRATION_FRACTION`; field ``contact_stiffness_n_m``,
        with the stiffness that would bring it under the warning levels.

    Warns
    -----
    PenetrationWarning
        Sustained above :data:`WARN_PENETRATION_FRACTION` or peak above
        :data:`WARN_IMPACT_FRACTION`.
    """
    p = penetration
    if not (p.sustained_fraction > WARN_PENETRATION_FRACTION
            or p.max_fraction > WARN_IMPACT_FRACTION):
        return
    need = stiffness_needed(contact_stiffness_n_m, p)
    sustained = (f" ({100 * p.sustained_fraction:.3g} % sustained)"
                 if math.isfinite(p.sustained_fraction) else "")
    what = (f"the contact lets the rotor {100 * p.max_fraction:.3g} % of the clearance "
            f"C = {clearance_m * 1e3:.4g} mm into the stator{sustained} at "
            f"contact_stiffness_n_m = {contact_stiffness_n_m:.3g} N/m")
    levels = (f"under {100 * WARN_PENETRATION_FRACTION:.0f} % sustained and "
              f"{100 * WARN_IMPACT_FRACTION:.0f} % at a peak")
    if p.max_fraction >= REFUSE_PENETRATION_FRACTION:
        raise SettingsError(
            f"{what}: a penetration of C or more is no contact model (the penalty spring "
            "resonates with the motion instead of bounding it)", field="contact_stiffness_n_m",
            expected=f"contact_stiffness_n_m >= {need:.2g} N/m (ContactSettings), {levels}")
    warnings.warn(f"{where}: {what}; the rigid-ring quantities (rolling whirl a Omega / C, "
                  f"Eq. 4-7) are off by as much; contact_stiffness_n_m >= {need:.2g} N/m keeps "
                  f"it {levels}", PenetrationWarning, stacklevel=stacklevel + 1)

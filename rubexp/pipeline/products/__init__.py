"""The products of rubexp's processing, registered in the graph of :mod:`rubexp.pipeline.graph`.

Levels and their typed inputs (:class:`~rubexp.pipeline.graph.Context` attributes):

* run: ``ctx.rig`` (Rig), ``ctx.settings`` (ProcessSettings), ``ctx.baseline`` (Records);
* record: ``ctx.raw_record`` (Record as read);
* window: ``ctx.bounds`` ((i0, i1) sample range in the record).

Modules: :mod:`~.record` (prepared record, rotor orbit, gear, speed, windows),
:mod:`~.stator` (stator acceleration and its integration, relative orbit), :mod:`~.window`
(settled stretches, spectra, runouts, stored arrays), :mod:`~.regime` (the relative orbit's
lines, whirl, contact, features, regime), :mod:`~.forces` (contact forces, the stator's noise
floor), :mod:`~.run` (eccentricity). Importing this package registers them all.

Orbits are complex, in the spin frame (positive frequency = forward whirl), SI, mean removed.
"""

from __future__ import annotations

from rubexp.pipeline.products import forces, record, regime, run, stator, window  # noqa: F401
from rubexp.pipeline.products.record import MIN_REVOLUTIONS, SHORT_REVOLUTIONS, Speed, Windows
from rubexp.pipeline.products.run import EccentricityResult, baseline_point

__all__ = ["OUTPUT_PRODUCTS", "Windows", "Speed", "EccentricityResult", "baseline_point",
           "MIN_REVOLUTIONS", "SHORT_REVOLUTIONS"]

#: What each ``--only`` output needs from the graph.
OUTPUT_PRODUCTS: dict[str, tuple[str, ...]] = {
    "speed": ("speed_summary",),
    "whirl": ("speed_summary", "whirl"),
    "runout": ("speed_summary", "runout"),
    # with the stator's sense against the rotor's (the relative orbit's, which the regime
    # is judged on: rubexp.analysis.spin) and the rotor's free line (what a window judged
    # out of contact may whirl at: rubexp.analysis.free_whirl), with the stator's noise floor
    # (the level a stator judged out of contact may move to: the same module)
    # and the normal force against zero (whether a full contact holds: rubexp.analysis.
    # contact_hold)
    "regime": ("speed_summary", "whirl", "runout", "regime", "stator_sense", "free_line",
               "stator_noise_floor", "contact_hold"),
    "eccentricity": ("eccentricity",),
    "spectra": ("spectra",),
    # the regime too: the run's friction coefficient comes from its sliding windows
    "forces": ("speed_summary", "whirl", "runout", "regime", "stator_sense", "free_line",
               "forces", "stator_noise_floor", "contact_hold"),
}

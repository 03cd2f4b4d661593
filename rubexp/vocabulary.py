"""The names rubexp's parts share, defined once: rub regimes, processing outputs, figures.

A leaf module (imports nothing), so that the theory, the record, the results, the report and
the command line's help all use the same tuples.
"""

from __future__ import annotations

__all__ = ["REGIMES", "OUTPUTS", "FIGURES", "FIGURE_NEEDS"]

#: Rub regimes, in code order (a simulator's truth stores a regime per sample as an index).
REGIMES: tuple[str, ...] = (
    "no_rub", "partial_rub", "forward_whirl", "backward_rolling", "backward_slipping",
)
#: The outputs processing can make (``--only``); each asks the product graph for what it needs.
OUTPUTS: tuple[str, ...] = ("speed", "whirl", "runout", "regime", "eccentricity", "spectra",
                             "forces")
#: The report's figures, in report order.
FIGURES: tuple[str, ...] = ("whirl", "runout", "forces", "cascade", "orbits", "bode", "polar",
                             "theory")
#: Processing outputs each figure needs (:mod:`rubexp.report.figures` says what each shows).
FIGURE_NEEDS: dict[str, tuple[str, ...]] = {
    "whirl": ("speed", "whirl", "regime"),
    "runout": ("speed", "runout", "regime", "eccentricity"),
    "forces": ("speed", "regime", "forces"),
    "cascade": ("speed", "spectra"),
    "orbits": ("spectra",),
    "bode": ("eccentricity",),
    "polar": ("eccentricity",),
    "theory": (),
}

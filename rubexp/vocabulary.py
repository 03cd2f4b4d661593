"""The names rubexp's parts share, defined once: rub regimes, processing outputs, figures.

A leaf module (imports nothing), so that the theory, the record, the results, the report and
the command line's help all use the same tuples.
"""

from __future__ import annotations

__all__ = ["REGIMES", "OUTPUTS", "FIGURES"]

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

"""The names rubexp's parts share, defined once: rub regimes, processing outputs, figures,
and how a file's name is written as text.

A leaf module (imports nothing), so that the theory, the record, the results, the report and
the command line's help all use the same tuples.
"""

from __future__ import annotations

__all__ = ["REGIMES", "FULL_REGIMES", "OUTPUTS", "FIGURES", "FIGURE_NEEDS", "text_name"]

#: Rub regimes, in code order (a simulator's truth stores a regime per sample as an index).
REGIMES: tuple[str, ...] = (
    "no_rub", "partial_rub", "forward_whirl", "backward_rolling", "backward_slipping",
)
#: The regimes of a full contact (the rotor at the bore all the time).
FULL_REGIMES: tuple[str, ...] = REGIMES[2:]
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


def text_name(name: str) -> str:
    """A file name as text that every format can hold (UTF-8: HDF5, CSV, JSON, a terminal).

    A name is kept as it is when it is text; a name whose bytes are not UTF-8 (a latin-1
    ``\xe9`` copied from an old Windows share: Python holds it as a lone surrogate) has each
    such byte written ``\xe9``, so that the name stays whole and tells its bytes.
    """
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        raw = name.encode("utf-8", "surrogateescape")
        return raw.decode("utf-8", "backslashreplace")
    return name

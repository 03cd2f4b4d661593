"""One source per constant: the standard gravity comes from scipy.constants."""

from __future__ import annotations

from pathlib import Path

import scipy.constants

import rubexp
from rubexp.record import UNITS_TO_SI

#: Files that still hold the literal and are owned by another change of this round (the
#: simulator's sensor chain); remove the entry when it reads scipy.constants.g too.
_PENDING: set[str] = set()


def test_g_is_scipys() -> None:
    assert UNITS_TO_SI["acceleration"]["g"] is scipy.constants.g


def test_no_literal_standard_gravity_in_rubexp() -> None:
    root = Path(rubexp.__file__).parent
    found = {p.relative_to(root).as_posix() for p in root.rglob("*.py")
             if "9.80665" in p.read_text(encoding="utf-8")}
    assert found <= _PENDING, found - _PENDING

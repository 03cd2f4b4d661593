"""rubexp: rotor/stator rub experiments — theory (Choi 1994), simulation, processing, reports.

The public API is re-exported here lazily (importing ``rubexp`` imports no heavy module and
has no side effects)::

    import rubexp
    rig = rubexp.load_rig("choi1994-case1")
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

# public name -> module that defines it
_API: dict[str, str] = {
    "Rig": "rubexp.rig",
    "load_rig": "rubexp.rig",
    "BUNDLED_RIGS": "rubexp.rig",
    "Record": "rubexp.record",
    "Truth": "rubexp.record",
    "REGIMES": "rubexp.record",
    "RubexpError": "rubexp._validate",
    "RigError": "rubexp._validate",
    "RecordError": "rubexp._validate",
    "SettingsError": "rubexp._validate",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str) -> Any:
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'rubexp' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)

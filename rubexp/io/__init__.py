"""Reading and writing records: one module per layout, a registry, and ingestion.

::

    from rubexp import io
    rec = io.read("run/records/r010.h5")     # metadata now, samples on demand
    io.write(rec, "copy.csv")                 # + copy.toml, atomically
    run = io.read_run("run")                  # rig + records + baseline + failures

Layouts: ``hdf5`` (.h5), ``csv`` (.csv + .toml), ``mat`` (.mat v5 and v7.3; ``mat73`` to write
v7.3) and ``tdms`` (.tdms, needs the optional npTDMS). Others plug in with
:func:`register_reader`. :func:`prepare` gives a record in SI with the acquisition's low-pass,
:func:`spin_frame` the forward-whirl complex coordinate, :func:`validate` the sample-quality
flags, :func:`check_run` every mistake of a run's rig.toml and sidecars at once.

The names are loaded on first use, so that importing one module of the package (the
preflight, the registry) does not import the signal stack.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rubexp.io.ingest import prepare, spin_frame
    from rubexp.io.preflight import check_run
    from rubexp.io.quality import QualityFlag, validate
    from rubexp.io.registry import detect, read, register_reader, registered, write
    from rubexp.io.run import Run, read_run, record_files

__all__ = ["read", "write", "register_reader", "registered", "detect", "read_run", "Run",
           "record_files", "prepare", "spin_frame", "validate", "QualityFlag", "check_run"]

_WHERE: dict[str, str] = {
    "prepare": "ingest", "spin_frame": "ingest", "QualityFlag": "quality",
    "validate": "quality", "detect": "registry", "read": "registry",
    "register_reader": "registry", "registered": "registry", "write": "registry",
    "Run": "run", "read_run": "run", "record_files": "run", "check_run": "preflight",
}


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module 'rubexp.io' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"rubexp.io.{_WHERE[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

"""rubexp: rotor/stator rub experiments — theory (Choi 1994), simulation, processing, reports.

The public API is re-exported here lazily (importing ``rubexp`` imports no heavy module and
has no side effects)::

    import rubexp
    rig = rubexp.load_rig("choi1994-case1")
    print(rubexp.theory.transitions(rig).to_dict())
    results = rubexp.process_run("data_samples/choi1994-case1")   # a RunResults
    results = rubexp.read_results("data_samples/choi1994-case1")  # the same, from disk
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
    "read": "rubexp.io",
    "write": "rubexp.io",
    "Run": "rubexp.io.run",
    "read_run": "rubexp.io.run",
    "process_run": "rubexp.pipeline.process",
    "ProcessSettings": "rubexp.pipeline.settings",
    "RunResults": "rubexp.results",
    "read_results": "rubexp.results",
    "RESULT_COLUMNS": "rubexp.results",
    "check_run": "rubexp.io.preflight",
    "report_run": "rubexp.pipeline.report_run",
    "run_batch": "rubexp.pipeline.batch",
    "simulate_run": "rubexp.sim.sweeps",
    "simulate_motion": "rubexp.sim.dynamics",
    "make_report": "rubexp.report.summary",
    "compare_with_truth": "rubexp.analysis.truth",
    "RubexpError": "rubexp._validate",
    "RigError": "rubexp._validate",
    "RecordError": "rubexp._validate",
    "SettingsError": "rubexp._validate",
}

__all__ = ["__version__", *_API, "theory"]


#: subpackages reachable as attributes (``rubexp.theory.full_rub(...)``), imported on first use
_SUBMODULES = ("theory", "signal", "io", "sim", "analysis", "pipeline", "report")


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        return importlib.import_module(f"rubexp.{name}")
    if name in _API:
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'rubexp' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)

"""The modules the process running a job imports after its records, imported ahead on a thread.

With a local pool, the process that runs :func:`~rubexp.pipeline.process.process_run` hands
the records out and then waits: about a second for the pool's server to import the
processing stack (the workers fork from it), and then for the records. Everything it does
after the records is serial: the run-level steps (the verdict, the measured transitions,
pandas for the table: about 0.4 s of imports on the case-1 sample) and, with the report, its
own part of the report (the theory model's modules, the summary page: about 0.2 s more).
:func:`import_ahead` imports those on a daemon thread while the main thread waits (it blocks
on the server's socket and then on the workers' results, without the GIL), so that the
serial steps find them loaded. Nothing else changes: a module the thread has not imported
yet, or could not import, is imported where it is used, as before (an import error is
raised there, not here).
"""

from __future__ import annotations

import contextlib
import importlib
import threading
from collections.abc import Iterable

__all__ = ["ASSEMBLY_MODULES", "REPORT_MODULES", "import_ahead"]

#: What the run-level steps (:meth:`~rubexp.pipeline.assemble.RunAssembler.finish`) import.
#: Not scipy.stats: its one user, the eccentricity's fit, runs on a worker whenever there is
#: a pool (and this process imports these only then); importing it here cost about 0.4 CPU-s
#: taken from the workers.
ASSEMBLY_MODULES: tuple[str, ...] = (
    "pandas", "scipy.optimize",
    "rubexp.pipeline.verdict_run", "rubexp.pipeline.regime_pass",
    "rubexp.pipeline.window_checks", "rubexp.pipeline.products.forces",
    "rubexp.analysis.eccentricity", "rubexp.analysis.free_whirl", "rubexp.analysis.spin",
    "rubexp.analysis.noise_floor", "rubexp.analysis.transitions", "rubexp.analysis.friction",
    "rubexp.signal.integrate",
)
#: What the report's own steps import in this process (its figures are drawn by workers).
REPORT_MODULES: tuple[str, ...] = (
    "rubexp.theory", "rubexp.report.summary", "rubexp.report.summary_html",
    "rubexp.report.figures", "rubexp.report.model_cache", "rubexp.report.fig_slipping",
    "rubexp.report.theory_cache", "rubexp.sim.continuation",
)


def _import_all(modules: tuple[str, ...]) -> None:
    for name in modules:
        with contextlib.suppress(Exception):  # raised again where the module is used
            importlib.import_module(name)


def import_ahead(modules: Iterable[str]) -> threading.Thread:
    """Import ``modules`` on a daemon thread, started now; returns it (join it before the
    process ends, so that no import is cut short by the interpreter's exit)."""
    thread = threading.Thread(target=_import_all, args=(tuple(modules),), daemon=True,
                              name="rubexp-import-ahead")
    thread.start()
    return thread

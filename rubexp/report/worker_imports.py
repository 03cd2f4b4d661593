"""The modules that drawing a report's figures imports.

Preloaded by the local pool's forkserver when a report is to be drawn
(:data:`rubexp.pipeline.executors.REPORT_PRELOAD`), so that each worker drawing figures forks
with matplotlib and the figure modules loaded (importing them cost each worker about 0.5 s
of its first figure). The PDF backend is left to the reports that ask for PDFs. Nothing
else happens on import.
"""

from __future__ import annotations

import matplotlib.backends.backend_agg  # noqa: F401
import matplotlib.figure  # noqa: F401

import rubexp.report.fig_bently  # noqa: F401
import rubexp.report.fig_forces  # noqa: F401
import rubexp.report.fig_runout  # noqa: F401
import rubexp.report.fig_spectra  # noqa: F401
import rubexp.report.fig_whirl  # noqa: F401
import rubexp.report.summary  # noqa: F401

__all__: list[str] = []

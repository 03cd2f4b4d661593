"""The modules that processing a record imports when its products are first asked for.

Imported once by the local pool's forkserver (:data:`rubexp.pipeline.executors.PRELOAD`) so
that each worker forks with them loaded instead of importing them on its first record.
The run-level steps (the verdict, the transitions, pandas) are not here: they run in the
process that assembles the run. Nothing else happens on import.
"""

from __future__ import annotations

import h5py  # noqa: F401
import scipy.fft  # noqa: F401
import scipy.interpolate  # noqa: F401
import scipy.ndimage  # noqa: F401
import scipy.signal  # noqa: F401

import rubexp.analysis.classify  # noqa: F401
import rubexp.analysis.eccentricity  # noqa: F401
import rubexp.analysis.features  # noqa: F401
import rubexp.analysis.forces  # noqa: F401
import rubexp.analysis.kinematics  # noqa: F401
import rubexp.analysis.noise_floor  # noqa: F401
import rubexp.analysis.noise_table  # noqa: F401
import rubexp.analysis.phase  # noqa: F401
import rubexp.analysis.whirl  # noqa: F401
import rubexp.io  # noqa: F401
import rubexp.io.hdf5  # noqa: F401
import rubexp.io.ingest  # noqa: F401
import rubexp.io.quality  # noqa: F401
import rubexp.pipeline.assemble  # noqa: F401
import rubexp.pipeline.blas  # noqa: F401
import rubexp.pipeline.record_work  # noqa: F401
import rubexp.signal.filters  # noqa: F401
import rubexp.signal.integrate_lines  # noqa: F401
import rubexp.signal.spectrum  # noqa: F401
import rubexp.signal.speed  # noqa: F401
import rubexp.signal.speed_estimate  # noqa: F401
import rubexp.theory  # noqa: F401

__all__: list[str] = []

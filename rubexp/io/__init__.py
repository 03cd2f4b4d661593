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
flags.
"""

from __future__ import annotations

from rubexp.io.ingest import prepare, spin_frame
from rubexp.io.quality import QualityFlag, validate
from rubexp.io.registry import detect, read, register_reader, registered, write
from rubexp.io.run import Run, read_run, record_files

__all__ = ["read", "write", "register_reader", "registered", "detect", "read_run", "Run",
           "record_files", "prepare", "spin_frame", "validate", "QualityFlag"]

"""The results of processing a run: one typed object, one writer, one loader.

:class:`RunResults` stands in the middle of rubexp: :func:`rubexp.process_run` makes it and
writes it with :class:`ResultsWriter`; :func:`read_results` gives the same object back from
disk; the report, the command line and batch only read it. What it holds:

* ``table``: one row per analysed window (a pandas DataFrame, units in the column names);
* ``arrays``: per window, the full spectra and orbits of rotor, stator and relative motion
  (read lazily from ``results.h5``);
* ``run_level``: run-level results (the eccentricity fit, the measured transitions), also
  written to ``run.json``;
* ``warnings`` and ``failures``: ``(source, message)`` pairs a user must see;
* ``provenance``: what was read (input hashes, the fingerprint), with which settings and
  rubexp version, which products were computed, and the size and hash of every output file.

On disk, ``RESULTS_DIR`` (default ``RUN_DIR/results``) holds ``results.csv`` (the table for
people), ``results.h5`` (the table at full precision, and the arrays), ``run.json`` and
``provenance.json`` - written last, naming the size and sha256 of the others, so that a
damaged or mixed set is recognised and never trusted (:func:`check_results`).
"""

from rubexp.atomic import file_digest, read_json, write_json
from rubexp.results._set import (
    DECISION_LOG_COLUMNS,
    PROVENANCE_JSON,
    RESULT_COLUMNS,
    RESULT_FILES,
    RESULTS_CSV,
    RESULTS_FORMAT_VERSION,
    RESULTS_H5,
    RUN_JSON,
    ResultsError,
    RunResults,
    WindowStore,
    check_results,
    decision_log_frame,
    read_results,
    results_dir,
    results_frame,
)
from rubexp.results.writer import (
    RESULT_ENTRIES,
    ResultsWriter,
    clean_leftovers,
    foreign_entries,
    writer_failure,
)
from rubexp.vocabulary import OUTPUTS

__all__ = [
    "OUTPUTS", "RESULT_COLUMNS", "RESULTS_CSV", "RESULTS_H5", "RUN_JSON", "PROVENANCE_JSON",
    "RESULT_FILES", "RunResults", "ResultsError", "ResultsWriter", "WindowStore",
    "read_results", "check_results", "results_frame", "results_dir", "file_digest",
    "write_json", "read_json", "clean_leftovers", "foreign_entries", "writer_failure",
    "RESULT_ENTRIES", "RESULTS_FORMAT_VERSION", "DECISION_LOG_COLUMNS", "decision_log_frame",
]

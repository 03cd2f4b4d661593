"""Benchmarks: run time against error (``rubexp bench``). Never imported by the library."""

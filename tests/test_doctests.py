"""The Examples in the docstrings of the main entry points run and give what they show."""

from __future__ import annotations

import doctest
import importlib

import pytest

#: (module, object) whose docstring examples are part of the documentation
DOCUMENTED = [
    ("rubexp.rig", "load_rig"),
    ("rubexp.theory.regimes", "transitions"),
    ("rubexp.io.registry", "read"),
    ("rubexp.signal.spectrum", "full_spectrum"),
    ("rubexp.pipeline.process", "process_run"),
    ("rubexp.results", "read_results"),
]


@pytest.mark.parametrize(("module", "name"), DOCUMENTED)
def test_docstring_examples(module: str, name: str) -> None:
    obj = getattr(importlib.import_module(module), name)
    finder = doctest.DocTestFinder(recurse=False)
    tests = finder.find(obj, name=f"{module}.{name}", globs={})
    assert tests and tests[0].examples, f"{module}.{name} has no Examples"
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for t in tests:
        runner.run(t)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} example(s) of {module}.{name} failed"

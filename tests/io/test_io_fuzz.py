"""The fuzz corpus: no mutated record or rig file ever escapes as anything but a named RubexpError.

The corpus (:mod:`fuzz_corpus`, seeded, written at test time) puts 230+ mutated records of the
four layouts beside good ones in one run directory. For every mutated file, opening it, then
reading every channel through :func:`rubexp.io.prepare` (SI and the matching low-pass), either
succeeds or raises a :class:`RubexpError` whose message names the file; the reader's
last-resort wrapper (:data:`rubexp.io.registry.UNEXPECTED`) is never reached, so every failure
is one a reader check anticipated. ``read_run`` still opens every good record and accounts
for every mutated one. Rig files: they load, or raise a RigError naming the file.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest
from fuzz_corpus import Corpus, Mutant, write_corpus

from rubexp import io
from rubexp._validate import RigError, RubexpError
from rubexp.io.registry import UNEXPECTED
from rubexp.rig import Rig, load_rig

SEEDS = (0, 1)


@pytest.fixture(scope="module", params=SEEDS)
def corpus(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Corpus:
    return write_corpus(tmp_path_factory.mktemp(f"fuzz{request.param}"), seed=request.param)


def _names_file(exc: RubexpError, m: Mutant) -> bool:
    msg = str(exc)
    return str(m.path) in msg or str(m.path.with_suffix(".toml")) in msg


def _read_through_prepare(m: Mutant, rig: Rig) -> str:
    """``"ok"`` or the failing stage; raises AssertionError on any non-contract outcome."""
    stage = "open"
    try:
        rec = io.read(m.path)
        stage = "prepare"
        prepared = io.prepare(rec, rig)
        stage = "samples"
        for name in prepared.channels:
            prepared.si(name)
        io.validate(rec)  # the quality flags never raise either
        return "ok"
    except RubexpError as exc:
        assert _names_file(exc, m), (m, stage, str(exc))
        assert UNEXPECTED not in str(exc), (m, stage, str(exc))
        return stage
    except Exception as exc:  # the contract: nothing else ever escapes
        raise AssertionError(f"{m.layout}/{m.mutation} ({m.path.name}) at {stage}: "
                             f"{type(exc).__name__}: {exc}") from exc


def test_corpus_is_large_and_covers_every_layout(corpus: Corpus) -> None:
    by_layout = Counter(m.layout for m in corpus.mutants)
    assert len(corpus.mutants) >= 150
    assert set(by_layout) == {"hdf5", "csv", "mat", "mat73"}
    assert min(by_layout.values()) >= 25, by_layout
    assert len(corpus.rigs) >= 40


def test_every_mutated_record_reads_or_fails_by_name(corpus: Corpus) -> None:
    rig = load_rig(corpus.run_dir)
    outcomes = Counter(_read_through_prepare(m, rig) for m in corpus.mutants)
    # the corpus bites: most mutants fail, at each stage, and a few stay valid records
    assert outcomes["open"] >= 100 and outcomes["samples"] >= 10, outcomes
    assert outcomes["ok"] >= 5, outcomes


def test_read_run_opens_every_good_record_beside_the_bad(corpus: Corpus) -> None:
    run = io.read_run(corpus.run_dir)
    opened = {Path(r.source) for r in (*run.records, *run.baseline)}
    failed = {p: exc for p, exc in run.failures}
    assert set(corpus.good) <= opened
    for m in corpus.mutants:
        # every mutant is accounted for: opened, or a failure that names it
        assert (m.path in opened) != (m.path in failed), m
        if m.path in failed:
            assert _names_file(failed[m.path], m), (m, str(failed[m.path]))
    for rec in run.records:  # and what opened can still be prepared or fails by name
        try:
            io.prepare(rec, run.rig)
        except RubexpError as exc:
            assert rec.source in str(exc)


def test_rig_files_load_or_fail_by_name(corpus: Corpus) -> None:
    outcomes = Counter()
    for m in corpus.rigs:
        try:
            assert isinstance(load_rig(m.path), Rig)
            outcomes["ok"] += 1
        except RigError as exc:
            assert str(m.path) in str(exc), (m, str(exc))
            outcomes["error"] += 1
        except Exception as exc:
            raise AssertionError(f"rig {m.mutation} ({m.path.name}): "
                                 f"{type(exc).__name__}: {exc}") from exc
    assert outcomes["error"] >= 30, outcomes

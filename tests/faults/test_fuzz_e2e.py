"""The seeded fuzz corpus end to end: through ``process_run`` and ``rubexp process``.

The corpus (tests/io/fuzz_corpus.py, seed :data:`SEED`) puts 240 mutated records of the four
layouts (HDF5, CSV + TOML, MAT v5, MAT v7.3) beside 8 good ones in one run, and writes 100+
mutated rig files. Processing the run: no traceback and no "internal error" (every failure is
one a check anticipated), every mutated record is processed or named in a failure of its own
(``rubexp process`` prints each as ``failed: <file>: <reason>``),
and every good record is processed with exactly the rows it gets in a run of the good records
alone (a bad neighbour changes nothing), but for the run's contact pass: the regime is judged
again with the run's accelerometer floor (rubexp.pipeline.regime_pass), which the mutated
records beside it are part of, so those columns are only checked to be there. Each mutated
rig file: the run is processed, or fails as a whole with a message naming the rig file.

The records have 4000 samples at 2 kHz (2 s): 12 revolutions at the slowest good speed
(6 Hz), above the 8 that processing needs, so that the good ones are processable.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner
from faults_common import copy_run  # noqa: F401  (puts the corpus module on the path)
from fuzz_corpus import Corpus, write_corpus

from rubexp.cli import main
from rubexp.pipeline.process import process_run

SEED = 3
N_SAMPLES = 4000


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> Corpus:
    return write_corpus(tmp_path_factory.mktemp("fuzz"), seed=SEED, n_samples=N_SAMPLES)


def test_every_bad_record_is_named_and_every_good_one_processed(corpus: Corpus,
                                                                tmp_path: Path) -> None:
    res = process_run(corpus.run_dir)
    assert res.status == "processed", res.message
    processed = set(res.table["record"])
    by_source: dict[str, list[str]] = {}
    for src, msg in res.failures:
        assert "internal error" not in msg and "Traceback" not in msg, (src, msg)
        by_source.setdefault(src, []).append(msg)
    good = [p for p in corpus.good if p.parent.name == "records"]
    assert {p.name for p in good} <= processed
    n_failed = 0
    for m in corpus.mutants:
        own = {m.path} | ({m.path.with_suffix(".toml")} if m.path.suffix == ".csv" else set())
        mine = [msg for src, msgs in by_source.items() for msg in msgs if Path(src) in own]
        if m.path.name in processed:
            assert not mine, (m, mine)  # processed or failed, not both
            continue
        assert len(mine) == 1, (m, mine)  # named (the failure is the file's), once
        assert "\n" not in mine[0] and mine[0].strip(), (m, mine[0])
        n_failed += 1
    assert n_failed >= 150, n_failed  # the corpus bites
    # the good records' rows are what they are without the bad ones beside them
    alone = tmp_path / "alone"
    copy_run(corpus.run_dir, alone)
    for p in (alone / "records").iterdir():
        if not p.name.startswith("good_"):
            p.unlink()
    ref = process_run(alone)
    # the same baselines fail alone as beside the bad records (the corpus' synthetic gear
    # may not be alignable), and no record does
    assert {Path(s).name for s, _ in ref.failures} == {
        Path(s).name for s, _ in res.failures if Path(s).parent.name == "baseline"}
    ours = res.table[res.table["record"].isin(set(ref.table["record"]))].reset_index(drop=True)
    run_pass = [c for c in ref.table.columns
                if c in ("regime", "confidence", "reasons", "flag_low_confidence",
                         "feature_noise_ratio", "stator_noise_floor_mm")
                    or c.startswith("feature_contact_")]
    pd.testing.assert_frame_equal(ours.drop(columns=run_pass),
                                  ref.table.reset_index(drop=True).drop(columns=run_pass))
    assert ours["regime"].isin(["no_rub", "partial_rub", "forward_whirl", "backward_rolling",
                                "backward_slipping"]).all()
    assert ours["confidence"].between(0, 1).all()


def test_rubexp_process_on_the_corpus_names_every_failure_in_one_line(corpus: Corpus) -> None:
    res = CliRunner().invoke(main, ["process", str(corpus.run_dir), "--force", "--no-report",
                                    "-q"])
    assert res.exit_code == 1  # inputs failed
    assert "Traceback" not in res.output and "internal error" not in res.output
    lines = res.output.strip().splitlines()
    assert all(line.startswith("failed: ") for line in lines), lines[:5]
    back = process_run(corpus.run_dir)  # fresh now: read back
    assert back.status == "skipped"
    # one line per failure, but the same failure of 3 or more files in one line that
    # counts them (issue 27: "N files: <problem> (a, b, c and N-3 more in <folder>)")
    import re

    counted = [re.match(r"failed: (\d+) files: ", line) for line in lines]
    assert sum(int(m.group(1)) if m else 1 for m in counted) == back.n_failed >= 150
    for line in lines:
        assert str(corpus.run_dir) in line, line


def test_every_mutated_rig_file_fails_the_run_by_name_or_is_processed(
        corpus: Corpus, tmp_path: Path) -> None:
    good = sorted((corpus.run_dir / "records").glob("good_hdf5_*.h5"))[0]
    outcomes = {"processed": 0, "failed": 0}
    for i, m in enumerate(corpus.rigs):
        run = tmp_path / f"rig{i}"
        (run / "records").mkdir(parents=True)
        shutil.copy(good, run / "records" / good.name)
        shutil.copy(m.path, run / "rig.toml")
        res = process_run(run, only=["speed", "whirl"])
        if res.status == "failed":
            assert str(run / "rig.toml") in res.message, (m.mutation, res.message)
            assert "internal error" not in res.message, (m.mutation, res.message)
            outcomes["failed"] += 1
        else:
            for src, msg in res.failures:
                assert "internal error" not in msg, (m.mutation, src, msg)
            outcomes["processed"] += 1
    assert outcomes["failed"] >= 30 and outcomes["processed"] >= 1, outcomes

"""Record names: any bytes are kept, written as text where a format needs it, and never stop
the other records; a name a spreadsheet would run lands in results.csv as text.

Before: a latin-1 byte in one record's name (as copied from an old Windows share) ended the
whole run with "internal error UnicodeEncodeError ... please report it", exit 1, no results;
a record named ``=HYPERLINK(...)`` was a formula in results.csv.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from faults_common import copy_run

from rubexp.cli import main
from rubexp.pipeline.process import process_run
from rubexp.results import read_results
from rubexp.vocabulary import text_name

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="file names of any bytes: Linux file systems")


def _rename(src: Path, new_name: bytes) -> Path:
    dst = os.fsencode(src.parent) + b"/" + new_name
    os.rename(os.fsencode(src), dst)
    return Path(os.fsdecode(dst))


def test_a_name_that_is_not_utf8_is_kept_escaped(tiny_run: Path, tmp_path: Path) -> None:
    run = copy_run(tiny_run, tmp_path / "run")
    recs = sorted((run / "records").glob("*.h5"))
    latin = _rename(recs[1], b"caf\xe9_" + os.fsencode(recs[1].name))
    bad = _rename(recs[4], b"d\xe9fectueux.h5")
    bad.write_bytes(b"not a record")  # and one that fails, named the same way
    res = CliRunner().invoke(main, ["process", str(run), "--no-report", "-j", "1", "-v"])
    assert res.exit_code == 1, res.output  # the bad record only
    shown = text_name(latin.name)
    assert shown == "caf\\xe9_" + recs[1].name  # the byte, written as \xe9
    assert shown in res.output and "internal error" not in res.output
    failed = [ln for ln in res.output.splitlines() if ln.startswith("failed:")]
    assert len(failed) == 1 and "d\\xe9fectueux.h5" in failed[0], res.output
    back = read_results(run)
    assert sorted(set(back.table["record"])) == sorted(
        text_name(p.name) for p in (run / "records").glob("*.h5") if p != bad)
    (run / "results" / "results.csv").read_bytes().decode("utf-8")  # valid UTF-8
    assert any(k.startswith(shown + "/") for k in back.arrays)
    assert len(back.arrays[f"{shown}/window_0"])
    bad.unlink()  # the cache of the escaped name is found again: only the rest is redone
    again = process_run(run, jobs=1)
    assert again.ok and again.n_cached == 5, (again.failures, again.n_cached)


def test_a_name_a_spreadsheet_would_run_is_text_in_results_csv(tiny_run: Path,
                                                               tmp_path: Path) -> None:
    run = copy_run(tiny_run, tmp_path / "run")
    recs = sorted((run / "records").glob("*.h5"))
    formula = '=HYPERLINK("example.invalid","x").h5'
    recs[0].rename(recs[0].with_name(formula))
    res = process_run(run, jobs=1, only=["speed", "whirl"])
    assert res.ok and formula in set(res.table["record"])  # the name itself, in the table
    lines = (run / "results" / "results.csv").read_text().splitlines()
    cells = [ln for ln in lines if "HYPERLINK" in ln]
    assert len(cells) == 1 and cells[0].startswith('"\'=HYPERLINK('), cells[0]
    assert all(not ln.startswith(("=", "+", "@")) for ln in lines)
    assert read_results(run).table["record"].tolist() == res.table["record"].tolist()

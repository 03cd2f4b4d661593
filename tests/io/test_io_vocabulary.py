"""One source per constant: the standard gravity is :data:`rubexp.sensors.STANDARD_GRAVITY_M_S2`
(scipy.constants.g's value, exact by definition), and opening a run imports no scipy for it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import scipy.constants

import rubexp
from rubexp.record import UNITS_TO_SI
from rubexp.sensors import STANDARD_GRAVITY_M_S2

REPO = Path(__file__).resolve().parents[2]


def test_g_is_the_standard_gravity() -> None:
    assert UNITS_TO_SI["acceleration"]["g"] == STANDARD_GRAVITY_M_S2 == scipy.constants.g


def test_the_literal_is_written_once() -> None:
    root = Path(rubexp.__file__).parent
    found = {p.relative_to(root).as_posix() for p in root.rglob("*.py")
             if "9.80665" in p.read_text(encoding="utf-8")}
    assert found == {"sensors.py"}, found


def test_reading_a_run_imports_no_scipy(case1_run_dir: Path) -> None:
    # a fresh interpreter (this one has scipy loaded): open the run, read every channel in SI
    code = f"""
import json, sys
from rubexp.io import read_run
run = read_run({str(case1_run_dir)!r})
n = sum(rec.si(name).size for rec in (*run.records, *run.baseline) for name in rec.channels)
print(json.dumps([n > 0, [m for m in ("scipy", "pandas", "matplotlib") if m in sys.modules]]))
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=120,
                          check=False)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == [True, []]

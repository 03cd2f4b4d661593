"""Fixtures of the fault-injection suite: a tiny run and its clean results (see
``faults_common`` for what a rerun must reproduce)."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from faults_common import copy_run, set_bytes


@pytest.fixture(scope="session")
def tiny_run(case1_run_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The small simulated case-1 run of tests/conftest.py (6 records, 2 baselines)."""
    return copy_run(case1_run_dir, tmp_path_factory.mktemp("faults") / "tiny")


@pytest.fixture(scope="session")
def clean_set(tiny_run: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    """The bytes of a clean run of :func:`tiny_run` (default settings, no report)."""
    from rubexp.pipeline.process import process_run

    run = copy_run(tiny_run, tmp_path_factory.mktemp("clean") / "run")
    res = process_run(run)
    assert res.status == "processed" and res.ok, res.message
    return set_bytes(run / "results")


@pytest.fixture(scope="session")
def other_set(tiny_run: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run whose results were made with other settings (``clearance_tolerance=0.05``): an
    earlier set that a failed write must leave as it was."""
    from rubexp.pipeline.process import process_run

    run = copy_run(tiny_run, tmp_path_factory.mktemp("other") / "run")
    res = process_run(run, settings={"clearance_tolerance": 0.05})
    assert res.status == "processed" and res.ok, res.message
    return run


@pytest.fixture
def small_tmpfs(tmp_path: Path) -> Iterator[Path]:
    """A 2 MB tmpfs (root only; skipped where it cannot be mounted)."""
    if not sys.platform.startswith("linux") or os.geteuid() != 0:
        pytest.skip("mounting a small file system needs root on Linux")
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)],
                       capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode(errors='replace')}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)

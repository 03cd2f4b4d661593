"""Fixtures of the io tests (the sample records live in ``io_samples``)."""

from __future__ import annotations

from pathlib import Path

import pytest
from io_samples import make_run_dir


@pytest.fixture
def run_dir(tmp_path: Path) -> Path:
    """An empty run directory (rig.toml of case 1, records/, baseline/)."""
    return make_run_dir(tmp_path / "run")

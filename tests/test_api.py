"""The public API: every re-exported name resolves, and importing rubexp is light."""

from __future__ import annotations

import subprocess
import sys

import rubexp


def test_every_public_name_resolves() -> None:
    for name in rubexp.__all__:
        assert getattr(rubexp, name) is not None, name


def test_import_has_no_heavy_side_effects() -> None:
    code = ("import sys, rubexp; heavy = [m for m in ('numpy', 'scipy', 'matplotlib', 'h5py', "
            "'pandas', 'numba', 'dask') if m in sys.modules]; print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == ""

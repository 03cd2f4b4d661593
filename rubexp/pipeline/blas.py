"""One BLAS thread while rubexp processes, in every process: results do not depend on where.

A threaded BLAS splits a large product between its threads, and the split changes the last
bits of the sums: the eccentricity fit of the case-1 sample made in the calling process (BLAS
on every core) differed in the 13th digit from the same fit in a pool worker, which runs one
BLAS thread (so that N workers do not oversubscribe N cores; Dask's workers get one too). So
:func:`single_threaded_blas` holds the BLAS of this process at one thread while a record, the
eccentricity or a run's assembly is computed, and puts the count back afterwards: the results
of ``jobs=1``, of a local pool and of Dask are the same to the byte.

It talks to the BLAS libraries loaded in the process (OpenBLAS, including the ``scipy_``
builds that numpy and scipy wheels bundle, and MKL) through their thread-count functions, as
``threadpoolctl`` does; a BLAS it does not know is left as it is (it then is deterministic
only if it is single-threaded or splits work the same way whatever the count).
"""

from __future__ import annotations

import contextlib
import ctypes
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["single_threaded_blas"]

#: (set, get) thread-count functions, by library name pattern.
_API: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = (
    ("openblas", (("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
                  ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
                  ("openblas_set_num_threads64_", "openblas_get_num_threads64_"),
                  ("openblas_set_num_threads", "openblas_get_num_threads"))),
    ("mkl_rt", (("MKL_Set_Num_Threads", "MKL_Get_Max_Threads"),)),
)
_controls: dict[str, tuple[Any, Any] | None] = {}
#: The libraries found, and the number of imported modules when they were looked for: a
#: library is loaded by an import, so they are looked for again only after new imports
#: (reading the process's memory map takes milliseconds).
_found: dict[str, Any] = {"modules": -1, "controls": []}


def _loaded_libraries() -> list[str]:
    """Paths of the shared libraries mapped into this process (Linux; else none)."""
    if not sys.platform.startswith("linux"):
        return []
    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return []
    paths = set()
    for line in maps.splitlines():
        fields = line.split(None, 5)
        if len(fields) == 6 and ".so" in Path(fields[5].strip()).name:
            paths.add(fields[5].strip())
    return sorted(paths)


def _control(path: str) -> tuple[Any, Any] | None:
    if path in _controls:
        return _controls[path]
    found = None
    name = Path(path).name.lower()
    for pattern, pairs in _API:
        if pattern not in name:
            continue
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            break
        for set_name, get_name in pairs:
            setter, getter = getattr(lib, set_name, None), getattr(lib, get_name, None)
            if setter is not None and getter is not None:
                getter.restype = ctypes.c_int
                found = (setter, getter)
                break
        break
    _controls[path] = found
    return found


def _blas() -> list[tuple[Any, Any]]:
    if _found["modules"] != len(sys.modules):
        out = []
        for path in _loaded_libraries():
            c = _control(path)
            if c is not None:
                out.append(c)
        _found.update(modules=len(sys.modules), controls=out)
    return list(_found["controls"])


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Hold every known BLAS of this process at one thread inside the block."""
    controls = _blas()
    saved = [int(get()) for _, get in controls]
    for (setter, _), n in zip(controls, saved, strict=True):
        if n != 1:
            setter(1)
    try:
        yield
    finally:
        for (setter, _), n in zip(controls, saved, strict=True):
            if n != 1:
                setter(n)

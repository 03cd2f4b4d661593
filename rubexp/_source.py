"""A digest of rubexp's own source, for keys that must change whenever the code does.

rubexp is installed from its repository as often as from a release, and a checkout changes
its code without changing its version: results, per-record caches and figures keyed by the
version alone would outlive the code that made them.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

__all__ = ["source_digest"]


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """sha256 over every module of the installed rubexp (relative path and bytes), read once
    per process."""
    import rubexp

    h = hashlib.sha256(rubexp.__version__.encode())
    root = Path(rubexp.__file__).parent
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()

"""The model's own transitions of a rig (:mod:`rubexp.sim.model_transitions`), computed once per
rig fingerprint and kept beside the theory figures' cache (:mod:`rubexp.report.theory_cache`).

The fingerprint covers every parameter of the rig, the continuation settings and the source
of the code that decides the values and their keys (the simulator, the rig, the regime
labels, the measured rolling-line rule, the result type and the paper's transition keys), so
a changed model is never answered from an old entry. An
entry is JSON (``<cache>/model/<key>.json``) written atomically; one that cannot be read is
computed again. A cache that cannot be written is no error.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
from pathlib import Path
from typing import Any

from rubexp.atomic import read_json, write_json
from rubexp.report.theory_cache import cache_dir
from rubexp.rig import Rig

__all__ = ["model_key", "cached_model_transitions"]

#: The modules whose code decides the model's values (relative to the rubexp package).
_MODEL_CODE = ("sim", "rig.py", "record.py", "analysis/transitions.py", "theory/jeffcott.py",
               "theory/model.py", "theory/regimes.py")


@functools.lru_cache(maxsize=1)
def _code_digest() -> str:
    import rubexp

    root = Path(rubexp.__file__).parent
    h = hashlib.sha256()
    for part in _MODEL_CODE:
        p = root / part
        for path in sorted(p.rglob("*.py")) if p.is_dir() else [p]:
            h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()


def model_key(rig: Rig, settings: Any = None) -> str:
    """The fingerprint of ``rig``'s model transitions under ``settings`` (default settings
    when None)."""
    from dataclasses import asdict

    from rubexp.sim.continuation import ContinuationSettings

    s = settings or ContinuationSettings()
    params = {k: v for k, v in rig.to_dict().items() if k != "report"}  # no dynamics there
    blob = json.dumps({"rig": params, "settings": asdict(s), "code": _code_digest()},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def _path(key: str) -> Path | None:
    root = cache_dir()
    return None if root is None else root.parent / "model" / f"{key}.json"


_MEMORY: dict[str, dict[str, Any]] = {}


def cached_model_transitions(rig: Rig, settings: Any = None, *, jobs: int = 1
                             ) -> dict[str, Any]:
    """``model_transitions(rig, settings).to_dict()``, from the cache when there is a sound
    entry for this fingerprint (then ``"cached": True``)."""
    key = model_key(rig, settings)
    if key in _MEMORY:
        return dict(_MEMORY[key])
    path = _path(key)
    if path is not None:
        entry = read_json(path)
        if isinstance(entry, dict) and entry.get("key") == key and isinstance(
                entry.get("model"), dict):
            _MEMORY[key] = {**entry["model"], "cached": True}
            return dict(_MEMORY[key])
    from rubexp.sim.model_transitions import model_transitions

    d = model_transitions(rig, settings, jobs=jobs).to_dict()
    d["fingerprint"] = key
    if path is not None:
        with contextlib.suppress(OSError):
            path.parent.mkdir(parents=True, exist_ok=True)
            write_json(path, {"key": key, "model": d})
    _MEMORY[key] = {**d, "cached": False}
    return dict(_MEMORY[key])

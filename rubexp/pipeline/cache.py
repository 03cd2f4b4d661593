"""The per-record cache of products: data only (``.npz`` without pickles), validated on load.

Each processed record leaves ``results/cache/<record>.npz`` with its rows and per-window arrays
and the fingerprint they were made from. An entry is used only when it loads as plain data,
passes every check below and its fingerprint and outputs match; anything else (a truncated
file, a file from another run or another rubexp, a crafted file) is ignored and recomputed.
Loading never executes anything: ``numpy.load(..., allow_pickle=False)`` and JSON.

An array the worker packed (:class:`~rubexp.results.packed.PackedArray`: single precision,
shuffled, deflated, as ``results.h5`` stores it) is kept packed, its chunk's bytes as a
``uint8`` array and its dtype and shape in the entry's metadata: writing the entry costs the
process that assembles the results no unpacking, and reading it gives the same chunk back
(checked to unpack to its shape on load).

An entry is written to a temporary file (named with its writer, so that a dead writer's is
removed: :func:`rubexp.atomic.remove_leftovers`) and renamed onto its name, but not synced to
the disk: an entry that a power cut tore is refused on load like any other damaged one, and
the record is computed again. (Syncing every entry cost as much as computing the record.)
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import zipfile
import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rubexp.atomic import TMP_SUFFIX, writer_tag
from rubexp.pipeline.fingerprint import CACHE_VERSION
from rubexp.results.packed import PackedArray

__all__ = ["CacheEntry", "cache_path", "load_cache", "save_cache"]

CacheEntry = tuple[list[dict[str, Any]], dict[str, dict[str, np.ndarray | PackedArray]]]
_META = "meta"
_KEY = re.compile(r"^a/(?P<group>[^/]+/window_\d+)/(?P<name>[A-Za-z0-9_]+)$")
_ALLOWED_KINDS = "biufc"


def cache_path(cache_dir: Path, record_key: str) -> Path:
    """``cache_dir/<folder>__<record file>.npz`` for ``record_key`` (``records/<name>``)."""
    return cache_dir / (record_key.replace("/", "__") + ".npz")


def _scalar_ok(v: Any) -> bool:
    return v is None or isinstance(v, (str, bool, int)) or (
        isinstance(v, float) and (math.isfinite(v) or math.isnan(v) or math.isinf(v)))


def load_cache(path: Path, fingerprint: str, outputs: Sequence[str], record_name: str
               ) -> CacheEntry | None:
    """The cached rows and arrays of one record, or None when absent, broken or foreign.

    Parameters
    ----------
    path : Path
        The cache file.
    fingerprint : str
        The record's current fingerprint; the entry must have been made from it.
    outputs : sequence of str
        The record-level outputs wanted; the entry must hold exactly these.
    record_name : str
        The record's file name: every row and array group must belong to it.
    """
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z[_META][()]))
            arrays: dict[str, dict[str, np.ndarray | PackedArray]] = {}
            for key in z.files:
                if key == _META:
                    continue
                m = _KEY.match(key)
                if m is None or not m["group"].startswith(record_name + "/"):
                    return None
                a = z[key]
                if a.dtype.kind not in _ALLOWED_KINDS or a.ndim > 1:
                    return None
                arrays.setdefault(m["group"], {})[m["name"]] = a
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError, TypeError):
        return None
    if not isinstance(meta, dict) or not _repack(arrays, meta.get("packed", {})):
        return None
    if (meta.get("cache_version") != CACHE_VERSION or meta.get("fingerprint") != fingerprint
            or sorted(meta.get("outputs", [])) != sorted(outputs)):
        return None
    rows = meta.get("rows")
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        return None
    for r in rows:
        if r.get("record") != record_name or not all(
                isinstance(k, str) and _scalar_ok(v) for k, v in r.items()):
            return None
    if sorted(arrays) != sorted(meta.get("groups", [])):
        return None
    return rows, arrays


def save_cache(path: Path, fingerprint: str, outputs: Sequence[str],
               rows: Sequence[Mapping[str, Any]],
               arrays: Mapping[str, Mapping[str, np.ndarray | PackedArray]]) -> None:
    """Write one record's rows and arrays (atomically)."""
    packed: dict[str, list[Any]] = {}
    payload: dict[str, np.ndarray] = {}
    for group, named in arrays.items():
        for name, arr in named.items():
            key = f"a/{group}/{name}"
            if isinstance(arr, PackedArray):  # its chunk as it is (see the module notes)
                packed[key] = [arr.dtype, list(arr.shape)]
                payload[key] = np.frombuffer(arr.data, dtype=np.uint8)
            else:
                payload[key] = np.asarray(arr)
    meta = {"cache_version": CACHE_VERSION, "fingerprint": fingerprint,
            "outputs": sorted(outputs), "rows": [dict(r) for r in rows],
            "groups": sorted(arrays), "packed": packed}
    payload[_META] = np.asarray(json.dumps(meta, default=_plain))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{writer_tag()}{TMP_SUFFIX}")
    try:
        with open(tmp, "wb") as f:
            np.savez(f, **payload)  # type: ignore[arg-type]
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


#: The dtypes a packed array may have (:func:`~rubexp.results.packed.stored_dtype`).
_PACKED_DTYPES = ("<f4", "<c8")


def _repack(arrays: dict[str, dict[str, np.ndarray | PackedArray]], packed: Any) -> bool:
    """Turn the entries ``packed`` names (``{key: [dtype, shape]}``) back into
    :class:`PackedArray` in ``arrays``; False when one is not a sound chunk of its shape."""
    if not isinstance(packed, dict):
        return False
    for key, spec in packed.items():
        m = _KEY.match(str(key))
        if m is None or not isinstance(spec, list) or len(spec) != 2:
            return False
        dtype, shape = spec
        raw = arrays.get(m["group"], {}).get(m["name"])
        if (dtype not in _PACKED_DTYPES or not isinstance(shape, list)
                or not all(isinstance(n, int) and n >= 0 for n in shape)
                or not isinstance(raw, np.ndarray) or raw.dtype != np.uint8):
            return False
        arr = PackedArray(dtype, tuple(shape), raw.tobytes())
        try:
            if arr.unpack().shape != arr.shape:
                return False
        except (ValueError, zlib.error):
            return False
        arrays[m["group"]][m["name"]] = arr
    return True


def _plain(v: Any) -> Any:
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, (np.integer, np.floating)):
        return v.item()
    return str(v)

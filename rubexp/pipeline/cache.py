"""The per-record cache of products: data only (``.npz`` without pickles), validated on load.

Each processed record leaves ``results/cache/<record>.npz`` with its rows and per-window arrays
and the fingerprint they were made from. An entry is used only when it loads as plain data,
passes every check below and its fingerprint and outputs match; anything else (a truncated
file, a file from another run or another rubexp, a crafted file) is ignored and recomputed.
Loading never executes anything (``.npy`` members without pickles, and JSON), inflates no
member larger than the record can make (:class:`EntryLimit`, checked on the sizes the zip
and each member's header declare, before inflating it), and checks the entry's content hash
(over its JSON and every array), so that a hand-edited value is not trusted.

An entry is written to a temporary file (named with its writer, so that a dead writer's is
removed: :func:`rubexp.atomic.remove_leftovers`) and renamed onto its name, but not synced to
the disk: an entry that a power cut tore is refused on load like any other damaged one, and
the record is computed again. (Syncing every entry cost as much as computing the record.)
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import re
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rubexp.atomic import TMP_SUFFIX, writer_tag
from rubexp.pipeline.fingerprint import CACHE_VERSION
from rubexp.results.packed import PackedArray, unpack

__all__ = ["CacheEntry", "EntryLimit", "cache_path", "load_cache", "save_cache"]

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


@dataclass(frozen=True)
class EntryLimit:
    """The most a record's cache entry can hold, told by the record before any member of a
    cache file is inflated (a crafted member that inflates to gigabytes is refused unread).

    Attributes
    ----------
    array_bytes : int
        Bytes of one array: a window spans at most ``max(segment_s, window_s)`` of the
        record (and never more than the record), and its longest array (an orbit, or a
        spectrum zero-padded to at most twice the window) holds at most two values of 16
        bytes (complex128) per sample of it.
    groups : int
        Windows of the record: at most one per ``min(window_step_s, segment_s)``, and one
        more per segment.
    meta_bytes : int
        Bytes of the entry's JSON (its rows): 64 KiB a window.
    """

    array_bytes: int
    groups: int
    meta_bytes: int

    @classmethod
    def of(cls, n_samples: int, sample_rate_hz: float, settings: Any) -> EntryLimit:
        """The limit of a record of ``n_samples`` at ``sample_rate_hz`` under ``settings``."""
        fs = float(sample_rate_hz)
        span = min(n_samples, math.ceil(max(settings.segment_s, settings.window_s) * fs))
        step = max(1.0, min(settings.window_step_s, settings.segment_s) * fs)
        segments = math.ceil(n_samples / max(1.0, settings.segment_s * fs))
        groups = math.ceil(n_samples / step) + segments + 1
        return cls(array_bytes=2 * 16 * max(span, 1) + _NPY_HEADER,
                   groups=groups, meta_bytes=64 * 1024 * groups + (1 << 20))


#: Bytes of an ``.npy`` member's header (its magic, version and dict, padded).
_NPY_HEADER = 64 * 1024
#: Arrays a window may hold (spectra and orbits of rotor, stator and relative motion, the
#: contact's arrays: 14 today).
_ARRAYS_PER_WINDOW = 64


def _member_header(zf: zipfile.ZipFile, info: zipfile.ZipInfo) -> tuple[tuple[int, ...], Any]:
    """The shape and dtype an ``.npy`` member declares (its header only is read)."""
    with zf.open(info) as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, _fortran, dtype = np.lib.format.read_array_header_1_0(f)
        elif version in ((2, 0), (3, 0)):
            shape, _fortran, dtype = np.lib.format.read_array_header_2_0(f)
        else:
            raise ValueError(f"npy version {version}")
    return tuple(shape), dtype


def _read_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, limit_bytes: int,
                 kinds: str) -> np.ndarray | None:
    """A member's array when it declares (and inflates to) no more than ``limit_bytes`` of
    a dtype of ``kinds`` and at most one dimension, else None (nothing inflated)."""
    if info.file_size > limit_bytes + _NPY_HEADER:  # zipfile never yields more than this
        return None
    shape, dtype = _member_header(zf, info)
    if dtype.kind not in kinds or dtype.hasobject or len(shape) > 1 \
            or math.prod(shape) * dtype.itemsize > limit_bytes:
        return None
    with zf.open(info) as f:
        return np.lib.format.read_array(f, allow_pickle=False)  # type: ignore[no-any-return]


def _digest(meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> str:
    """sha256 over the entry's JSON (but its own digest) and every array (name, dtype,
    shape, bytes): a hand-edited value that kept its fingerprint is told by it."""
    h = hashlib.sha256(json.dumps({k: v for k, v in meta.items() if k != "content_sha256"},
                                  sort_keys=True, default=_plain).encode())
    for key in sorted(arrays):
        a = np.ascontiguousarray(arrays[key])
        h.update(f"\0{key}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def load_cache(path: Path, fingerprint: str, outputs: Sequence[str], record_name: str,
               limit: EntryLimit | None = None) -> CacheEntry | None:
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
    limit : EntryLimit, optional
        The most the record can make (:meth:`EntryLimit.of`): a member that declares more is
        refused before it is inflated. Default: what a one-hour record at 100 kHz can make.
    """
    if not path.is_file():
        return None
    limit = limit or _DEFAULT_LIMIT
    try:
        with zipfile.ZipFile(path) as zf:
            infos = {i.filename.removesuffix(".npy"): i for i in zf.infolist()}
            if _META not in infos or len(infos) > 1 + limit.groups * _ARRAYS_PER_WINDOW:
                return None
            m = _read_member(zf, infos[_META], limit.meta_bytes, "U")
            if m is None or m.ndim != 0:
                return None
            meta = json.loads(str(m[()]))
            if not _meta_ok(meta, fingerprint, outputs, record_name):
                return None  # checked before any array is inflated
            flat: dict[str, np.ndarray] = {}
            for key, info in infos.items():
                if key == _META:
                    continue
                km = _KEY.match(key)
                if km is None or not km["group"].startswith(record_name + "/"):
                    return None
                a = _read_member(zf, info, limit.array_bytes, _ALLOWED_KINDS)
                if a is None:
                    return None
                flat[key] = a
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError, TypeError):
        return None
    if meta.get("content_sha256") != _digest(meta, flat):
        return None
    arrays: dict[str, dict[str, np.ndarray | PackedArray]] = {}
    for key, a in flat.items():
        km = _KEY.match(key)
        assert km is not None
        arrays.setdefault(km["group"], {})[km["name"]] = a
    if sorted(arrays) != sorted(meta.get("groups", [])) or len(arrays) > limit.groups:
        return None
    return meta["rows"], arrays


def _meta_ok(meta: Any, fingerprint: str, outputs: Sequence[str], record_name: str) -> bool:
    """Whether an entry's JSON is of this cache, this fingerprint, these outputs and rows of
    this record only."""
    if not isinstance(meta, dict):
        return False
    if (meta.get("cache_version") != CACHE_VERSION or meta.get("fingerprint") != fingerprint
            or sorted(meta.get("outputs", [])) != sorted(outputs)):
        return False
    rows = meta.get("rows")
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        return False
    return all(r.get("record") == record_name and all(
        isinstance(k, str) and _scalar_ok(v) for k, v in r.items()) for r in rows)


def save_cache(path: Path, fingerprint: str, outputs: Sequence[str],
               rows: Sequence[Mapping[str, Any]],
               arrays: Mapping[str, Mapping[str, np.ndarray | PackedArray]]) -> None:
    """Write one record's rows and arrays (atomically), with their content hash."""
    meta: dict[str, Any] = {"cache_version": CACHE_VERSION, "fingerprint": fingerprint,
                            "outputs": sorted(outputs), "rows": [dict(r) for r in rows],
                            "groups": sorted(arrays)}
    meta = json.loads(json.dumps(meta, default=_plain))  # as it reads back
    flat = {f"a/{group}/{name}": unpack(arr)
            for group, named in arrays.items() for name, arr in named.items()}
    meta["content_sha256"] = _digest(meta, flat)
    payload: dict[str, np.ndarray] = {_META: np.asarray(json.dumps(meta)), **flat}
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


def _plain(v: Any) -> Any:
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, (np.integer, np.floating)):
        return v.item()
    return str(v)


#: The limit of an entry when the record is not told: a one-hour record at 100 kHz.
_DEFAULT_LIMIT = EntryLimit(array_bytes=2 * 16 * 60 * 100_000 + _NPY_HEADER,
                            groups=3600 + 62, meta_bytes=64 * 1024 * 3662 + (1 << 20))

"""Fingerprints of everything processing reads: the rig, the records, the baseline, the settings.

Results are fresh only while their fingerprint matches. The parts:

* the **rig**: every field of the parsed :class:`~rubexp.rig.Rig` (not the file's bytes, so a
  comment edit changes nothing, while any key that processing could read does);
* each **record**: the sha256 of its file and of every file beside it with the same stem (a
  CSV record's ``.toml`` metadata is part of it); symbolic links are followed, so the bytes
  hashed are the bytes read;
* the **baseline** set: names and contents of ``baseline/``;
* the **settings** hash, the **rubexp version** and a digest of rubexp's **code**.

A record's fingerprint (the key of its cached products) covers the record, the rig, the
baseline set, the settings, the version and the code; the run's covers all of its records
as well.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rubexp
from rubexp.rig import Rig

__all__ = ["CACHE_VERSION", "RunFingerprint", "rig_hash", "hash_inputs", "fingerprint_run"]

#: The per-record cache's layout. A change of code is in the fingerprint already
#: (:func:`rubexp._source.source_digest`): bump this only when the cache files change form.
CACHE_VERSION = 4
_FOLDERS = ("records", "baseline")


def _sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _canonical(obj: Any) -> bytes:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str).encode()


def rig_hash(rig: Rig) -> str:
    """sha256 of every field of the rig (its ``source`` path left out)."""
    fields = {f.name: getattr(rig, f.name) for f in dataclasses.fields(rig)
              if f.name != "source"}
    return _sha256_bytes(_canonical(fields))


def _file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
    except OSError as exc:  # unreadable (a broken link, no permission): read_run reports it
        return f"unreadable: {exc.strerror or exc}"
    return h.hexdigest()


def hash_inputs(run_dir: str | Path) -> dict[str, str]:
    """``{"records/<name>": sha256, "baseline/<name>": sha256}`` of every visible file.

    Hidden files and temporary files of an interrupted write are left out (``read_run``
    ignores them too); links are followed.
    """
    run = Path(run_dir)
    out: dict[str, str] = {}
    for sub in _FOLDERS:
        d = run / sub
        if not d.is_dir():
            continue
        for p in sorted(d.iterdir()):
            if p.name.startswith(".") or p.name.endswith(".tmp"):
                continue
            if p.is_dir():
                continue
            out[f"{sub}/{p.name}"] = _file_sha256(p)
    return out


def _stem(name: str) -> str:
    for suffix in (".truth.csv",):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name.rsplit(".", 1)[0] if "." in name else name


@dataclass(frozen=True)
class RunFingerprint:
    """The fingerprint of a run and of each of its records.

    Attributes
    ----------
    run : str
        sha256 over every part below.
    rig, baseline, settings : str
        Hashes of the parsed rig, the baseline set and the settings.
    version : str
        rubexp version.
    files : dict
        sha256 of each input file (``records/<name>``, ``baseline/<name>``).
    code : str
        Digest of rubexp's source (:func:`rubexp._source.source_digest`): a checkout whose
        code changed under the same version does not reuse what older code made.
    """

    run: str
    rig: str
    baseline: str
    settings: str
    version: str
    files: Mapping[str, str]
    code: str

    def record(self, key: str) -> str:
        """Fingerprint of record ``key`` (``records/<name>``): its file and the files sharing
        its stem, the rig, the baseline set, the settings, the version."""
        folder, name = key.split("/", 1)
        stem = _stem(name)
        own = {k: v for k, v in self.files.items()
               if k.startswith(folder + "/") and _stem(k.split("/", 1)[1]) == stem}
        return _sha256_bytes(_canonical({
            "cache": CACHE_VERSION, "version": self.version, "code": self.code,
            "rig": self.rig, "baseline": self.baseline, "settings": self.settings,
            "record": key, "files": own}))

    def parts(self) -> dict[str, str]:
        """The named parts (for provenance, and to say what changed)."""
        return {"rig": self.rig, "baseline": self.baseline, "settings": self.settings,
                "version": self.version, "code": self.code,
                "records": _sha256_bytes(_canonical({k: v for k, v in self.files.items()
                                                     if k.startswith("records/")}))}


def fingerprint_run(run_dir: str | Path, rig: Rig, settings_hash: str) -> RunFingerprint:
    """Hash the run's inputs (every record and baseline file) with its rig and settings."""
    files = hash_inputs(run_dir)
    baseline = _sha256_bytes(_canonical({k: v for k, v in files.items()
                                         if k.startswith("baseline/")}))
    rh = rig_hash(rig)
    from rubexp._source import source_digest

    version, code = rubexp.__version__, source_digest()
    run = _sha256_bytes(_canonical({"cache": CACHE_VERSION, "version": version, "code": code,
                                    "rig": rh, "settings": settings_hash, "files": files}))
    return RunFingerprint(run, rh, baseline, settings_hash, version, files, code)


def what_changed(old: Mapping[str, Any], new: Mapping[str, str]) -> str:
    """A short phrase naming the fingerprint parts that differ (``"rig, settings"``)."""
    changed = [k for k in ("version", "code", "rig", "settings", "records", "baseline")
               if old.get(k) != new.get(k)]
    return ", ".join(changed) if changed else "inputs"

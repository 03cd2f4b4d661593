"""Fingerprints of everything processing reads: the rig, the records, the baseline, the settings.

Results are fresh only while their fingerprint matches. The parts:

* the **rig**: every field of the parsed :class:`~rubexp.rig.Rig` (not the file's bytes, so a
  comment edit changes nothing, while any key that processing could read does);
* each **record**: the sha256 of its file and of every file beside it with the same stem (a
  CSV record's ``.toml`` metadata is part of it); symbolic links are followed, so the bytes
  hashed are the bytes read. Beside each hash, the file's **stamp** (device, inode, size,
  modification and change times, of the file the bytes were read from) is kept: a file whose
  stamp changed while it was hashed is hashed again, and one whose stamp is no longer the
  same once its record was processed (rewritten, or replaced by a rename) changed under the
  run (:meth:`RunFingerprint.changed`), so that its results are not kept;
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
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rubexp
from rubexp.rig import Rig

__all__ = ["CACHE_VERSION", "RunFingerprint", "rig_hash", "hash_inputs", "fingerprint_run",
           "FileStamp", "file_stamp", "hash_file"]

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


#: What tells one version of a file from another without reading it: device, inode, size,
#: modification and change time (ns). A rename onto the path gives another inode; a write in
#: place changes the change time, which no program can set back.
FileStamp = tuple[int, int, int, int, int]
#: Times a file that changes while it is hashed is hashed again before it is given up.
_HASH_ATTEMPTS = 3
#: The start of the "hash" of a file that kept changing while it was hashed.
CHANGING = "changing"


def file_stamp(st: os.stat_result) -> FileStamp:
    """The :data:`FileStamp` of a stat result."""
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


def hash_file(path: Path) -> tuple[str, FileStamp | None]:
    """The sha256 of a file's bytes and the stamp of the file they were read from.

    The stamp is taken of the open file before and after reading it and of the path after:
    when they differ (the file was written or replaced meanwhile) it is hashed again; after
    :data:`_HASH_ATTEMPTS` the "hash" says it kept changing, and the stamp is None.
    An unreadable file (a broken link, no permission) gives ``"unreadable: <why>"`` (and
    ``read_run`` reports it).
    """
    for _attempt in range(_HASH_ATTEMPTS):
        h = hashlib.sha256()
        try:
            with open(path, "rb") as f:
                before = file_stamp(os.fstat(f.fileno()))
                for chunk in iter(lambda: f.read(1 << 20), b""):
                    h.update(chunk)
                after = file_stamp(os.fstat(f.fileno()))
            now = file_stamp(os.stat(path))
        except OSError as exc:
            return f"unreadable: {exc.strerror or exc}", None
        if before == after == now:
            return h.hexdigest(), before
    return f"{CHANGING}: the file changed each time it was read", None


def hash_inputs(run_dir: str | Path) -> dict[str, str]:
    """``{"records/<name>": sha256, "baseline/<name>": sha256}`` of every visible file.

    Hidden files and temporary files of an interrupted write are left out (``read_run``
    ignores them too); links are followed.
    """
    return {k: v for k, (v, _stamp) in _hash_inputs(Path(run_dir)).items()}


def _hash_inputs(run: Path) -> dict[str, tuple[str, FileStamp | None]]:
    out: dict[str, tuple[str, FileStamp | None]] = {}
    for sub in _FOLDERS:
        d = run / sub
        if not d.is_dir():
            continue
        for p in sorted(d.iterdir()):
            if p.name.startswith(".") or p.name.endswith(".tmp"):
                continue
            if p.is_dir():
                continue
            out[f"{sub}/{p.name}"] = hash_file(p)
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
    run_dir : str
        The run directory the files are in.
    stamps : dict
        The :data:`FileStamp` of each file hashed (None: it could not be hashed whole).
    """

    run: str
    rig: str
    baseline: str
    settings: str
    version: str
    files: Mapping[str, str]
    code: str
    run_dir: str = ""
    stamps: Mapping[str, FileStamp | None] = dataclasses.field(default_factory=dict)

    def own_files(self, key: str) -> list[str]:
        """The keys of the files of record ``key`` (``records/<name>``): its own and those
        sharing its stem."""
        folder, name = key.split("/", 1)
        stem = _stem(name)
        return [k for k in self.files
                if k.startswith(folder + "/") and _stem(k.split("/", 1)[1]) == stem]

    def changed(self, keys: Iterable[str]) -> str | None:
        """Why the files ``keys`` may not be what was hashed (the first that is not), or
        None when each is still the file whose bytes were hashed.

        Checked once a record's reads are done: a file whose stamp is the same as when it
        was hashed was the same file, unwritten, all along, so the bytes read were the
        bytes hashed.
        """
        for key in keys:
            path = Path(self.run_dir) / key
            if key not in self.files:
                return f"{path}: appeared after the run's inputs were hashed"
            want = self.stamps.get(key)
            if want is None:
                return f"{path}: could not be hashed whole ({self.files[key]})"
            try:
                now: FileStamp | None = file_stamp(os.stat(path))
            except OSError:
                now = None
            if now != want:
                how = "removed" if now is None else (
                    "replaced by another file" if now[:2] != want[:2] else "rewritten")
                return (f"{path}: {how} while this run read it: its results were not kept "
                        "(run again once the file is written whole)")
        return None

    def without(self, keys: Iterable[str]) -> RunFingerprint:
        """This fingerprint with files ``keys`` marked as changed during the run: their
        entries name the hash no longer, so the provenance claims no bytes for them and the
        next run processes them again."""
        files = dict(self.files)
        for k in keys:
            if k in files and not files[k].startswith(CHANGING):
                files[k] = f"{CHANGING}: changed while the run read it (hashed {files[k]})"
        return _assemble(self.rig, self.settings, self.version, self.code, files,
                         self.run_dir, self.stamps)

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
    hashed = _hash_inputs(Path(run_dir))
    from rubexp._source import source_digest

    return _assemble(rig_hash(rig), settings_hash, rubexp.__version__, source_digest(),
                     {k: v for k, (v, _s) in hashed.items()}, str(run_dir),
                     {k: s for k, (_v, s) in hashed.items()})


def _assemble(rh: str, settings_hash: str, version: str, code: str, files: dict[str, str],
              run_dir: str, stamps: Mapping[str, FileStamp | None]) -> RunFingerprint:
    baseline = _sha256_bytes(_canonical({k: v for k, v in files.items()
                                         if k.startswith("baseline/")}))
    run = _sha256_bytes(_canonical({"cache": CACHE_VERSION, "version": version, "code": code,
                                    "rig": rh, "settings": settings_hash, "files": files}))
    return RunFingerprint(run, rh, baseline, settings_hash, version, files, code, run_dir,
                          dict(stamps))


def what_changed(old: Mapping[str, Any], new: Mapping[str, str]) -> str:
    """A short phrase naming the fingerprint parts that differ (``"rig, settings"``)."""
    changed = [k for k in ("version", "code", "rig", "settings", "records", "baseline")
               if old.get(k) != new.get(k)]
    return ", ".join(changed) if changed else "inputs"

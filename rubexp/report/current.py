"""Whether a run's report on disk is whole and current, decided from the files alone.

:func:`~rubexp.report.summary.report_staleness` recomputes each figure's key from the results
(their table included, so it needs pandas). :func:`report_current` is the check without it:
``manifest.json`` names the results set it was drawn from (:func:`results_id`), the
resolution and the code (:func:`code_id`), and ``make_report`` keeps no figure of other
inputs in a manifest it writes, so a manifest of these results, this resolution and this code
holds every figure's current key. Each figure the results allow must be there in each format
asked for, and every file must still have its recorded hash. True is certain; False means
"not shown here", and the full check decides. Imports neither matplotlib nor pandas.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from rubexp.atomic import file_digest, read_json
from rubexp.report.style import report_formats

__all__ = ["results_id", "code_id", "report_current", "drawable", "REPORT_DIR", "MANIFEST"]

REPORT_DIR = "report"
MANIFEST = "manifest.json"


def results_id(provenance: Mapping[str, Any]) -> str:
    """What a figure drawn from a results set depends on: its fingerprint and files (from
    its ``provenance.json``)."""
    blob = json.dumps({"fingerprint": provenance.get("fingerprint"),
                       "files": provenance.get("files")}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


@functools.lru_cache(maxsize=1)
def code_id() -> str:
    """A digest of rubexp's source (every module) and matplotlib's version: a figure or a
    cached theory page drawn by other code is never taken for a fresh one (a development
    checkout changes its code without changing its version)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        mpl = version("matplotlib")
    except PackageNotFoundError:  # pragma: no cover - matplotlib is a core dependency
        mpl = "?"
    from rubexp._source import source_digest

    return hashlib.sha256(f"{source_digest()} matplotlib {mpl}".encode()).hexdigest()


def drawable(outputs: Iterable[str]) -> tuple[str, ...]:
    """The figures that results of these outputs allow, in report order."""
    from rubexp.vocabulary import FIGURE_NEEDS

    have = set(outputs)
    return tuple(n for n, needs in FIGURE_NEEDS.items() if set(needs) <= have)


def report_current(out_dir: str | Path, provenance: Mapping[str, Any],
                   formats: Iterable[str] | None = None, *, dpi: float = 150.0) -> bool:
    """Whether the report in ``out_dir/report`` is whole and drawn from the results whose
    provenance is ``provenance``, at ``dpi``, by this code, with every figure in each of
    ``formats`` (default: :data:`~rubexp.report.style.DEFAULT_REPORT_FORMATS`)."""
    report_dir = Path(out_dir) / REPORT_DIR
    man = read_json(report_dir / MANIFEST)
    if not isinstance(man, Mapping) or man.get("results_id") != results_id(provenance):
        return False
    if man.get("dpi") != float(dpi) or man.get("code") != code_id():
        return False
    figures, files = man.get("figures"), man.get("files")
    if not isinstance(figures, Mapping) or not isinstance(files, Mapping):
        return False
    exts = report_formats(formats)
    for name in drawable(provenance.get("outputs", ())):
        entry = figures.get(name)
        if not isinstance(entry, Mapping) or not all(entry.get(ext) for ext in exts):
            return False
    for rel, want in files.items():
        p = report_dir / rel
        if not p.is_file() or file_digest(p) != want:
            return False
    return True

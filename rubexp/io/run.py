"""A run directory: the rig, its records, its stator-free baseline, and what failed to open.

:func:`read_run` opens every record lazily (metadata only) and never stops at a bad file: a
record that cannot be opened goes to :attr:`Run.failures` with its error, so the good records
are still processed. What it looks at in ``records/`` and ``baseline/``:

* files a reader claims by extension or content are records (``.h5``, ``.csv``, ``.mat``,
  ``.tdms``, or any extension whose content sniffs as a layout);
* a ``.toml`` beside a ``.csv`` of the same stem is that record's metadata, ``sidecar.toml``
  that of every CSV of the folder; another lone ``.toml`` is a failure (a CSV record missing
  its data);
* ``<stem>.truth.csv`` (the simulator's truth beside a CSV record), hidden files, temporary
  files of an interrupted write and folders are skipped; anything else (a README, a plot) is
  ignored;
* a symbolic link is followed wherever its target is (also outside the run directory); the
  record keeps the link's path as its ``source``. A link whose target is missing (or a loop
  of links) and whose name has a record extension is a failure, named as a broken link.

Records are sorted by ``nominal_speed_hz``; records without it come after, by file name.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from rubexp._validate import RecordError
from rubexp.io._common import FOLDER_SIDECAR
from rubexp.io.registry import detect, read
from rubexp.record import Record
from rubexp.rig import Rig, load_rig

__all__ = ["Run", "read_run", "record_files", "open_baseline"]


@dataclass(frozen=True, eq=False)
class Run:
    """An opened run directory.

    Attributes
    ----------
    path : Path
        The run directory.
    rig : Rig
        From ``rig.toml``.
    records : tuple of Record
        ``records/``, stator in place, sorted by nominal speed.
    baseline : tuple of Record
        ``baseline/`` (stator-free), sorted the same way; empty when the folder is absent.
    failures : tuple of (Path, RecordError)
        Files of either folder that could not be opened, with why.
    """

    path: Path
    rig: Rig
    records: tuple[Record, ...]
    baseline: tuple[Record, ...] = ()
    failures: tuple[tuple[Path, RecordError], ...] = ()

    def __iter__(self) -> Iterator[Record]:
        return iter(self.records)

    def __len__(self) -> int:
        return len(self.records)


def _sort_key(rec: Record) -> tuple[int, float, str]:
    speed = rec.nominal_speed_hz
    return (0, speed, rec.source) if speed is not None else (1, 0.0, rec.source)


def _is_broken_link(p: Path) -> bool:
    return p.is_symlink() and not p.exists()


def record_files(folder: Path) -> list[Path]:
    """The files of ``folder`` that :func:`read_run` treats as records (see the module)."""
    try:
        entries = sorted(Path(folder).iterdir())
    except OSError as exc:
        raise RecordError(f"cannot list the folder: {exc.strerror or exc}", source=folder,
                          field="folder", expected="a readable folder of records") from exc
    out = []
    for p in entries:
        name = p.name
        if name.startswith(".") or name.endswith((".tmp", ".truth.csv")):
            continue
        broken = _is_broken_link(p)  # listed by its name: reading it names the broken link
        if not broken and not p.is_file():
            continue
        if p.suffix.lower() == ".toml":
            if name == FOLDER_SIDECAR:  # the metadata of every CSV of the folder
                continue
            if not p.with_suffix(".csv").is_file() and not p.with_suffix(".CSV").is_file():
                out.append(p)  # a sidecar without its data: reported as a failure
            continue
        if detect(p) is not None:  # by content, or by extension (an empty .h5 is a failure)
            out.append(p)
    return out


def _open_folder(folder: Path, rig: Rig | None = None
                 ) -> tuple[list[Record], list[tuple[Path, RecordError]]]:
    records: list[Record] = []
    failures: list[tuple[Path, RecordError]] = []
    for p in record_files(folder):
        try:
            if p.suffix.lower() == ".toml" and not _is_broken_link(p):
                raise RecordError("metadata file without its .csv", source=p, field="file",
                                  expected=f"{p.with_suffix('.csv').name} beside it")
            # a broken link: check_file names it
            records.append(read(p) if rig is None or not rig.sensors else
                           read(p, sensors=rig.sensors, rig_source=rig.source or "rig.toml"))
        except RecordError as exc:
            failures.append((p, exc))
    records.sort(key=_sort_key)
    return records, failures


def open_baseline(run_dir: str | Path, rig: Rig | None = None
                  ) -> tuple[tuple[Record, ...], tuple[tuple[Path, RecordError], ...]]:
    """The run's ``baseline/`` records (sorted as :func:`read_run` sorts them) and the files
    of it that failed to open; both empty when the folder is absent. ``rig``'s sensor tables
    say how CSV records store their channels."""
    folder = Path(run_dir) / "baseline"
    if not folder.is_dir():
        return (), ()
    records, failures = _open_folder(folder, rig)
    return tuple(records), tuple(failures)


def read_run(run_dir: str | Path, *, baseline: tuple[tuple[Record, ...], tuple[
        tuple[Path, RecordError], ...]] | None = None) -> Run:
    """Open a run directory lazily.

    Parameters
    ----------
    run_dir : str or Path
        Holds ``rig.toml``, ``records/`` and optionally ``baseline/``.
    baseline : (records, failures), optional
        The baseline as :func:`open_baseline` opened it already (default: opened here).

    Returns
    -------
    Run
        Rig, records and baseline sorted by nominal speed, and the files that failed.

    Raises
    ------
    RecordError
        When ``run_dir`` or its ``records/`` folder is missing.
    RigError
        When ``rig.toml`` is missing or bad.
    """
    path = Path(run_dir)
    if not path.is_dir():
        raise RecordError("no such run directory", source=path, field="run_dir",
                          expected="a folder with rig.toml and records/")
    rig = load_rig(path / "rig.toml")
    rec_dir = path / "records"
    if not rec_dir.is_dir():
        raise RecordError("missing folder", source=path, field="records/",
                          expected="a records/ folder with one record per file")
    records, failures = _open_folder(rec_dir, rig)
    base, base_failures = open_baseline(path, rig) if baseline is None else baseline
    return Run(path=path, rig=rig, records=tuple(records), baseline=tuple(base),
               failures=(*failures, *base_failures))

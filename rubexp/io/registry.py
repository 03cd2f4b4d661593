"""The registry of record layouts: ``read`` and ``write`` choose a reader by extension and content.

Each layout is one module exposing ``sniff(path) -> bool`` (a cheap look at the first bytes),
``read(path) -> Record`` (metadata only, samples on demand) and optionally
``write(record, path)``. The built-in layouts are imported only when first used, so importing
:mod:`rubexp.io` does not import h5py or scipy.io.

Detection rule for :func:`read` without ``format``:

1. the file must exist and not be empty;
2. a reader registered for the file's extension whose ``sniff`` accepts the content wins;
3. otherwise any reader whose ``sniff`` accepts the content (a ``.h5`` that is really MAT
   v7.3, a ``.dat`` that is HDF5);
4. otherwise the extension's reader reads it and gives its own, specific error;
5. otherwise the file is refused as an unknown layout.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from rubexp._validate import RecordError, RubexpError, SettingsError
from rubexp.io._common import check_file, using_sensors
from rubexp.record import Record
from rubexp.sensors import SensorMap

__all__ = ["Layout", "register_reader", "registered", "detect", "read", "write", "layout",
           "UNEXPECTED"]

#: Start of the message of a reader failure that no reader check anticipated (the last line of
#: defence in :func:`read`: the file is still named, but the reader deserves a precise check).
UNEXPECTED = "unexpected failure of the reader"

Sniff = Callable[[Path], bool]
Reader = Callable[[Path], Record]
Writer = Callable[[Record, Path], None]


@dataclass(frozen=True)
class Layout:
    """A registered record layout.

    Attributes
    ----------
    name : str
        Layout name (``format=`` of :func:`read` / :func:`write`).
    extensions : tuple of str
        Lower-case file extensions with the dot (``".h5"``).
    module : str or None
        Module that provides ``sniff``/``read``/``write`` (built-ins, imported lazily).
    sniff, reader, writer : callables or None
        Given directly by :func:`register_reader` for third-party layouts.
    """

    name: str
    extensions: tuple[str, ...]
    module: str | None = None
    sniff: Sniff | None = None
    reader: Reader | None = None
    writer: Writer | None = None

    def _get(self, attr: str) -> Callable | None:
        given = {"sniff": self.sniff, "read": self.reader, "write": self.writer}[attr]
        if given is not None or self.module is None:
            return given
        return getattr(importlib.import_module(self.module), attr, None)

    def does_sniff(self, path: Path) -> bool:
        """Whether the layout recognises the file's content (never raises)."""
        fn = self._get("sniff")
        if fn is None:
            return False
        try:
            return bool(fn(path))
        except Exception:  # a sniffer is a guess: an unreadable file is "not mine"
            return False

    def read(self, path: Path, sensors: SensorMap | None = None,
             rig_source: str = "rig.toml") -> Record:
        """Open ``path`` with this layout; ``sensors`` (rig.toml's column names, units and
        sensitivities) go to a reader that takes them (the CSV layout's)."""
        fn = self._get("read")
        if fn is None:
            raise SettingsError(f"layout {self.name!r} cannot be read", field="format")
        if sensors and "sensors" in inspect.signature(fn).parameters:
            return fn(path, sensors=sensors, rig_source=rig_source)
        with using_sensors(sensors, rig_source):  # rig.toml's units and sensitivities
            return fn(path)

    def write(self, record: Record, path: Path) -> None:
        """Write ``record`` to ``path`` with this layout."""
        fn = self._get("write")
        if fn is None:
            raise SettingsError(f"layout {self.name!r} has no writer", field="format")
        fn(record, path)


_LAYOUTS: dict[str, Layout] = {
    "hdf5": Layout("hdf5", (".h5", ".hdf5", ".hdf"), "rubexp.io.hdf5"),
    "csv": Layout("csv", (".csv",), "rubexp.io.csv"),
    "mat": Layout("mat", (".mat",), "rubexp.io.mat"),
    "mat73": Layout("mat73", (), "rubexp.io.mat73"),
    "tdms": Layout("tdms", (".tdms",), "rubexp.io.tdms"),
}


def register_reader(
    name: str,
    *,
    extensions: tuple[str, ...] | list[str],
    sniff: Sniff,
    read: Reader,
    write: Writer | None = None,
) -> Layout:
    """Register (or replace) a record layout.

    Parameters
    ----------
    name : str
        Layout name, used as ``format=``.
    extensions : sequence of str
        File extensions it owns, e.g. ``[".dat"]``.
    sniff : callable
        ``sniff(path) -> bool``: whether the content is of this layout (cheap, no raising).
    read : callable
        ``read(path) -> Record``, lazy, raising :class:`RecordError` on bad input.
    write : callable, optional
        ``write(record, path) -> None``, writing atomically.
    """
    exts = tuple(e.lower() if e.startswith(".") else "." + e.lower() for e in extensions)
    lay = Layout(name, exts, None, sniff, read, write)
    _LAYOUTS[name] = lay
    return lay


def registered() -> tuple[str, ...]:
    """Names of the registered layouts."""
    return tuple(_LAYOUTS)


def layout(name: str) -> Layout:
    """The layout called ``name`` (SettingsError when unknown)."""
    if name not in _LAYOUTS:
        raise SettingsError(f"unknown layout {name!r}", field="format",
                            expected="one of " + ", ".join(_LAYOUTS))
    return _LAYOUTS[name]


def _by_extension(path: Path) -> list[Layout]:
    ext = path.suffix.lower()
    return [lay for lay in _LAYOUTS.values() if ext in lay.extensions]


def detect(path: str | Path) -> Layout | None:
    """The layout that would read ``path`` (see the module's rule), or None when none fits."""
    path = Path(path)
    by_ext = _by_extension(path)
    for lay in by_ext:
        if lay.does_sniff(path):
            return lay
    for lay in _LAYOUTS.values():
        if lay not in by_ext and lay.does_sniff(path):
            return lay
    return by_ext[0] if by_ext else None


def read(path: str | Path, *, format: str | None = None, sensors: SensorMap | None = None,
         rig_source: str = "rig.toml") -> Record:
    """Open a record lazily: metadata now, samples when ``raw``/``data``/``si`` ask.

    Parameters
    ----------
    path : str or Path
        The record file (for CSV the ``.csv``; its ``.toml`` is found beside it).
    format : str, optional
        Force a layout (``"hdf5"``, ``"csv"``, ``"mat"``, ``"tdms"`` or a registered one)
        instead of detecting it.
    sensors : SensorMap, optional
        How the lab's DAQ stores the channels (:attr:`rubexp.rig.Rig.sensors`: column names,
        units, sensitivities), for the layouts that name channels freely (CSV).
    rig_source : str
        The rig file those come from, named in messages.

    Returns
    -------
    Record
        Validated metadata over a backend that re-opens the file on each read.

    Raises
    ------
    RecordError
        When the file is missing, empty, of no known layout, or breaks the layout; the
        message names the file and the field. A failure inside a reader that none of its
        checks anticipated is still a RecordError naming the file (its message starts with
        :data:`UNEXPECTED` and keeps the cause), so one bad file never stops a run.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> from rubexp import io
    >>> from rubexp.record import Record
    >>> n = 1000
    >>> rec = Record.from_arrays({"prox_x": np.zeros(n), "prox_y": np.zeros(n),
    ...                           "gear": np.zeros(n)}, {"prox_x": "mm", "prox_y": "mm",
    ...                           "gear": "V"}, 2000.0, stator_present=False)
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "r.h5"
    >>> _ = io.write(rec, path)
    >>> back = io.read(path)                 # metadata only: no samples read yet
    >>> back.format, back.sample_rate_hz, back.n_samples, back.channels["prox_x"].units
    ('hdf5', 2000.0, 1000, 'mm')
    >>> io.read(path.with_name("missing.h5"))
    Traceback (most recent call last):
    ...
    rubexp._validate.RecordError: .../missing.h5: file: no such file
    """
    path = Path(path)
    check_file(path)
    if format is not None:
        lay = layout(format)
    else:
        found = detect(path)
        if found is None:
            exts = sorted({e for lay_ in _LAYOUTS.values() for e in lay_.extensions})
            raise RecordError("unknown record layout (neither the extension nor the content "
                              "matches a reader)", source=path, field="file",
                              expected="one of " + ", ".join(exts))
        lay = found
    try:
        return lay.read(path, sensors, rig_source)
    except RubexpError:
        raise
    except Exception as exc:  # one bad file must never stop a run: name it, keep the cause
        raise RecordError(f"{UNEXPECTED} ({lay.name}): {type(exc).__name__}: {exc}",
                          source=path, field="file",
                          expected=f"a valid {lay.name} record") from exc


def write(record: Record, path: str | Path, *, format: str | None = None) -> Path:
    """Write ``record`` atomically in the layout its extension (or ``format``) names.

    Stored values are written as they are (integer counts stay integers) with their units,
    scale and offset, the root attributes including ``record.extra``, and ``record.truth()``
    when present. ``.csv`` also writes the ``.toml`` of the same stem; ``format="mat73"``
    writes MAT v7.3 (HDF5) instead of v5.

    Returns
    -------
    Path
        The path written.
    """
    path = Path(path)
    if format is None:
        by_ext = [lay for lay in _by_extension(path) if lay._get("write") is not None]
        if not by_ext:
            raise SettingsError(f"no writer for extension {path.suffix!r}", source=path,
                                field="path", expected=".h5, .csv or .mat")
        lay = by_ext[0]
    else:
        lay = layout(format)
    lay.write(record, path)
    return path

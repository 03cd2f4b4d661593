"""Every mistake of a run's set-up at once, before any record is read.

:func:`check_run` reads ``rig.toml`` and the folders' ``sidecar.toml`` (the files that describe
every record of a run) and reports every problem they hold together, one line each, with "did
you mean" for a key near a known one. It reads no record and imports nothing heavy, so that a
typo costs a fraction of a second rather than the start of a whole run. A problem of one
record's own files is that record's failure when the run is opened (one bad record never stops
a run).
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from rubexp._validate import (
    RecordError,
    RigError,
    RubexpError,
    check_number,
    combine_errors,
    did_you_mean,
)
from rubexp.io._names import FOLDER_SIDECAR, ROOT_KEYS
from rubexp.rig import Rig, load_rig
from rubexp.sensors import (
    CHANNELS,
    EXAMPLE_SENSITIVITY,
    VOLT_UNITS,
    SensorMap,
    accepted_units,
    channel_kind,
    unit_factor,
)

__all__ = ["check_run", "sidecar_problems", "SIDECAR_TABLES"]

#: The tables of a CSV sidecar with a meaning (any other key or table is kept as an extra).
SIDECAR_TABLES: dict[str, str] = {
    "units": "the units each channel is stored in (prox_x = \"mm\"; see the units below)",
    "scale": "physical = stored * scale + offset, per channel (default 1)",
    "offset": "physical = stored * scale + offset, per channel (default 0)",
    "dtype": "the stored dtype per channel (written by rubexp, optional)",
    "truth": "a simulator's scalar truth (written by rubexp, optional)",
}


def sidecar_problems(meta: dict[str, Any], source: str | Path,
                     sensors: SensorMap | None = None) -> list[RubexpError]:
    """Every problem of a CSV sidecar's metadata (a folder's, a record's, or both merged).

    Checks the format's keys (types and ranges), the channel tables' names and values, a
    volt channel's sensitivity in ``sensors``, and an unknown key that is a near miss of a
    format key the file lacks (``sample_rate = 4800``: did you mean ``sample_rate_hz``?).
    """
    src = str(source)
    out: list[RubexpError] = []

    def bad(field: str, problem: str, expected: str | None = None) -> None:
        out.append(RecordError(problem, source=src, field=field, expected=expected))

    sensors = sensors or SensorMap()
    for key in meta:
        if key in ROOT_KEYS or key in SIDECAR_TABLES:
            continue
        near = did_you_mean(key, [k for k in (*ROOT_KEYS, *SIDECAR_TABLES) if k not in meta])
        if near:
            bad(key, "unknown key" + near, "one of " + ", ".join(ROOT_KEYS + tuple(
                f"[{t}]" for t in SIDECAR_TABLES)))
    if "sample_rate_hz" in meta:
        try:
            check_number(meta["sample_rate_hz"], "sample_rate_hz", source=src,
                         error=RecordError, positive=True)
        except RecordError as exc:
            out.append(exc)
    if "stator_present" in meta and meta["stator_present"] not in (True, False, "true",
                                                                   "false"):
        bad("stator_present", f"got {meta['stator_present']!r}", "a bool (true/false or 1/0)")
    for table in ("units", "scale", "offset"):
        tab = meta.get(table)
        if tab is None:
            continue
        if not isinstance(tab, dict):
            bad(table, f"is a {type(tab).__name__}", f"a [{table}] table")
            continue
        for ch, value in tab.items():
            field = f"channels/{ch}.{table}"
            if ch not in CHANNELS:
                bad(f"{table}.{ch}", "unknown channel" + did_you_mean(ch, CHANNELS),
                    "one of " + ", ".join(CHANNELS))
                continue
            if table != "units":
                try:
                    v = check_number(value, field, source=src, error=RecordError)
                    if table == "scale" and v == 0:
                        bad(field, "must not be 0")
                except RecordError as exc:
                    out.append(exc)
                continue
            kind = channel_kind(ch)
            u = value.strip() if isinstance(value, str) else None
            if u is None:
                bad(field, f"got {type(value).__name__} {value!r}", "text such as \"mm\"")
            elif kind != "voltage" and u in VOLT_UNITS:
                if sensors.spec(ch).sensitivity is None:
                    bad(field, f"{ch} is stored in {u} but has no sensitivity",
                        f"[sensitivity] {ch} = \"{EXAMPLE_SENSITIVITY[kind]}\" in rig.toml "
                        "(your transducer's)")
            elif unit_factor(kind, u) is None:
                bad(field, f"invalid units {value!r} for a {kind}"
                    + did_you_mean(u, accepted_units(kind)),
                    "one of " + ", ".join(accepted_units(kind)))
    return out


def _sidecar(path: Path, sensors: SensorMap) -> list[RubexpError]:
    try:
        meta = tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        return [RecordError(f"not valid TOML: {exc}", source=path, field="file")]
    except OSError as exc:
        return [RecordError(f"cannot read: {exc.strerror or exc}", source=path, field="file")]
    return sidecar_problems(meta, path, sensors)


def check_run(run_dir: str | Path) -> Rig:
    """The run's rig, once ``rig.toml`` and the folders' sidecars hold no mistake.

    Raises
    ------
    RubexpError
        Every problem found, together (:func:`rubexp._validate.combine_errors`: one line
        each): a missing run directory or ``records/`` folder, each error of ``rig.toml``,
        each of ``records/sidecar.toml`` and ``baseline/sidecar.toml``.
    """
    path = Path(run_dir)
    if not path.is_dir():
        raise RecordError("no such run directory", source=path, field="run_dir",
                          expected="a folder with rig.toml and records/")
    errors: list[RubexpError] = []
    rig: Rig | None = None
    try:
        rig = load_rig(path / "rig.toml")
    except RigError as exc:
        errors.extend(exc.errors or (exc,))
    if not (path / "records").is_dir():
        errors.append(RecordError("missing folder", source=path, field="records/",
                                  expected="a records/ folder with one record per file"))
    sensors = rig.sensors if rig is not None else SensorMap()
    for folder in ("records", "baseline"):
        side = path / folder / FOLDER_SIDECAR
        if side.is_file():
            errors.extend(_sidecar(side, sensors))
    if errors:
        raise combine_errors(errors)
    assert rig is not None
    return rig

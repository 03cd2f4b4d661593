"""The format guide (``docs/formats.md``) and the ``rig.toml`` template of ``rubexp init``,
both generated from the code's own tables, so that neither can drift from what is read.

``python -m rubexp.io.guide > docs/formats.md`` regenerates the guide; a test checks that the
checked-in one equals :func:`format_guide`.
"""

from __future__ import annotations

from typing import Any

from rubexp.io._names import FOLDER_SIDECAR, ROOT_KEY_MEANING, ROOT_KEYS
from rubexp.io.preflight import SIDECAR_TABLES
from rubexp.rig import Rig, rig_keys
from rubexp.sensors import (
    CHANNEL_MEANING,
    CHANNELS,
    EXAMPLE_SENSITIVITY,
    SENSOR_TABLES,
    UNIT_ALIASES,
    UNIT_NAMES,
    channel_kind,
    si_factor,
)

__all__ = ["format_guide", "rig_template", "SIDECAR_TEMPLATE"]

_UNIT_OF_SUFFIX = {"_kg": "kg", "_hz": "Hz", "_mm": "mm"}


def _unit(key: str) -> str:
    return next((u for s, u in _UNIT_OF_SUFFIX.items() if key.endswith(s)), "-")


def _range(low: float | None, high: float | None) -> str:
    return "text" if low is None else f"{low:g} to {high:g}"


def _rig_table() -> list[str]:
    rows = ["| key | required | unit | accepted | meaning |", "|---|---|---|---|---|",
            "| `name` | yes | - | text | the rig's name, used in reports |"]
    for k in rig_keys():
        accepted = _range(k.low, k.high) if k.key != "spin" else '`"x_to_y"`, `"y_to_x"`'
        rows.append(f"| `{k.table}.{k.key}` | {'yes' if k.required else 'no'} | "
                    f"{_unit(k.key)} | {accepted} | {k.doc} |")
    return rows


def _units_table() -> list[str]:
    rows = ["| channel | measures | record-format units | also read |", "|---|---|---|---|"]
    for c in CHANNELS:
        kind = channel_kind(c)
        also = [f"`{a}`" for a in UNIT_ALIASES[kind]]
        if kind != "voltage":
            also.append(f'`V`/`mV` with a sensitivity (`"{EXAMPLE_SENSITIVITY[kind]}"`)')
        rows.append(f"| `{c}` | {CHANNEL_MEANING[c]} | "
                    + ", ".join(f"`{u}`" for u in UNIT_NAMES[kind]) + " | "
                    + ", ".join(also) + " |")
    return rows


EXAMPLE_RIG_TABLES = """\
[channels]           # your DAQ's column names (CSV records)
time_s = "Time"
prox_x = "DX1"
prox_y = "DY1"
acc_x = "AX"
acc_y = "AY"
gear = "TACH"

[units]              # what your files store, for files that do not say
prox_x = "um"
prox_y = "mils"
acc_x = "V"          # volts: needs the sensitivity below
acc_y = "g"
gear = "V"

[sensitivity]        # transducer sensitivity of the channels stored in volts
acc_x = "100 mV/g"
"""


def format_guide() -> str:
    """The text of ``docs/formats.md``."""
    root = ["| key | meaning |", "|---|---|"] + [
        f"| `{k}` | {ROOT_KEY_MEANING[k]} |" for k in ROOT_KEYS]
    side = ["| table | meaning |", "|---|---|"] + [
        f"| `[{t}]` | {m} |" for t, m in SIDECAR_TABLES.items()]
    sensors = ["| table | meaning |", "|---|---|"] + [
        f"| `[{t}]` | {m} |" for t, m in SENSOR_TABLES.items()]
    parts: list[Any] = [
        "# rubexp input formats",
        "",
        "Generated from rubexp's own tables by `python -m rubexp.io.guide` (do not edit; a "
        "test checks it). `rubexp init RUN_DIR` writes a commented `rig.toml` to start from. "
        "Every mistake of `rig.toml` and of the folders' `sidecar.toml` is listed at once "
        "before any record is read; a record that cannot be read fails alone, naming the "
        "file, the field and what was expected.",
        "",
        "## Run directory",
        "",
        "    RUN_DIR/",
        "      rig.toml          required: the rig and its sensors",
        "      records/          required: one record per file, stator in place",
        "      baseline/         optional: stator-free records (rotor eccentricity)",
        "",
        "A record is an HDF5 file (`.h5`), a CSV file with its metadata (`.csv` + `.toml`, "
        f"or one `{FOLDER_SIDECAR}` for the whole folder) or a MATLAB file (`.mat`, v5 or "
        "v7.3). A record needs both proximeters, `prox_x` and `prox_y`. Without `gear` the "
        "speed comes from the orbit's 1X (or `nominal_speed_hz`), with a warning; with one "
        "accelerometer the stator's other axis is rebuilt from the rotor orbit "
        "(`flag_one_accelerometer`, confidence at most 0.5).",
        "",
        "## rig.toml",
        "",
        *_rig_table(),
        "",
        "Unknown keys are errors (with the closest known key suggested): the units are part "
        "of the key's name. The sensor tables, all optional, describe a DAQ that names or "
        "scales the channels its own way:",
        "",
        *sensors,
        "",
        "```toml",
        EXAMPLE_RIG_TABLES.rstrip(),
        "```",
        "",
        "A sensitivity reads `<number> V/<unit>` or `<number> mV/<unit>` with a unit of the "
        'channel\'s kind (`"200 mV/mil"`, `"7.87 V/mm"`, `"100 mV/g"`). A channel stored in '
        "volts without one is an error naming the key to add. Volts stored under a physical "
        "unit (a sidecar's `prox_x = \"mm\"` on a DAQ's volts, no `[scale]`) pass every format "
        "check; the processing then measures each sensor pair's factor from the physics "
        "(windows rolling on the bore, found by their whirl at -(a/C) Omega, have the "
        "clearance circle as relative orbit) and, beyond a factor 2, the run's first warning "
        "names the pair, the factor and the key to add (`run.json` `sensor_scale`).",
        "",
        "## Channels and units",
        "",
        *_units_table(),
        "",
        f"1 mil = 25.4 um (the international inch); 1 g = {si_factor('g'):g} m/s^2 (standard "
        "gravity). "
        "For every channel, physical = stored * scale + offset in its units.",
        "",
        "## Root attributes (every layout)",
        "",
        *root,
        "",
        "Any other key is kept as an extra attribute of the record (for instance "
        "`sweep_direction`).",
        "",
        "## HDF5 record (.h5)",
        "",
        "    /                 attrs: rubexp_format = \"record\", format_version = 1,",
        "                             sample_rate_hz = 4800.0, stator_present = true,",
        "                             nominal_speed_hz = 10.0",
        "    /channels/prox_x  float64 or integer counts, attrs: units = \"mm\", scale, offset",
        "    /channels/prox_y  (the same)",
        "    /channels/acc_x   attrs: units = \"g\"",
        "    /channels/acc_y   attrs: units = \"g\"",
        "    /channels/gear    attrs: units = \"V\"",
        "",
        "One dimension, all channels the same length; `scale` (default 1) and `offset` "
        "(default 0) are optional. Other groups (a simulator's `/truth`) are ignored.",
        "",
        "## CSV record (.csv + .toml)",
        "",
        "The CSV has a header row, one row per sample at uniform time steps (within a quarter "
        "step of `time_s[0] + k / sample_rate_hz`); columns other than the time and the "
        "channels are ignored:",
        "",
        "    time_s,prox_x,prox_y,acc_x,acc_y,gear",
        "    0.0,0.0123,-0.0456,0.012,-0.034,0.1",
        "    0.000208333,0.0125,-0.0449,0.011,-0.036,4.9",
        "",
        "Its metadata, `r010.toml` beside `r010.csv`:",
        "",
        "```toml",
        "sample_rate_hz = 4800.0",
        "stator_present = true",
        "nominal_speed_hz = 10.0",
        "[units]",
        'prox_x = "mm"',
        'prox_y = "mm"',
        'acc_x = "g"',
        'acc_y = "g"',
        'gear = "V"',
        "[scale]              # optional",
        "prox_x = 1.0",
        "```",
        "",
        *side,
        "",
        f"One `{FOLDER_SIDECAR}` in the folder holds what every CSV of it shares; a record's "
        "own `.toml` (optional then) overrides it key by key, tables merged. A DAQ's own files "
        "need no conversion: with rig.toml's sensor tables above and",
        "",
        "    records/sidecar.toml:   sample_rate_hz = 4800.0",
        "    records/r010.toml:      nominal_speed_hz = 10.0      (optional)",
        "    records/r010.csv:       Time,DX1,DY1,AX,AY,TACH",
        "",
        "the run processes as if written in the record format (`stator_present` defaults to "
        "true in `records/`, false in `baseline/`).",
        "",
        "## MATLAB record (.mat, v5 or v7.3)",
        "",
        "Variables named as the channels (vectors), scalars `sample_rate_hz` and "
        "`stator_present`, optional `nominal_speed_hz`; the units as char variables "
        "`units_prox_x`, ... or a struct `units` with a field per channel; optional "
        "`scale_<channel>` / `offset_<channel>` scalars or structs `scale` / `offset`.",
        "",
    ]
    return "\n".join(parts)


def _toml_value(v: Any) -> str:
    from rubexp._toml import dumps_toml

    return dumps_toml({"x": v}).split("=", 1)[1].strip()


def rig_template(rig: Rig | None = None) -> str:
    """A commented ``rig.toml``: every key with its unit, range and meaning.

    Without ``rig`` the keys are commented out with the paper's case-1 values as examples,
    so that loading it lists every required key still to fill in (a template never passes
    for a real rig); with ``rig`` its values are filled in.
    """
    from rubexp.rig import bundled_rig

    example = bundled_rig("choi1994-case1").to_dict()
    values = rig.to_dict() if rig is not None else {}
    lines = ["# rig.toml: the rig and its sensors (docs/formats.md lists every key).",
             "# Units are part of each key's name. " + (
                 "Uncomment each key and give your rig's value:" if rig is None else ""),
             "# `rubexp process RUN_DIR` lists whatever is still missing or wrong.", ""]
    name = values.get("name")
    lines.append(f"name = {_toml_value(name)}" if name else '# name = "my-rig"')
    table = None
    for k in rig_keys():
        if k.table != table:
            table = k.table
            lines += ["", f"[{table}]"]
        have = values.get(k.table, {}).get(k.key)
        shown = have if have is not None else example.get(k.table, {}).get(k.key)
        note = f"{'required' if k.required else 'optional'}, {_unit(k.key)}, " \
               f"{_range(k.low, k.high)}: {k.doc}"
        if shown is None:
            lines.append(f"# {k.key} =    # {note}")
        else:
            lead = "" if have is not None else "# "
            lines.append(f"{lead}{k.key} = {_toml_value(shown)}    # {note}")
    lines += ["", "# Optional: how your DAQ names and scales the channels (CSV records).", ""]
    sensor_tables = values.get("channels") or values.get("units") or values.get("sensitivity")
    if sensor_tables:
        for t in SENSOR_TABLES:
            if values.get(t):
                lines += [f"[{t}]"] + [f"{k} = {_toml_value(v)}" for k, v in
                                       values[t].items()] + [""]
    else:
        lines += ["# " + x if x.strip() else "" for x in EXAMPLE_RIG_TABLES.splitlines()]
    return "\n".join(lines).rstrip() + "\n"


#: ``records/sidecar.toml`` as ``rubexp init`` writes it (every key commented out).
SIDECAR_TEMPLATE = f"""\
# {FOLDER_SIDECAR}: what every CSV record of this folder shares (docs/formats.md).
# A record's own <stem>.toml, when there, overrides these key by key.
# sample_rate_hz = 4800.0
# [units]
# prox_x = "mm"
# prox_y = "mm"
# acc_x = "g"
# acc_y = "g"
# gear = "V"
"""


if __name__ == "__main__":  # pragma: no cover - the generator's command line
    import sys

    sys.stdout.write(format_guide())

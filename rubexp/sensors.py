"""The sensors: channel names, their physical kinds, the units they may be stored in, and
transducer sensitivities (``"200 mV/mil"``), in one place for every reader and ``rig.toml``.

A record stores each channel in one of the record format's units (:data:`UNIT_NAMES`). Other
DAQs store the same quantity in their own units: micrometres spelt ``µm``, ``mil`` (a
thousandth of an inch, 25.4 um, the proximeter unit of American practice), or the transducer's
volts, read through its sensitivity. :func:`resolve_channel` turns any of those into the record
format's terms (a canonical unit with a scale and an offset), so that everything downstream sees
one vocabulary. The conversions are exact definitions: 1 mil = 25.4e-6 m (the international
inch), 1 g is the standard gravity, 9.80665 m/s^2 (:data:`STANDARD_GRAVITY_M_S2`).

A leaf module (it imports nothing of rubexp but the errors), below :mod:`rubexp.rig` and
:mod:`rubexp.record`, which both use it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from rubexp._validate import RubexpError

#: Channel names fixed by the record format, in file order.
CHANNELS: tuple[str, ...] = ("prox_x", "prox_y", "acc_x", "acc_y", "gear")

#: What each channel measures (for the format guide and ``rubexp init``).
CHANNEL_MEANING: dict[str, str] = {
    "prox_x": "rotor displacement along the x probe (proximeter)",
    "prox_y": "rotor displacement along the y probe, 90 degrees from x",
    "acc_x": "stator acceleration along x (accelerometer)",
    "acc_y": "stator acceleration along y",
    "gear": "gear (tooth wheel) or keyphasor pickup voltage",
}

#: The record format's units per channel kind (writers store these only); their factors to SI
#: (m, m/s^2, V) are :func:`si_factor`'s.
UNIT_NAMES: dict[str, tuple[str, ...]] = {
    "displacement": ("m", "mm", "um"),
    "acceleration": ("m/s^2", "g"),
    "voltage": ("V",),
}
_SI = {"m": 1.0, "mm": 1e-3, "um": 1e-6, "m/s^2": 1.0, "V": 1.0}


#: The standard acceleration of gravity, m/s^2 per g: exact by definition (3rd CGPM, 1901;
#: the value of ``scipy.constants.g``), so opening a record needs no scipy.
STANDARD_GRAVITY_M_S2 = 9.80665


def si_factor(unit: str) -> float:
    """The factor from a unit of :data:`UNIT_NAMES` to SI; ``g`` is the standard acceleration
    of gravity (:data:`STANDARD_GRAVITY_M_S2`)."""
    if unit == "g":
        return STANDARD_GRAVITY_M_S2
    return _SI[unit]


#: Other spellings readers accept, per kind: alias -> (record-format unit, factor to it).
#: ``µ`` is accepted as the micro sign (U+00B5) and the Greek mu (U+03BC).
UNIT_ALIASES: dict[str, dict[str, tuple[str, float]]] = {
    "displacement": {
        "µm": ("um", 1.0), "μm": ("um", 1.0), "micron": ("um", 1.0), "microns": ("um", 1.0),
        "mil": ("um", 25.4), "mils": ("um", 25.4), "thou": ("um", 25.4),
        "in": ("mm", 25.4), "cm": ("mm", 10.0),
    },
    "acceleration": {"m/s2": ("m/s^2", 1.0), "m/s²": ("m/s^2", 1.0), "m s^-2": ("m/s^2", 1.0),
                     "mm/s^2": ("m/s^2", 1e-3), "G": ("g", 1.0)},
    "voltage": {"mV": ("V", 1e-3), "v": ("V", 1.0)},
}

#: Units of a channel stored as transducer volts (read through a sensitivity).
VOLT_UNITS: dict[str, float] = {"V": 1.0, "v": 1.0, "mV": 1e-3, "uV": 1e-6, "µV": 1e-6}

#: Example sensitivity per kind, used in messages and templates.
EXAMPLE_SENSITIVITY = {"displacement": "200 mV/mil", "acceleration": "100 mV/g"}


def channel_kind(name: str) -> str:
    """The physical kind of a channel: displacement, acceleration or voltage."""
    if name not in CHANNELS:
        raise RubexpError(f"invalid value {name!r}", field="channel",
                          expected="one of " + ", ".join(repr(c) for c in CHANNELS))
    return {"p": "displacement", "a": "acceleration", "g": "voltage"}[name[0]]


def unit_factor(kind: str, units: str) -> tuple[str, float] | None:
    """``(record-format unit, factor to it)`` for a unit spelling of ``kind``, else None.

    >>> unit_factor("displacement", "mils")
    ('um', 25.4)
    >>> unit_factor("displacement", "mm"), unit_factor("acceleration", "V")
    (('mm', 1.0), None)
    """
    u = units.strip()
    if u in UNIT_NAMES[kind]:
        return u, 1.0
    return UNIT_ALIASES[kind].get(u)


def accepted_units(kind: str) -> list[str]:
    """Every unit spelling a channel of ``kind`` may be stored in (volts with a sensitivity
    included for the displacement and acceleration channels)."""
    out = list(UNIT_NAMES[kind]) + list(UNIT_ALIASES[kind])
    if kind != "voltage":
        out.append("V (with a sensitivity)")
    return out


@dataclass(frozen=True)
class Sensitivity:
    """A transducer's sensitivity: ``volts_per_si`` volts per SI unit (m or m/s^2).

    ``text`` is what the user wrote (``"200 mV/mil"``), kept for messages and round trips.
    """

    text: str
    volts_per_si: float
    kind: str


_SENS_RE = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*"
                      r"(V|mV|uV|µV)\s*/\s*(\S.*?)\s*$")


def parse_sensitivity(text: Any, kind: str) -> Sensitivity:
    """Parse ``"<number> <V|mV|uV>/<unit>"`` for a channel of ``kind``.

    Raises ValueError naming what was wrong (the caller adds file and key).

    >>> s = parse_sensitivity("200 mV/mil", "displacement")
    >>> round(s.volts_per_si)                  # 0.2 V per 25.4 um
    7874
    >>> round(parse_sensitivity("100 mV/g", "acceleration").volts_per_si, 5)
    0.0102
    """
    example = EXAMPLE_SENSITIVITY.get(kind, "200 mV/mil")
    if not isinstance(text, str):
        raise ValueError(f"got {type(text).__name__} {text!r}, expected text such as "
                         f"{example!r}")
    m = _SENS_RE.match(text)
    if not m:
        raise ValueError(f"cannot read {text!r}, expected '<number> V/<unit>' or "
                         f"'<number> mV/<unit>', such as {example!r}")
    value, volt, per = float(m.group(1)), m.group(2), m.group(3)
    unit = unit_factor(kind, per)
    if unit is None:
        raise ValueError(f"{per!r} is not a unit of {kind} (expected one of "
                         + ", ".join(list(UNIT_NAMES[kind]) + list(UNIT_ALIASES[kind])) + ")")
    if not value > 0:
        raise ValueError(f"must be > 0, got {text!r}")
    si_per_unit = si_factor(unit[0]) * unit[1]
    return Sensitivity(text, value * VOLT_UNITS[volt] / si_per_unit, kind)


@dataclass(frozen=True)
class ChannelSpec:
    """How one channel is stored by a lab's DAQ (``rig.toml``'s ``[channels]``, ``[units]``,
    ``[sensitivity]``); every field None when not given there."""

    column: str | None = None
    units: str | None = None
    sensitivity: Sensitivity | None = None


@dataclass(frozen=True)
class SensorMap:
    """The sensor tables of ``rig.toml``: per channel, the column name in the lab's files, the
    units they are stored in and the transducer sensitivity for volts. Empty by default (the
    record format's own names, and the units each file states)."""

    specs: tuple[tuple[str, ChannelSpec], ...] = ()

    def __bool__(self) -> bool:
        return bool(self.specs)

    def spec(self, name: str) -> ChannelSpec:
        """The spec of channel ``name`` (all None when rig.toml says nothing of it)."""
        return dict(self.specs).get(name, ChannelSpec())

    def column(self, name: str) -> str:
        """The column (CSV) holding channel ``name``, or ``time_s``: its own name by default."""
        return self.spec(name).column or name

    def to_tables(self) -> dict[str, dict[str, str]]:
        """The ``[channels]``, ``[units]`` and ``[sensitivity]`` tables (empty ones left out)."""
        out: dict[str, dict[str, str]] = {"channels": {}, "units": {}, "sensitivity": {}}
        for name, s in self.specs:
            if s.column is not None:
                out["channels"][name] = s.column
            if s.units is not None:
                out["units"][name] = s.units
            if s.sensitivity is not None:
                out["sensitivity"][name] = s.sensitivity.text
        return {k: v for k, v in out.items() if v}


def resolve_channel(name: str, units: str, scale: float, offset: float,
                    sensitivity: Sensitivity | None, *, sensitivity_key: str
                    ) -> tuple[str, float, float]:
    """A channel's stored units, scale and offset in the record format's terms.

    ``physical = stored * scale + offset`` in ``units`` (any spelling of
    :func:`accepted_units`); the result is ``(unit, scale', offset')`` with ``unit`` one of
    :data:`UNIT_NAMES` and ``physical' = stored * scale' + offset'`` the same quantity. Volts
    on a displacement or acceleration channel are divided by ``sensitivity`` (the offset is in
    volts, as the DAQ stored them).

    Raises ValueError when the units are unknown or volts come without a sensitivity; the
    message names ``sensitivity_key``, the key to add.

    >>> resolve_channel("prox_x", "mils", 1.0, 0.0, None, sensitivity_key="x")
    ('um', 25.4, 0.0)
    >>> s = parse_sensitivity("7.87 V/mm", "displacement")
    >>> u, k, o = resolve_channel("prox_x", "V", 1.0, 0.0, s, sensitivity_key="x")
    >>> u, round(k * 7870.0, 12)                # 1 V is 1/7.87 mm
    ('m', 1.0)
    """
    kind = channel_kind(name)
    u = units.strip()
    found = unit_factor(kind, u)
    if found is not None:
        if kind == "voltage" or sensitivity is None:
            return found[0], scale * found[1], offset * found[1]
        raise ValueError(f"a sensitivity ({sensitivity.text!r}) is given but the units are "
                         f"{u!r}, not volts: leave out {sensitivity_key} or store volts")
    if kind != "voltage" and u in VOLT_UNITS:
        if sensitivity is None:
            raise ValueError(f"{name} is stored in {u} but has no sensitivity: add "
                             f"{sensitivity_key} = \"{EXAMPLE_SENSITIVITY[kind]}\" (your "
                             "transducer's)")
        k = VOLT_UNITS[u] / sensitivity.volts_per_si
        si_unit = "m" if kind == "displacement" else "m/s^2"
        return si_unit, scale * k, offset * k
    raise ValueError(f"invalid units {u!r} for a {kind} (expected one of "
                     + ", ".join(accepted_units(kind)) + ")")


#: The sensor tables of ``rig.toml`` and what each holds (for the format guide).
SENSOR_TABLES: dict[str, str] = {
    "channels": "the column of your CSV files that holds each channel (and time_s), when "
                "your DAQ names them otherwise",
    "units": "the units each channel of your CSV files is stored in, where their sidecars "
             "do not say (a sidecar that says otherwise is refused); HDF5 and MATLAB records "
             "state their own",
    "sensitivity": "the transducer sensitivity of a channel stored in volts (V or mV)",
}


def sensor_map_from_tables(data: dict[str, Any], source: str,
                           errors: list[RubexpError],
                           error: type[RubexpError] = RubexpError) -> SensorMap:
    """The :class:`SensorMap` of ``rig.toml``'s ``[channels]``, ``[units]`` and
    ``[sensitivity]`` tables; every problem is appended to ``errors`` (none raised)."""
    from rubexp._validate import did_you_mean

    def bad(field: str, problem: str, expected: str | None = None) -> None:
        errors.append(error(problem, source=source, field=field, expected=expected))

    columns: dict[str, str] = {}
    units: dict[str, str] = {}
    sens: dict[str, Sensitivity] = {}
    for table in SENSOR_TABLES:
        tab = data.get(table)
        if tab is None:
            continue
        if not isinstance(tab, dict):
            bad(f"[{table}]", f"is a {type(tab).__name__}", "a table")
            continue
        allowed = CHANNELS + (("time_s",) if table == "channels" else ())
        for key, value in tab.items():
            field = f"{table}.{key}"
            if key not in allowed:
                bad(field, "unknown channel" + did_you_mean(key, allowed),
                    "one of " + ", ".join(allowed))
                continue
            if not isinstance(value, str) or not value.strip():
                bad(field, f"got {type(value).__name__} {value!r}",
                    "a column name" if table == "channels" else "text such as "
                    + repr("um" if table == "units" else "200 mV/mil"))
                continue
            if table == "channels":
                columns[key] = value.strip()
            elif table == "units":
                kind = channel_kind(key)
                if unit_factor(kind, value) is None and not (
                        kind != "voltage" and value.strip() in VOLT_UNITS):
                    bad(field, f"invalid units {value!r} for a {kind}"
                        + did_you_mean(value.strip(), accepted_units(kind)),
                        "one of " + ", ".join(accepted_units(kind)))
                    continue
                units[key] = value.strip()
            else:
                kind = channel_kind(key)
                if kind == "voltage":
                    bad(field, "the gear pickup is read in volts as it is", "no sensitivity "
                        "for gear (only for a proximeter or an accelerometer)")
                    continue
                try:
                    sens[key] = parse_sensitivity(value, kind)
                except ValueError as exc:
                    bad(field, str(exc))
    seen: dict[str, str] = {}
    for key, col in columns.items():
        if col in seen:
            bad(f"channels.{key}", f"column {col!r} is also channels.{seen[col]}",
                "one column per channel")
        seen.setdefault(col, key)
    for key, u in units.items():
        volts = channel_kind(key) != "voltage" and u in VOLT_UNITS
        if volts and key not in sens:
            bad(f"units.{key}", f"{key} is stored in {u} but has no sensitivity",
                f"a [sensitivity] table with {key} = "
                f"\"{EXAMPLE_SENSITIVITY[channel_kind(key)]}\" (your transducer's)")
        elif not volts and key in sens:
            bad(f"sensitivity.{key}", f"{key} is stored in {u}, not volts",
                f"no sensitivity, or units.{key} = \"V\"")
    names = [c for c in ("time_s",) + CHANNELS if c in columns or c in units or c in sens]
    return SensorMap(tuple((c, ChannelSpec(columns.get(c), units.get(c), sens.get(c)))
                           for c in names))

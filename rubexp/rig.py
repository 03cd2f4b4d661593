"""The rig: rotor, stator, clearance, gear and acquisition, as ``rig.toml`` describes them.

A :class:`Rig` is immutable and validates itself on construction, so an edit through
:func:`dataclasses.replace` is validated again and a bad one is refused. SI units inside;
``rig.toml`` holds the layout fixed by the record format (``mm`` and ``Hz``).

Every number is checked against :data:`RIG_LIMITS`, physical ranges wide enough for any
laboratory or industrial rotor rig (the reason for each bound is given beside it there); a
value outside is refused with a message naming the ``rig.toml`` key, in the key's units, when
the rig was read from a file, and the :class:`Rig` field otherwise.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Literal, NamedTuple

from rubexp._validate import RigError, check_number, check_option, validate_type

__all__ = ["Rig", "BUNDLED_RIGS", "DEFAULT_LOWPASS_ORDER", "RIG_LIMITS", "Limit", "load_rig",
           "bundled_rig", "rig_to_toml"]

Spin = Literal["x_to_y", "y_to_x"]

#: Bundled rig names (the paper's two cases), loadable with :func:`load_rig`.
BUNDLED_RIGS: tuple[str, ...] = ("choi1994-case1", "choi1994-case2")

#: Butterworth order of the acquisition low-pass assumed when ``rig.toml`` states none
#: (:attr:`Rig.effective_lowpass_order`): the common 4-pole anti-alias filter.
DEFAULT_LOWPASS_ORDER = 4


class Limit(NamedTuple):
    """Accepted range of one :class:`Rig` field (SI, inclusive) and why it is there."""

    low: float
    high: float
    why: str


#: Accepted range of every numeric :class:`Rig` field (SI units, bounds inclusive), wide
#: enough for any laboratory or industrial rotor rig:
#:
#: - masses: the modal mass of a 0.1 g micro-rotor up to a 1000 t turbine-generator train
#:   (the heaviest built weigh a few hundred tonnes); a stator from a seal ring to a casing;
#: - natural frequencies: a soft-mounted heavy machine (0.01 Hz) up to a MEMS spindle (100 kHz);
#: - loss factors ``eta = 2 zeta``: 0 (the undamped idealisation, which the theory handles as
#:   the limit of vanishing damping) up to 2, critical damping: above it a mode does not
#:   oscillate, so it has no natural frequency and no receptance crossing; the most heavily
#:   damped rotors (squeeze-film dampers) stay below zeta = 0.5;
#: - clearance: 1 um (air bearings, precision spindles) to 100 mm (the air gap of the largest
#:   generators);
#: - contact radius: a 0.1 mm micro-shaft to the 10 m rim of the largest hydro-generator rotors;
#: - eccentricity: 0 to 1 m (ISO 1940's coarsest balance grade, G4000, at 100 rpm is 0.4 m);
#: - friction coefficient: 0 (lubricated) to 3 (dry metals reach about 1, rubber on rough
#:   surfaces 2-3);
#: - low-pass corner: 1 Hz (lower would remove the rotor's own 1X at any running speed) to
#:   1 MHz (beyond any vibration acquisition);
#: - low-pass order: 1 to 12: analog Butterworth anti-alias filters have 2-8 poles, a few up
#:   to 12, and scipy's second-order-section design is clean to there (poles inside the unit
#:   circle and finite filtered samples at any sample rate up to 1 MHz; order 1000 is not);
#: - gear teeth: 1 (a keyphasor mark) to 10^4 (an encoder disc read as a tooth wheel).
RIG_LIMITS: dict[str, Limit] = {
    "rotor_mass_kg": Limit(1e-4, 1e6, "a 0.1 g micro-rotor to a 1000 t turbine train"),
    "stator_mass_kg": Limit(1e-4, 1e6, "a 0.1 g seal ring to a 1000 t casing"),
    "rotor_natural_frequency_hz": Limit(0.01, 1e5, "a soft-mounted machine to a MEMS spindle"),
    "stator_natural_frequency_hz": Limit(0.01, 1e5, "a soft-mounted casing to a MEMS part"),
    "rotor_loss_factor": Limit(0.0, 2.0, "eta = 2 zeta, undamped to critically damped"),
    "stator_loss_factor": Limit(0.0, 2.0, "eta = 2 zeta, undamped to critically damped"),
    "clearance_m": Limit(1e-6, 0.1, "an air bearing's 1 um to a generator's air gap"),
    "contact_radius_m": Limit(1e-4, 10.0, "a micro-shaft to a hydro-generator rim"),
    "eccentricity_m": Limit(0.0, 1.0, "beyond the coarsest balance grade of ISO 1940"),
    "friction_coefficient": Limit(0.0, 3.0, "lubricated to rubber on rough surfaces"),
    "lowpass_hz": Limit(1.0, 1e6, "an anti-alias corner of a vibration acquisition"),
    "lowpass_order": Limit(1, 12, "an analog Butterworth anti-alias filter"),
    "gear_teeth": Limit(1, 10000, "a keyphasor mark to an encoder disc"),
    "gear_missing_teeth": Limit(0, 9997, "a full wheel to a few teeth left (see Rig)"),
}

_FLOAT_FIELDS: tuple[str, ...] = (
    "rotor_mass_kg", "rotor_natural_frequency_hz", "rotor_loss_factor", "contact_radius_m",
    "stator_mass_kg", "stator_natural_frequency_hz", "stator_loss_factor", "clearance_m",
    "lowpass_hz")
_OPTIONAL_FLOAT_FIELDS: tuple[str, ...] = ("eccentricity_m", "friction_coefficient")
_INT_FIELDS: tuple[str, ...] = ("gear_teeth", "gear_missing_teeth")
_OPTIONAL_INT_FIELDS: tuple[str, ...] = ("lowpass_order",)


class _Key(NamedTuple):
    """One ``rig.toml`` key: required, kind ("num", "int" or "str"), Rig field, file units
    per SI unit (1000 for a ``_mm`` key)."""

    required: bool
    kind: str
    field: str
    per_si: float = 1.0


# rig.toml schema: table -> {key: _Key}
_SCHEMA: dict[str, dict[str, _Key]] = {
    "rotor": {
        "mass_kg": _Key(True, "num", "rotor_mass_kg"),
        "natural_frequency_hz": _Key(True, "num", "rotor_natural_frequency_hz"),
        "loss_factor": _Key(True, "num", "rotor_loss_factor"),
        "contact_radius_mm": _Key(True, "num", "contact_radius_m", 1000.0),
        "eccentricity_mm": _Key(False, "num", "eccentricity_m", 1000.0),
    },
    "stator": {
        "mass_kg": _Key(True, "num", "stator_mass_kg"),
        "natural_frequency_hz": _Key(True, "num", "stator_natural_frequency_hz"),
        "loss_factor": _Key(True, "num", "stator_loss_factor"),
    },
    "clearance": {"radial_mm": _Key(True, "num", "clearance_m", 1000.0)},
    "gear": {"teeth": _Key(True, "int", "gear_teeth"),
             "missing_teeth": _Key(False, "int", "gear_missing_teeth")},
    "acquisition": {
        "lowpass_hz": _Key(True, "num", "lowpass_hz"),
        "spin": _Key(True, "str", "spin"),
        "lowpass_order": _Key(False, "int", "lowpass_order"),
    },
    "contact": {"friction_coefficient": _Key(False, "num", "friction_coefficient")},
    "report": {"amplitude": _Key(False, "str", "report_amplitude")},
}
_OPTIONAL_TABLES = {"contact", "report"}
#: How the report gives vibration amplitudes (``[report] amplitude``): 0-peak (a radius) or
#: peak-to-peak (twice it, as Bently instruments read).
REPORT_AMPLITUDES: tuple[str, ...] = ("0-peak", "pp")
#: Rig field -> the rig.toml key that sets it (for messages in the file's terms).
_TOML_KEY_OF: dict[str, str] = {k.field: f"{table}.{key}" for table, keys in _SCHEMA.items()
                                for key, k in keys.items()}


def _check_field(field: str, value: Any, *, source: str | None, name: str | None = None,
                 per_si: float = 1.0, shown: Any = None) -> float:
    """Check one Rig field against its type and :data:`RIG_LIMITS`; messages name ``name``.

    ``value`` is in SI; ``shown`` is what the user wrote (in units of ``per_si`` per SI unit),
    used in the message together with the bounds converted to those units.
    """
    label = field if name is None else name
    integer = field in _INT_FIELDS or field in _OPTIONAL_INT_FIELDS
    shown = value if shown is None else shown
    check_number(shown, label, source=source, error=RigError, integer=integer)
    lim = RIG_LIMITS[field]
    v = float(value)
    if not lim.low <= v <= lim.high:
        side = f">= {lim.low * per_si:g}" if v < lim.low else f"<= {lim.high * per_si:g}"
        raise RigError(f"must be {side}, got {shown!r}", source=source, field=label,
                       expected=f"{lim.low * per_si:g} to {lim.high * per_si:g}, {lim.why}")
    return v


@dataclass(frozen=True)
class Rig:
    """A rotor/stator rub rig (the paper's Table 1 plus contact, gear and acquisition).

    Parameters
    ----------
    name : str
        Rig name, used in reports.
    rotor_mass_kg, rotor_natural_frequency_hz, rotor_loss_factor : float
        Rotor modal mass, natural frequency and loss factor ``eta = 2 zeta``.
    contact_radius_m : float
        Radius ``a`` of the rotor where it touches the stator.
    stator_mass_kg, stator_natural_frequency_hz, stator_loss_factor : float
        The same for the stator.
    clearance_m : float
        Radial clearance ``C``.
    eccentricity_m : float or None
        Rotor mass eccentricity ``e`` when known.
    friction_coefficient : float or None
        Coulomb friction coefficient at the contact when known.
    gear_teeth : int
        Tooth positions on the speed gear, pitch ``360 / gear_teeth`` degrees (60 on the
        paper's rig; 1 for a once-per-revolution keyphasor).
    lowpass_hz : float
        Analog low-pass already applied to the four vibration channels.
    lowpass_order : int or None
        Order of that low-pass (Butterworth) when known; :attr:`effective_lowpass_order` is
        the order assumed (:data:`DEFAULT_LOWPASS_ORDER` when None).
    spin : {"x_to_y", "y_to_x"}
        Spin direction: rotor spin turns from the x probe towards the y probe, or the reverse.
    report_amplitude : {"0-peak", "pp"}
        How the report's Bode, polar and orbit figures give amplitudes (``[report]
        amplitude``; 0-peak by default, ``"pp"`` peak-to-peak).
    gear_missing_teeth : int
        Consecutive tooth positions without a tooth (``[gear] missing_teeth``; 0 by default).
        ``gear_teeth = 60, gear_missing_teeth = 2`` is the common "60-2" wheel; the gap is a
        once-per-revolution mark. At least 3 teeth must remain, so that most intervals are
        one pitch.
    source : str or None
        Where the rig was read from (for error messages; not compared).

    Raises
    ------
    RigError
        When a value has the wrong type or lies outside its range in :data:`RIG_LIMITS`.
    """

    name: str
    rotor_mass_kg: float
    rotor_natural_frequency_hz: float
    rotor_loss_factor: float
    contact_radius_m: float
    stator_mass_kg: float
    stator_natural_frequency_hz: float
    stator_loss_factor: float
    clearance_m: float
    eccentricity_m: float | None = None
    friction_coefficient: float | None = None
    gear_teeth: int = 60
    lowpass_hz: float = 100.0
    lowpass_order: int | None = None
    spin: Spin = "x_to_y"
    gear_missing_teeth: int = 0
    report_amplitude: str = "0-peak"
    source: str | None = dataclasses.field(default=None, compare=False)

    def __post_init__(self) -> None:
        src = self.source
        validate_type(self.name, str, "name", source=src, error=RigError)
        for f in _FLOAT_FIELDS + _INT_FIELDS:
            _check_field(f, getattr(self, f), source=src)
        for f in _OPTIONAL_FLOAT_FIELDS + _OPTIONAL_INT_FIELDS:
            if getattr(self, f) is not None:
                _check_field(f, getattr(self, f), source=src)
        check_option(self.spin, ("x_to_y", "y_to_x"), "spin", source=src, error=RigError)
        check_option(self.report_amplitude, REPORT_AMPLITUDES, "report_amplitude", source=src,
                     error=RigError)
        _check_missing_teeth(self.gear_missing_teeth, self.gear_teeth, "gear_missing_teeth",
                             src)

    @property
    def effective_lowpass_order(self) -> int:
        """Butterworth order of the acquisition low-pass: ``lowpass_order``, else
        :data:`DEFAULT_LOWPASS_ORDER` when the rig does not state it."""
        return DEFAULT_LOWPASS_ORDER if self.lowpass_order is None else int(self.lowpass_order)

    # --- derived modal properties (SI) -------------------------------------------------
    @property
    def rotor_omega_rad_s(self) -> float:
        """Rotor natural frequency in rad/s."""
        return 2 * math.pi * self.rotor_natural_frequency_hz

    @property
    def stator_omega_rad_s(self) -> float:
        """Stator natural frequency in rad/s."""
        return 2 * math.pi * self.stator_natural_frequency_hz

    @property
    def rotor_stiffness_n_m(self) -> float:
        """``K_r = M_r (2 pi f_r)^2`` in N/m."""
        return self.rotor_mass_kg * self.rotor_omega_rad_s**2

    @property
    def stator_stiffness_n_m(self) -> float:
        """``K_s = M_s (2 pi f_s)^2`` in N/m."""
        return self.stator_mass_kg * self.stator_omega_rad_s**2

    @property
    def rotor_damping_ns_m(self) -> float:
        """``C_r = eta_r M_r (2 pi f_r)`` in N s/m."""
        return self.rotor_loss_factor * self.rotor_mass_kg * self.rotor_omega_rad_s

    @property
    def stator_damping_ns_m(self) -> float:
        """``C_s = eta_s M_s (2 pi f_s)`` in N s/m."""
        return self.stator_loss_factor * self.stator_mass_kg * self.stator_omega_rad_s

    def replace(self, **changes: Any) -> Rig:
        """Return a copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The rig as the nested tables of ``rig.toml`` (units of the file: mm, Hz)."""
        d: dict[str, Any] = {"name": self.name}
        rotor: dict[str, Any] = {
            "mass_kg": self.rotor_mass_kg,
            "natural_frequency_hz": self.rotor_natural_frequency_hz,
            "loss_factor": self.rotor_loss_factor,
            "contact_radius_mm": self.contact_radius_m * 1e3,
        }
        if self.eccentricity_m is not None:
            rotor["eccentricity_mm"] = self.eccentricity_m * 1e3
        d["rotor"] = rotor
        d["stator"] = {
            "mass_kg": self.stator_mass_kg,
            "natural_frequency_hz": self.stator_natural_frequency_hz,
            "loss_factor": self.stator_loss_factor,
        }
        d["clearance"] = {"radial_mm": self.clearance_m * 1e3}
        d["gear"] = {"teeth": self.gear_teeth}
        if self.gear_missing_teeth:
            d["gear"]["missing_teeth"] = self.gear_missing_teeth
        acq: dict[str, Any] = {"lowpass_hz": self.lowpass_hz, "spin": self.spin}
        if self.lowpass_order is not None:
            acq["lowpass_order"] = self.lowpass_order
        d["acquisition"] = acq
        if self.friction_coefficient is not None:
            d["contact"] = {"friction_coefficient": self.friction_coefficient}
        if self.report_amplitude != "0-peak":
            d["report"] = {"amplitude": self.report_amplitude}
        return d


def _check_missing_teeth(missing: Any, teeth: int, field: str, source: str | None) -> None:
    """``missing`` whole, >= 0, leaving at least 3 teeth (most intervals one pitch)."""
    check_number(missing, field, source=source, error=RigError, integer=True, minimum=0)
    if missing > 0 and missing > teeth - 3:
        raise RigError(f"{missing} of {teeth} tooth positions without a tooth", source=source,
                       field=field, expected=f"at most {max(teeth - 3, 0)}, leaving 3 teeth "
                       "or more; a once-per-revolution keyphasor is teeth = 1 with no "
                       "missing_teeth")


def _rig_from_tables(data: dict[str, Any], source: str) -> Rig:
    def err(field: str, problem: str, expected: str | None = None) -> RigError:
        return RigError(problem, source=source, field=field, expected=expected)

    unknown = set(data) - set(_SCHEMA) - {"name"}
    if unknown:
        k = sorted(unknown)[0]
        raise err(k, "unknown key", "one of name, " + ", ".join(f"[{t}]" for t in _SCHEMA))
    if "name" not in data:
        raise err("name", "missing key")
    fields: dict[str, Any] = {
        "name": validate_type(data["name"], str, "name", source=source, error=RigError)}
    for table, keys in _SCHEMA.items():
        if table not in data:
            if table in _OPTIONAL_TABLES:
                continue
            raise err(f"[{table}]", "missing table")
        tab = data[table]
        if not isinstance(tab, dict):
            raise err(f"[{table}]", f"is a {type(tab).__name__}", "a table")
        for key in tab:
            if key not in keys:
                raise err(f"{table}.{key}", "unknown key",
                          "one of " + ", ".join(keys) + " (units are part of the key name)")
        for key, spec in keys.items():
            name = f"{table}.{key}"
            if key not in tab:
                if spec.required:
                    raise err(name, "missing key")
                continue
            v = tab[key]
            if spec.kind == "str":
                fields[spec.field] = validate_type(v, str, name, source=source,
                                                        error=RigError)
                continue
            # the value as the user wrote it, checked in the key's units (bounds converted)
            validate_type(v, int if spec.kind == "int" else (int, float), name, source=source,
                          error=RigError)
            # mm -> m as x * 1e-3 (as rubexp always converted: the same floats as before)
            si = v if spec.per_si == 1.0 else float(v) * (1.0 / spec.per_si)
            _check_field(spec.field, si, source=source, name=name, per_si=spec.per_si,
                         shown=v)
            fields[spec.field] = int(v) if spec.kind == "int" else float(si)
    if fields["spin"] not in ("x_to_y", "y_to_x"):
        raise err("acquisition.spin", f"invalid value {fields['spin']!r}",
                  "'x_to_y' or 'y_to_x'")
    if "gear_missing_teeth" in fields:
        _check_missing_teeth(fields["gear_missing_teeth"], int(fields["gear_teeth"]),
                             "gear.missing_teeth", source)
    try:
        return Rig(**fields, source=source)
    except RigError as exc:  # pragma: no cover - every field was checked above, in file terms
        key = _TOML_KEY_OF.get(exc.field or "", exc.field)
        raise err(str(key), exc.problem, exc.expected) from exc


def bundled_rig(name: str) -> Rig:
    """Load a bundled rig by name (see :data:`BUNDLED_RIGS`)."""
    check_option(name, BUNDLED_RIGS, "rig", error=RigError)
    text = resources.files("rubexp.data").joinpath(f"{name}.toml").read_text(encoding="utf-8")
    return _rig_from_tables(tomllib.loads(text), f"<bundled {name}>")


def load_rig(rig: str | Path | Rig) -> Rig:
    """Load a rig from a ``rig.toml`` path, a run directory holding one, or a bundled name.

    Parameters
    ----------
    rig : str, Path or Rig
        A path to ``rig.toml``, a run directory, one of :data:`BUNDLED_RIGS`, or a Rig
        (returned as is).

    Raises
    ------
    RigError
        When the file is missing, is not valid TOML, breaks the schema or holds a value
        outside :data:`RIG_LIMITS`; the message names the file and the key as written in it
        (``rig.toml: rotor.mass_kg: must be <= 1e+06, got 1e+300 (...)``), with the bounds in
        the key's units.

    Examples
    --------
    >>> from rubexp import load_rig
    >>> rig = load_rig("choi1994-case1")          # or "run_dir/rig.toml", or "run_dir"
    >>> rig.clearance_m, rig.rotor_natural_frequency_hz, rig.gear_teeth
    (0.001035, 11.7, 60)
    >>> rig.replace(clearance_m=-1.0)
    Traceback (most recent call last):
    ...
    rubexp._validate.RigError: <bundled choi1994-case1>: clearance_m: must be >= 1e-06, got -1.0 ...
    """
    if isinstance(rig, Rig):
        return rig
    if isinstance(rig, str) and rig in BUNDLED_RIGS:
        return bundled_rig(rig)
    path = Path(rig)
    if path.is_dir():
        path = path / "rig.toml"
    if not path.is_file():
        raise RigError("no such rig file or bundled rig", source=path,
                       expected="a rig.toml path or one of " + ", ".join(BUNDLED_RIGS))
    try:
        # utf-8-sig: a byte-order mark left by some Windows editors is not part of the TOML
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise RigError(f"not valid TOML: {exc}", source=path) from exc
    return _rig_from_tables(data, str(path))


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps_toml(data: dict[str, Any]) -> str:
    """Write a dict of scalars and one level of tables as TOML (enough for rubexp's files)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append("")
            lines.append(f"[{k}]")
            lines.extend(f"{kk} = {_toml_value(vv)}" for kk, vv in v.items())
    return "\n".join(lines) + "\n"


def rig_to_toml(rig: Rig) -> str:
    """The rig as ``rig.toml`` text (loads back to an equal Rig)."""
    return dumps_toml(rig.to_dict())

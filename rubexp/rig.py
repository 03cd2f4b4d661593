"""The rig: rotor, stator, clearance, gear and acquisition, as ``rig.toml`` describes them.

A :class:`Rig` is immutable and validates itself on construction, so an edit through
:func:`dataclasses.replace` is validated again and a bad one is refused. SI units inside;
``rig.toml`` holds the layout fixed by the record format (``mm`` and ``Hz``).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from rubexp._validate import RigError, check_number, check_option, validate_type

__all__ = ["Rig", "BUNDLED_RIGS", "load_rig", "bundled_rig", "rig_to_toml"]

Spin = Literal["x_to_y", "y_to_x"]

#: Bundled rig names (the paper's two cases), loadable with :func:`load_rig`.
BUNDLED_RIGS: tuple[str, ...] = ("choi1994-case1", "choi1994-case2")

# rig.toml schema: table -> {key: (required, kind)}; kind is "pos", "nonneg", "int" (>= 1),
# "count" (whole, >= 0), "str".
_SCHEMA: dict[str, dict[str, tuple[bool, str]]] = {
    "rotor": {
        "mass_kg": (True, "pos"),
        "natural_frequency_hz": (True, "pos"),
        "loss_factor": (True, "nonneg"),
        "contact_radius_mm": (True, "pos"),
        "eccentricity_mm": (False, "nonneg"),
    },
    "stator": {
        "mass_kg": (True, "pos"),
        "natural_frequency_hz": (True, "pos"),
        "loss_factor": (True, "nonneg"),
    },
    "clearance": {"radial_mm": (True, "pos")},
    "gear": {"teeth": (True, "int"), "missing_teeth": (False, "count")},
    "acquisition": {
        "lowpass_hz": (True, "pos"),
        "spin": (True, "str"),
        "lowpass_order": (False, "int"),
    },
    "contact": {"friction_coefficient": (False, "nonneg")},
}
_OPTIONAL_TABLES = {"contact"}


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
        Order of that low-pass (Butterworth) when known.
    spin : {"x_to_y", "y_to_x"}
        Spin direction: rotor spin turns from the x probe towards the y probe, or the reverse.
    gear_missing_teeth : int
        Consecutive tooth positions without a tooth (``[gear] missing_teeth``; 0 by default).
        ``gear_teeth = 60, gear_missing_teeth = 2`` is the common "60-2" wheel; the gap is a
        once-per-revolution mark. At least 3 teeth must remain, so that most intervals are
        one pitch.
    source : str or None
        Where the rig was read from (for error messages; not compared).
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
    source: str | None = dataclasses.field(default=None, compare=False)

    def __post_init__(self) -> None:
        src = self.source
        validate_type(self.name, str, "name", source=src, error=RigError)
        for f in ("rotor_mass_kg", "rotor_natural_frequency_hz", "contact_radius_m",
                  "stator_mass_kg", "stator_natural_frequency_hz", "clearance_m",
                  "lowpass_hz"):
            check_number(getattr(self, f), f, source=src, error=RigError, positive=True)
        for f in ("rotor_loss_factor", "stator_loss_factor"):
            check_number(getattr(self, f), f, source=src, error=RigError, nonnegative=True)
        for f in ("eccentricity_m", "friction_coefficient"):
            if getattr(self, f) is not None:
                check_number(getattr(self, f), f, source=src, error=RigError, nonnegative=True)
        check_number(self.gear_teeth, "gear_teeth", source=src, error=RigError, integer=True,
                     minimum=1)
        _check_missing_teeth(self.gear_missing_teeth, self.gear_teeth, "gear_missing_teeth", src)
        if self.lowpass_order is not None:
            check_number(self.lowpass_order, "lowpass_order", source=src, error=RigError,
                         integer=True, minimum=1)
        check_option(self.spin, ("x_to_y", "y_to_x"), "spin", source=src, error=RigError)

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
    values: dict[str, dict[str, Any]] = {}
    for table, keys in _SCHEMA.items():
        if table not in data:
            if table in _OPTIONAL_TABLES:
                values[table] = {}
                continue
            raise err(f"[{table}]", "missing table")
        tab = data[table]
        if not isinstance(tab, dict):
            raise err(f"[{table}]", f"is a {type(tab).__name__}", "a table")
        for key in tab:
            if key not in keys:
                raise err(f"{table}.{key}", "unknown key",
                          "one of " + ", ".join(keys) + " (units are part of the key name)")
        for key, (required, kind) in keys.items():
            if key not in tab:
                if required:
                    raise err(f"{table}.{key}", "missing key")
                continue
            v = tab[key]
            field = f"{table}.{key}"
            if kind == "str":
                validate_type(v, str, field, source=source, error=RigError)
            else:
                check_number(v, field, source=source, error=RigError,
                             positive=kind == "pos", nonnegative=kind in ("nonneg", "count"),
                             integer=kind in ("int", "count"),
                             minimum=1 if kind == "int" else None)
        values[table] = tab
    if values["acquisition"]["spin"] not in ("x_to_y", "y_to_x"):
        raise err("acquisition.spin", f"invalid value {values['acquisition']['spin']!r}",
                  "'x_to_y' or 'y_to_x'")
    if "missing_teeth" in values["gear"]:
        _check_missing_teeth(values["gear"]["missing_teeth"], int(values["gear"]["teeth"]),
                             "gear.missing_teeth", source)
    r, s, a = values["rotor"], values["stator"], values["acquisition"]
    ecc = r.get("eccentricity_mm")
    return Rig(
        name=validate_type(data["name"], str, "name", source=source, error=RigError),
        rotor_mass_kg=float(r["mass_kg"]),
        rotor_natural_frequency_hz=float(r["natural_frequency_hz"]),
        rotor_loss_factor=float(r["loss_factor"]),
        contact_radius_m=float(r["contact_radius_mm"]) * 1e-3,
        stator_mass_kg=float(s["mass_kg"]),
        stator_natural_frequency_hz=float(s["natural_frequency_hz"]),
        stator_loss_factor=float(s["loss_factor"]),
        clearance_m=float(values["clearance"]["radial_mm"]) * 1e-3,
        eccentricity_m=None if ecc is None else float(ecc) * 1e-3,
        friction_coefficient=(None if "friction_coefficient" not in values["contact"]
                              else float(values["contact"]["friction_coefficient"])),
        gear_teeth=int(values["gear"]["teeth"]),
        gear_missing_teeth=int(values["gear"].get("missing_teeth", 0)),
        lowpass_hz=float(a["lowpass_hz"]),
        lowpass_order=None if "lowpass_order" not in a else int(a["lowpass_order"]),
        spin=a["spin"],
        source=source,
    )


def bundled_rig(name: str) -> Rig:
    """Load a bundled rig by name (see :data:`BUNDLED_RIGS`)."""
    check_option(name, BUNDLED_RIGS, "rig", error=RigError)
    text = resources.files("rubexp.data").joinpath(f"{name}.toml").read_text()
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
        When the file is missing, is not valid TOML, or breaks the schema; the message names
        the file and the key.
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
        data = tomllib.loads(path.read_text(encoding="utf-8"))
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

"""Rig loading and validation: every bad rig.toml gives one error naming the file and key,
every value is checked against its physical range."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from rubexp._validate import RigError
from rubexp.rig import (
    BUNDLED_RIGS,
    DEFAULT_LOWPASS_ORDER,
    RIG_LIMITS,
    Rig,
    load_rig,
    rig_to_toml,
)


@pytest.mark.parametrize("name", BUNDLED_RIGS)
def test_bundled_rigs_round_trip(name: str, tmp_path: Path) -> None:
    rig = load_rig(name)
    p = tmp_path / "rig.toml"
    p.write_text(rig_to_toml(rig))
    back = load_rig(p)
    assert back == rig
    assert load_rig(tmp_path) == rig  # a run directory holding rig.toml


def test_case1_values() -> None:
    rig = load_rig("choi1994-case1")
    assert rig.clearance_m == pytest.approx(1.035e-3)
    assert rig.rotor_stiffness_n_m == pytest.approx(0.526 * (2 * 3.141592653589793 * 11.7) ** 2)
    # eta = 2 zeta: C = eta M w_n
    assert rig.stator_damping_ns_m == pytest.approx(0.08 * 0.853 * 2 * 3.141592653589793 * 23.03)


def _write_bad(tmp_path: Path, old: str, new: str) -> Path:
    text = rig_to_toml(load_rig("choi1994-case1"))
    assert old in text
    p = tmp_path / "rig.toml"
    p.write_text(text.replace(old, new))
    return p


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("mass_kg = 0.526\n", "", "rotor.mass_kg"),  # missing key
        ("teeth = 60", "teeth = 60\ntooth_count = 60", "gear.tooth_count"),  # unknown key
        ("mass_kg = 0.526", "mass_kg = -0.526", "rotor.mass_kg"),  # negative mass
        ("radial_mm", "radial_in", "clearance.radial_in"),  # misspelt unit
        ('spin = "x_to_y"', 'spin = "clockwise"', "acquisition.spin"),
        ("teeth = 60", 'teeth = "sixty"', "gear.teeth"),
        ("[clearance]\nradial_mm = 1.035\n", "", "[clearance]"),  # missing table
    ],
)
def test_bad_rig_names_file_and_key(tmp_path: Path, old: str, new: str, field: str) -> None:
    p = _write_bad(tmp_path, old, new)
    with pytest.raises(RigError) as info:
        load_rig(p)
    msg = str(info.value)
    assert str(p) in msg
    assert field in msg
    assert info.value.field == field


def test_not_toml(tmp_path: Path) -> None:
    p = tmp_path / "rig.toml"
    p.write_text("name = \n[[[")
    with pytest.raises(RigError, match="not valid TOML"):
        load_rig(p)


def test_unknown_rig_name() -> None:
    with pytest.raises(RigError, match="no such rig"):
        load_rig("choi1994-case3")


def test_rig_refuses_bad_edit() -> None:
    rig = load_rig("choi1994-case1")
    with pytest.raises(RigError, match="clearance_m"):
        rig.replace(clearance_m=0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        rig.clearance_m = 1.0  # type: ignore[misc]
    assert isinstance(rig.replace(clearance_m=2e-3), Rig)


# --- physical ranges (issue 13) ---------------------------------------------------------------

#: rig.toml key -> (Rig field, file units per SI unit)
TOML_KEYS = {
    "rotor.mass_kg": ("rotor_mass_kg", 1.0),
    "rotor.natural_frequency_hz": ("rotor_natural_frequency_hz", 1.0),
    "rotor.loss_factor": ("rotor_loss_factor", 1.0),
    "rotor.contact_radius_mm": ("contact_radius_m", 1e3),
    "rotor.eccentricity_mm": ("eccentricity_m", 1e3),
    "stator.mass_kg": ("stator_mass_kg", 1.0),
    "stator.natural_frequency_hz": ("stator_natural_frequency_hz", 1.0),
    "stator.loss_factor": ("stator_loss_factor", 1.0),
    "clearance.radial_mm": ("clearance_m", 1e3),
    "gear.teeth": ("gear_teeth", 1.0),
    "gear.missing_teeth": ("gear_missing_teeth", 1.0),
    "acquisition.lowpass_hz": ("lowpass_hz", 1.0),
    "acquisition.lowpass_order": ("lowpass_order", 1.0),
    "contact.friction_coefficient": ("friction_coefficient", 1.0),
}


def _toml_with(tmp_path: Path, key: str, value: object) -> Path:
    """Case 1's rig.toml with ``key`` (``table.name``) set to ``value`` (TOML text)."""
    table, name = key.split(".")
    d = load_rig("choi1994-case1").to_dict()
    lines = []
    for k, v in d.items():
        if not isinstance(v, dict):
            lines.append(f'{k} = "{v}"')
    for t, tab in d.items():
        if isinstance(tab, dict):
            lines.append(f"[{t}]")
            for k, v in tab.items():
                if (t, k) != (table, name):
                    lines.append(f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"')
            if t == table:
                lines.append(f"{name} = {value}")
    p = tmp_path / "rig.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_every_field_has_a_range_and_a_key() -> None:
    assert set(RIG_LIMITS) == {f for f, _ in TOML_KEYS.values()}
    for lim in RIG_LIMITS.values():
        assert lim.low <= lim.high and lim.why


@pytest.mark.parametrize("key", sorted(set(TOML_KEYS) - {"gear.missing_teeth"}))
def test_range_edges_in_the_files_terms(tmp_path: Path, key: str) -> None:
    """At each bound (written in the key's units) a rig loads; just beyond, the error names
    the file and the key as written, with the bound in the key's units, never the internal
    field (the former check refused only negative values: 1e300 passed)."""
    field, per_si = TOML_KEYS[key]
    lim = RIG_LIMITS[field]
    integer = field in ("gear_teeth", "lowpass_order")
    for bound in (lim.low, lim.high):
        text = int(bound) if integer else repr(bound * per_si)
        rig = load_rig(_toml_with(tmp_path, key, text))
        assert getattr(rig, field) == pytest.approx(bound, rel=1e-15)
    beyond = [(lim.high * per_si * 10 if not integer else int(lim.high) + 1, "<=")]
    if lim.low > 0:
        beyond.append((lim.low * per_si / 10 if not integer else int(lim.low) - 1, ">="))
    else:
        beyond.append((-1e-3, ">="))
    for value, side in beyond:
        p = _toml_with(tmp_path, key, repr(value))
        with pytest.raises(RigError) as info:
            load_rig(p)
        msg = str(info.value)
        assert info.value.field == key
        assert msg.startswith(f"{p}: {key}: must be {side} ")
        bound = lim.high if side == "<=" else lim.low
        assert f"must be {side} {bound * per_si:g}," in msg
        assert re.search(rf"\b{field}\b", msg) is None or field == key.split(".")[1]
    with pytest.raises(RigError, match="not finite|expected int") as info:
        load_rig(_toml_with(tmp_path, key, "nan" if not integer else "1.5"))
    assert info.value.field == key


def test_rig_api_names_the_field() -> None:
    rig = load_rig("choi1994-case1")
    with pytest.raises(RigError) as info:
        rig.replace(rotor_mass_kg=1e300)
    assert info.value.field == "rotor_mass_kg" and "must be <= 1e+06" in str(info.value)
    with pytest.raises(RigError, match="lowpass_order: must be <= 12"):
        rig.replace(lowpass_order=1000)
    with pytest.raises(RigError, match="rotor_loss_factor: must be <= 2"):
        rig.replace(rotor_loss_factor=2.5)
    assert rig.replace(rotor_loss_factor=0.0, stator_loss_factor=2.0).rotor_loss_factor == 0


def test_lowpass_order_bound_is_what_scipy_designs_cleanly() -> None:
    """The order bound's reason: at the highest accepted order and sample rates up to 1 MHz
    the zero-phase Butterworth of ingestion is stable and gives finite samples."""
    from scipy import signal as sps

    order = int(RIG_LIMITS["lowpass_order"].high)
    x = np.random.default_rng(0).standard_normal(20000)
    for fs in (1e3, 1e5, 1e6):
        sos = sps.butter(order, 100.0, btype="lowpass", output="sos", fs=fs)
        poles = np.concatenate([np.roots(section[3:]) for section in sos])
        assert np.max(np.abs(poles)) < 1.0
        assert np.isfinite(sps.sosfiltfilt(sos, x)).all()


def test_bom_tolerated_unknown_keys_refused(tmp_path: Path) -> None:
    rig = load_rig("choi1994-case1")
    p = tmp_path / "rig.toml"
    p.write_bytes(b"\xef\xbb\xbf" + rig_to_toml(rig).encode("utf-8"))
    assert load_rig(p) == rig  # a UTF-8 byte-order mark (Windows editors) is not an error
    p.write_bytes(b"\xef\xbb\xbf" + rig_to_toml(rig).replace("[gear]", "[gear]\nmodule_mm = 1")
                  .encode("utf-8"))
    with pytest.raises(RigError) as info:
        load_rig(p)
    assert info.value.field == "gear.module_mm" and "unknown key" in str(info.value)


def test_effective_lowpass_order() -> None:
    rig = load_rig("choi1994-case1")
    assert DEFAULT_LOWPASS_ORDER == 4
    assert rig.effective_lowpass_order == rig.lowpass_order == 4
    assert rig.replace(lowpass_order=8).effective_lowpass_order == 8
    assert rig.replace(lowpass_order=None).effective_lowpass_order == DEFAULT_LOWPASS_ORDER


def test_missing_teeth_range_follows_the_teeth(tmp_path: Path) -> None:
    """0 to teeth - 3 missing positions (3 teeth left); the message names the key."""
    assert load_rig(_toml_with(tmp_path, "gear.missing_teeth", "57")).gear_missing_teeth == 57
    for bad in ("58", "-1"):
        with pytest.raises(RigError) as info:
            load_rig(_toml_with(tmp_path, "gear.missing_teeth", bad))
        assert info.value.field == "gear.missing_teeth"

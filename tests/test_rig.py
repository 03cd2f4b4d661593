"""Rig loading and validation: every bad rig.toml gives one error naming the file and key."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from rubexp._validate import RigError
from rubexp.rig import BUNDLED_RIGS, Rig, load_rig, rig_to_toml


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

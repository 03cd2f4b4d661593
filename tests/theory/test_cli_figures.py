"""``rubexp theory`` through click's CliRunner, and the theory figures' plotted data."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from rubexp.cli import main
from rubexp.rig import load_rig
from rubexp.theory import (
    crossing_frequencies,
    dynamic_stiffness,
    eccentric_band,
    full_rub,
    transitions,
)

REQUIRED = ("w_rs_plus_hz", "w_rs_minus_hz", "backward_rolling_from_hz",
            "backward_slipping_from_hz", "rolling_down_to_hz", "omega_slip_hz",
            "positive_normal_force_whirl_bands_hz")


@pytest.mark.parametrize("name", ["choi1994-case1", "choi1994-case2"])
def test_json_has_required_keys_and_matches_api(name: str) -> None:
    res = CliRunner().invoke(main, ["theory", name, "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    for k in REQUIRED:
        assert k in d
    assert d == json.loads(json.dumps(transitions(load_rig(name)).to_dict()))
    for lo, hi in d["positive_normal_force_whirl_bands_hz"]:
        assert lo >= 0 and (hi is None or hi > lo)
    if name == "choi1994-case2":
        assert d["w_rs_minus_hz"] is None and d["backward_slipping_from_hz"] is None


def test_table_shows_values_and_paper_values() -> None:
    res = CliRunner().invoke(main, ["theory", "choi1994-case1"])
    assert res.exit_code == 0, res.output
    line = next(s for s in res.output.splitlines() if s.startswith("Omega_slip"))
    assert "10.40" in line and "10.60" in line
    assert "criteria disagree" in res.output


def test_bad_rig_file_is_a_failed_input(tmp_path: Path) -> None:
    p = tmp_path / "rig.toml"
    p.write_text('name = "x"\n[rotor]\nmass_kg = -1\n')
    res = CliRunner().invoke(main, ["theory", str(p)])
    assert res.exit_code == 1
    assert str(p) in res.output and "rotor.mass_kg" in res.output
    assert "Traceback" not in res.output
    res = CliRunner().invoke(main, ["theory", "choi1994-case9"])
    assert res.exit_code == 2 and "choi1994-case1" in res.output


@pytest.mark.slow
def test_save_figures(tmp_path: Path) -> None:
    res = CliRunner().invoke(main, ["theory", "choi1994-case2", "--save-figures",
                                    str(tmp_path)])
    assert res.exit_code == 0, res.output
    for name in ("theory_forces", "theory_runout", "theory_stiffness",
                 "theory_eccentric_runout", "theory_eccentric_force"):
        for ext in ("png", "pdf"):
            assert (tmp_path / f"{name}.{ext}").stat().st_size > 1000


def test_figures_plot_the_model() -> None:
    from rubexp.report.theory_figures import (
        plot_eccentric_force,
        plot_forces,
        plot_runout,
        plot_stiffness,
    )

    rig = load_rig("choi1994-case1")
    w = np.linspace(-40, 40, 161)
    p = plot_forces(rig, whirl_hz=w)
    fr = full_rub(rig, w)
    np.testing.assert_array_equal(p.data["normal_force"][1], fr.normal_force_n)
    line = p.ax.get_lines()[0]  # what matplotlib holds equals the model too
    np.testing.assert_array_equal(line.get_ydata(), fr.normal_force_n)
    assert "choi1994-case1" in p.ax.get_title() and "(N)" in p.ax.get_ylabel()
    r = plot_runout(rig, whirl_hz=w)
    np.testing.assert_array_equal(r.data["rotor_runout"][1], fr.rotor_runout_m * 1e3)
    s = plot_stiffness(rig, whirl_hz=w)
    ww = s.data["rotor"][0]
    np.testing.assert_array_equal(s.data["stator"][1], np.abs(dynamic_stiffness(rig, ww).stator))
    assert s.marks["w_rs_plus_hz"] == crossing_frequencies(rig)[0]
    speeds = np.linspace(0, 15, 31)
    f = plot_eccentric_force(rig, speed_hz=speeds)
    band = eccentric_band(rig, speeds, np.full(31, -crossing_frequencies(rig)[0]))
    np.testing.assert_allclose(f.data["normal_force_min"][1], band.normal_force_min_n)
    # distinct line styles and markers: readable in black and white
    styles = {(ln.get_linestyle(), ln.get_marker()) for ln in p.ax.get_lines()[:2]}
    assert len(styles) == 2

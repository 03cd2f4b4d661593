"""Runouts and force of steady full rub at a given whirl; the slipping branch (issue 30).

The laws of Eq. 4-7 that hold at every whirl (force balance and the closed relative orbit), the
friction-limited and the paper's slipping branch of case 1 (the issue's 2.4/1.5 mm against
4.1/4.0 mm), the 1X the unbalance adds in contact, and the ``rubexp theory --json`` keys.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from theory_strategies import rigs

from rubexp import theory
from rubexp._validate import RubexpError
from rubexp.cli import main
from rubexp.rig import Rig, load_rig

CASE1 = load_rig("choi1994-case1")
CASE2 = load_rig("choi1994-case2")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rigs(), st.floats(-100.0, -0.1), st.floats(0.5, 60.0))
def test_runouts_obey_force_balance_and_close_the_relative_orbit(
        rig: Rig, whirl_hz: float, speed_hz: float) -> None:
    """At any whirl: ``|D_r| r_r = |D_s| r_s = |N + iT|`` (the contact force is all that acts
    on each, Eq. 1-2 without unbalance), ``|r_r - r_s| <= C <= r_r + r_s`` (the relative orbit
    is the clearance), and the 0-peak runouts are the whirl radii plus ``|U / D_rs(Omega)|``.
    Relative 1e-9: double precision through a few complex products."""
    r = theory.runouts_at_whirl(rig, whirl_hz, speed_hz)
    d = theory.dynamic_stiffness(rig, whirl_hz)
    f = math.hypot(float(r.normal_force_n), float(r.tangential_force_n))
    assert abs(complex(d.rotor)) * float(r.rotor_whirl_m) == pytest.approx(f, rel=1e-9)
    assert abs(complex(d.stator)) * float(r.stator_whirl_m) == pytest.approx(f, rel=1e-9)
    rr, rs, c = float(r.rotor_whirl_m), float(r.stator_whirl_m), float(r.relative_m)
    assert c == rig.clearance_m
    assert abs(rr - rs) <= c * (1 + 1e-9) and c <= (rr + rs) * (1 + 1e-9)
    assert rig.eccentricity_m is not None
    u = rig.rotor_mass_kg * rig.eccentricity_m * (2 * math.pi * speed_hz) ** 2
    x1 = u / abs(complex(theory.dynamic_stiffness(rig, speed_hz).combined))
    assert float(r.x1_contact_m) == pytest.approx(x1, rel=1e-9)
    assert float(r.rotor_runout_m) == pytest.approx(rr + x1, rel=1e-12)
    assert float(r.stator_runout_m) == pytest.approx(rs + x1, rel=1e-12)
    # without a speed (or an eccentricity) there is no 1X
    bare = theory.runouts_at_whirl(rig, whirl_hz)
    assert float(bare.rotor_runout_m) == rr and float(bare.x1_contact_m) == 0.0
    assert float(theory.runouts_at_whirl(rig, whirl_hz, speed_hz, eccentricity_m=0.0)
                 .rotor_runout_m) == rr


def test_case1_friction_limited_branch_beside_the_papers() -> None:
    """The issue's figures: at the friction-limited whirl (-18.23 Hz, T/N = 0.3) the rotor runs
    out 2.43 mm and the stator 1.46 mm; at the paper's -w_rs+ (-19.50 Hz) 4.12 and 4.01 mm,
    where Eq. 4-7 need T/N = 4.6, far beyond any friction."""
    f = theory.friction_limited_slipping(CASE1)
    assert f is not None
    assert float(f.whirl_hz) == theory.slipping_whirl_friction_hz(CASE1)
    assert float(f.friction_ratio) == pytest.approx(0.3, rel=1e-9)
    assert float(f.normal_force_n) > 0
    assert float(f.rotor_runout_m) * 1e3 == pytest.approx(2.43, abs=0.005)
    assert float(f.stator_runout_m) * 1e3 == pytest.approx(1.46, abs=0.005)
    p = theory.paper_slipping(CASE1)
    assert float(p.whirl_hz) == -theory.crossing_frequencies(CASE1)[0]
    assert float(p.rotor_runout_m) * 1e3 == pytest.approx(4.12, abs=0.005)
    assert float(p.stator_runout_m) * 1e3 == pytest.approx(4.01, abs=0.005)
    assert float(p.friction_ratio) > 4
    # the coefficient comes from the argument (a run's measured one) before the rig's
    bare = CASE1.replace(friction_coefficient=None)
    with pytest.raises(RubexpError, match="friction"):
        theory.friction_limited_slipping(bare)
    g = theory.friction_limited_slipping(bare, 0.25)
    assert g is not None and float(g.friction_ratio) == pytest.approx(0.25, rel=1e-9)
    assert float(g.rotor_runout_m) < float(f.rotor_runout_m)  # less friction, slower, smaller
    assert theory.friction_limited_slipping(CASE1, 0.0) is None  # nothing drives the whirl


@pytest.mark.parametrize("rig", [CASE1, CASE2], ids=["case1", "case2"])
def test_theory_json_gives_the_slipping_runouts(rig: Rig) -> None:
    res = CliRunner().invoke(main, ["theory", rig.name, "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    f = theory.friction_limited_slipping(rig)
    assert f is not None
    got = d["slipping_runout_friction_mm"]
    assert got["rotor"] == pytest.approx(float(f.rotor_runout_m) * 1e3, rel=1e-12)
    assert got["stator"] == pytest.approx(float(f.stator_runout_m) * 1e3, rel=1e-12)
    assert got["relative"] == pytest.approx(rig.clearance_m * 1e3, rel=1e-12)
    force = d["slipping_contact_force_friction_n"]
    assert force["tangential"] / force["normal"] == pytest.approx(rig.friction_coefficient)
    p = theory.paper_slipping(rig)
    assert d["slipping_runout_w_rs_plus_mm"]["rotor"] == pytest.approx(
        float(p.rotor_runout_m) * 1e3, rel=1e-12)
    assert d["slipping_contact_force_w_rs_plus_n"]["normal"] == pytest.approx(
        float(p.normal_force_n), rel=1e-12)
    # the table shows them; --friction moves the friction-limited ones
    res = CliRunner().invoke(main, ["theory", rig.name, "--friction", "0.2"])
    row = next(s for s in res.output.splitlines() if s.startswith("slipping runouts there"))
    g = theory.friction_limited_slipping(rig, 0.2)
    assert g is not None and f"rotor {float(g.rotor_runout_m) * 1e3:.2f}" in row


def test_theory_json_without_friction_or_damping() -> None:
    """No coefficient: the friction-limited keys are None; no damping: the paper's whirl is
    the undamped resonance, where the radii are infinite: None, and the JSON stays valid."""
    bare = theory.slipping_runout_json(CASE1.replace(friction_coefficient=None))
    assert bare["slipping_runout_friction_mm"] is None
    assert bare["slipping_contact_force_friction_n"] is None
    undamped = CASE1.replace(rotor_loss_factor=0.0, stator_loss_factor=0.0)
    d = theory.slipping_runout_json(undamped)
    assert d["slipping_runout_w_rs_plus_mm"]["rotor"] is None
    json.dumps(d, allow_nan=False)
    # at the friction-limited whirl, which tends to -w_rs+ without damping, as well
    assert d["slipping_runout_friction_mm"] is None or all(
        v is None or np.isfinite(v) for v in d["slipping_runout_friction_mm"].values())

"""Theory at its edges (issue 13): vanishing damping and rigs at the bounds of RIG_LIMITS.

Omega_slip used to jump as damping went to zero (10.40 Hz at the stated damping, 7.43 at half,
none from 1/10 to 1e-12, then 16.97 and 22.45: rounding noise), and ``rubexp theory`` ended
in tracebacks for rigs validation accepted. Warnings are errors here: no overflow or
invalid-value warning may escape either.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from rubexp import theory
from rubexp.cli import main
from rubexp.rig import RIG_LIMITS, Rig, load_rig, rig_to_toml

pytestmark = pytest.mark.filterwarnings("error")

CASE1 = load_rig("choi1994-case1")
#: Damping scales from twice the stated damping down over 300 decades, then none.
SCALES = [2.0, 1.5, 1.0, 0.7, 0.5, 0.4, 0.36, 0.3, 0.2, 0.1, 1e-2, 1e-3, 1e-4, 1e-6, 1e-8,
          1e-10, 1e-12, 1e-13, 1e-14, 1e-15, 1e-16, 1e-18, 1e-20, 1e-50, 1e-100, 1e-300, 0.0]


def _scaled(rig: Rig, s: float) -> Rig:
    return rig.replace(rotor_loss_factor=rig.rotor_loss_factor * s,
                       stator_loss_factor=rig.stator_loss_factor * s)


def _start_hz(rig: Rig) -> float:
    return rig.clearance_m * theory.crossing_frequencies(rig)[0] / rig.contact_radius_m


def test_omega_slip_continuous_down_to_no_damping() -> None:
    """Omega_slip falls monotonically with damping to the kinematic start C w_rs+ / a, and
    stays there down to no damping at all: backward slipping is then broken where it would
    begin, and the transitions say there is none."""
    start = _start_hz(CASE1)
    values = [theory.omega_slip_hz(_scaled(CASE1, s)) for s in SCALES]
    assert all(v is not None for v in values)
    v = np.array(values, dtype=float)
    assert v[2] == pytest.approx(10.40, abs=0.005)  # the stated damping (paper: 10.6)
    assert np.all(np.diff(v) <= 1e-9 * start)      # non-increasing as damping falls
    assert np.all(v >= start * (1 - 1e-12))
    reached = v <= start * (1 + 1e-12)
    assert reached[SCALES.index(0.3):].all() and not reached[:SCALES.index(0.36) + 1].any()
    np.testing.assert_allclose(v[reached], start, rtol=1e-12)
    for s, o_slip in zip(SCALES, values, strict=True):
        t = theory.transitions(_scaled(CASE1, s))
        assert t.omega_slip_hz == o_slip
        if o_slip <= start * (1 + 1e-12):  # slipping broken at once: none predicted
            assert t.backward_slipping_from_hz is None and t.backward_slipping_to_hz is None
        else:
            assert t.backward_slipping_from_hz is not None
            assert t.backward_slipping_to_hz == o_slip
            assert t.backward_slipping_from_hz < o_slip


def test_omega_slip_square_root_law() -> None:
    """The limit as stated in ``omega_slip_hz``: at w = -w_rs+, |D_rs| = C_rs |w|, the N band
    over the unbalance phase grows as 1 / damping and reaches 0 at
    U = M_r e Omega^2 = C w_rs+ |C_s - C_r|, so Omega_slip ~ sqrt(damping). A contact radius
    ten times case 1's lowers the kinematic start to 0.63 Hz, so the law shows over two
    decades; the first-order law is exact to second order in the damping (measured relative
    error 1.4e-2 at the stated damping, 1.4e-4 at 1/10, 6e-7 at 1/100)."""
    base = CASE1.replace(contact_radius_m=10 * CASE1.contact_radius_m)
    for s, rel in ((1.0, 0.02), (0.1, 3e-4), (0.01, 3e-6)):
        rig = _scaled(base, s)
        w = 2 * math.pi * theory.crossing_frequencies(rig)[0]
        u = rig.clearance_m * w * abs(rig.stator_damping_ns_m - rig.rotor_damping_ns_m)
        law = math.sqrt(u / (rig.rotor_mass_kg * rig.eccentricity_m)) / (2 * math.pi)
        assert theory.omega_slip_hz(rig) == pytest.approx(law, rel=rel)
    # e = 0 at w_rs+: N depends on the damping ratio only, N_0 = C A (C_s - C_r) / (C_r + C_s)
    plus = theory.crossing_frequencies(CASE1)[0]
    a = CASE1.rotor_mass_kg * (2 * math.pi * plus) ** 2 - CASE1.rotor_stiffness_n_m
    cr, cs = CASE1.rotor_damping_ns_m, CASE1.stator_damping_ns_m
    n0 = CASE1.clearance_m * a * (cs - cr) / (cr + cs)
    for s in (1.0, 1e-6, 1e-15, 1e-300):
        n = float(theory.full_rub(_scaled(CASE1, s), -plus).normal_force_n)
        assert n == pytest.approx(n0, rel=1e-6)


def test_omega_slip_is_start_when_slipping_cannot_exist() -> None:
    start = _start_hz(CASE1)
    assert theory.omega_slip_hz(CASE1, eccentricity_m=1.0) == start  # huge e: broken at once
    assert theory.omega_slip_hz(CASE1, eccentricity_m=0.0) is None   # nothing breaks it
    t = theory.transitions(CASE1.replace(eccentricity_m=0.9))
    assert t.backward_slipping_from_hz is None and t.omega_slip_hz == start


def test_transitions_continuous_as_damping_vanishes() -> None:
    """Every transition speed of case 1 tends to its undamped value (the paper's closed forms
    C f_r / a, C w_rs+ / a, C w_rs- / a) and equals it without damping."""
    keys = ("backward_rolling_from_hz", "rolling_down_to_hz", "friction_backward_slipping_from_hz",
            "slipping_whirl_friction_hz", "omega_slip_hz")
    k = CASE1.clearance_m / CASE1.contact_radius_m
    plus, minus = theory.crossing_frequencies(CASE1)
    undamped = {"backward_rolling_from_hz": k * CASE1.rotor_natural_frequency_hz,
                "rolling_down_to_hz": k * minus, "friction_backward_slipping_from_hz": k * plus,
                "slipping_whirl_friction_hz": -plus, "omega_slip_hz": k * plus}
    for s in (1e-8, 1e-12, 1e-16, 1e-100, 0.0):
        d = theory.transitions(_scaled(CASE1, s)).to_dict()
        for key in keys:
            assert d[key] == pytest.approx(undamped[key], rel=1e-6), (s, key)


# --- rigs at the edges of the accepted ranges -------------------------------------------------

_FIELDS = ("rotor_mass_kg", "rotor_natural_frequency_hz", "rotor_loss_factor",
           "contact_radius_m", "stator_mass_kg", "stator_natural_frequency_hz",
           "stator_loss_factor", "clearance_m", "eccentricity_m", "friction_coefficient")


def _corner_rigs(n: int, seed: int) -> list[Rig]:
    """Rigs with each value at its lower bound, its upper bound or log-uniform between."""
    rng = np.random.default_rng(seed)
    rigs = [Rig(name="all-low", **{f: RIG_LIMITS[f].low for f in _FIELDS}),
            Rig(name="all-high", **{f: RIG_LIMITS[f].high for f in _FIELDS})]
    while len(rigs) < n:
        kw = {}
        for f in _FIELDS:
            lo, hi, _ = RIG_LIMITS[f]
            c = int(rng.integers(3))
            kw[f] = lo if c == 0 else hi if c == 1 else float(
                10 ** rng.uniform(math.log10(max(lo, 1e-4)), math.log10(hi)))
        rigs.append(Rig(name=f"corner{len(rigs)}", **kw))
    return rigs


@pytest.mark.parametrize("rig", _corner_rigs(24, 13), ids=lambda r: r.name)
def test_theory_safe_at_accepted_edges(rig: Rig) -> None:
    """Every theory entry point on a rig validation accepts: finite JSON, no warning, no
    exception (the issue's radial_mm = 1e300 and mass_kg = 1e300 are refused by validation;
    these are the most extreme values it lets through)."""
    for criterion in ("receptance", "friction"):
        d = theory.transitions(rig, criterion).to_dict()
        json.dumps(d, allow_nan=False)  # raises on NaN or inf
    speed = np.linspace(0, 50 * max(rig.rotor_natural_frequency_hz,
                                    rig.stator_natural_frequency_hz), 64)
    for direction in ("up", "down"):
        reg = theory.regimes_at(rig, speed, direction)
        assert all(v.dtype == bool and v.shape == speed.shape for v in reg.values())
    fr = theory.full_rub(rig, np.linspace(-3, 3, 61) * theory.crossing_frequencies(rig)[0])
    for x in (fr.normal_force_n, fr.tangential_force_n, fr.friction_ratio, fr.rotor_runout_m):
        assert not np.isnan(x).any()
    w = theory.slipping_whirl_friction_hz(rig)
    assert w is None or (math.isfinite(w) and w < 0)
    o = theory.omega_slip_hz(rig)
    assert o is None or math.isfinite(o)


@pytest.mark.parametrize("rig", _corner_rigs(3, 29), ids=lambda r: r.name)
def test_theory_figures_safe_at_accepted_edges(rig: Rig) -> None:
    """All theory figures draw (an all-NaN band used to crash matplotlib's markers)."""
    import matplotlib.pyplot as plt

    from rubexp.report.theory_figures import THEORY_FIGURES

    for fn in THEORY_FIGURES.values():
        plot = fn(rig)
        plot.figure.canvas.draw()
        plt.close(plot.figure)


def test_cli_theory_at_an_edge_and_beyond(tmp_path: Path) -> None:
    rig = _corner_rigs(3, 7)[2]
    p = tmp_path / "rig.toml"
    p.write_text(rig_to_toml(rig))
    res = CliRunner().invoke(main, ["theory", str(p), "--json"])
    assert res.exit_code == 0, res.output
    json.loads(res.output)
    res = CliRunner().invoke(main, ["theory", str(p), "--save-figures", str(tmp_path / "f")])
    assert res.exit_code == 0, res.output
    assert len(list((tmp_path / "f").glob("*.png"))) >= 5
    # the inputs: a clean error naming the key, never a traceback
    text = rig_to_toml(CASE1)
    for old, new, key in (("radial_mm = 1.035", "radial_mm = 1e300", "clearance.radial_mm"),
                          ("mass_kg = 0.526", "mass_kg = 1e300", "rotor.mass_kg")):
        p.write_text(text.replace(old, new))
        res = CliRunner().invoke(main, ["theory", str(p)])
        assert res.exit_code == 1 and key in res.output and "Traceback" not in res.output
        assert res.exception is None or isinstance(res.exception, SystemExit)


def test_transitions_are_remembered_per_rig_and_handed_out_as_copies() -> None:
    """Asked again for the same rig, ``transitions`` returns an equal result without
    recomputing it, and a caller that edits its lists does not change the next answer; a
    rig with another value is computed afresh."""
    import dataclasses

    from rubexp.theory import regimes

    rig = load_rig("choi1994-case1")
    regimes._transitions.cache_clear()
    first = theory.transitions(rig)
    first.rolling_whirl_bands_hz.clear()
    again = theory.transitions(rig)
    assert regimes._transitions.cache_info().hits == 1
    assert again.rolling_whirl_bands_hz and again.to_dict() != first.to_dict()
    fresh = regimes._transitions.__wrapped__(rig, "receptance", rig.friction_coefficient)
    assert again.to_dict() == fresh.to_dict()
    stiffer = dataclasses.replace(rig, clearance_m=rig.clearance_m * 1.5)
    assert theory.transitions(stiffer).to_dict() != again.to_dict()
    assert regimes._transitions.cache_info().misses == 2

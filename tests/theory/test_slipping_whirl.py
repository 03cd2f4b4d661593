"""The friction-limited slipping whirl: T/N = mu of Eq. 4-7, its root choice, and the simulator.

Issue 12: the backward whirl at which the steady full rub needs exactly the friction available,
beside the paper's ``-w_rs+``; one definition (``slipping_whirl_friction_hz``, the former
``dry_whip_whirl_hz`` an alias), in ``transitions(...).to_dict()`` and ``rubexp theory``.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

import rubexp
from rubexp import theory
from rubexp.cli import main
from rubexp.rig import Rig, load_rig
from rubexp.sim.dynamics import Trigger
from rubexp.sim.profiles import SpeedProfile
from rubexp.sim.settings import ContactSettings

CASE1 = load_rig("choi1994-case1")
CASE2 = load_rig("choi1994-case2")


def _random_rig(rng: np.random.Generator) -> Rig:
    """A laboratory rig: masses, frequencies, damping, geometry and friction of real rigs."""
    u = rng.uniform
    return Rig(name="fresh", rotor_mass_kg=float(u(0.2, 5)),
               rotor_natural_frequency_hz=float(u(8, 60)), rotor_loss_factor=float(u(0.01, 0.1)),
               contact_radius_m=float(u(2e-3, 1.5e-2)), stator_mass_kg=float(u(0.2, 5)),
               stator_natural_frequency_hz=float(u(8, 60)),
               stator_loss_factor=float(u(0.01, 0.1)), clearance_m=float(u(3e-4, 2e-3)),
               eccentricity_m=0.0, friction_coefficient=float(u(0.1, 0.5)))


def test_case1_root_beside_w_rs_plus() -> None:
    w = theory.slipping_whirl_friction_hz(CASE1)
    plus = theory.crossing_frequencies(CASE1)[0]
    assert w == pytest.approx(-18.23, abs=0.005)
    assert -plus < w < 0  # backward, just inside the coupled natural frequency
    fr = theory.full_rub(CASE1, w)
    # the root is where the steady full rub needs exactly mu, with the stator pushed (N > 0)
    assert float(fr.friction_ratio) == pytest.approx(CASE1.friction_coefficient, rel=1e-9)
    assert float(fr.normal_force_n) > 0
    # one definition: the former name is the same function, and it takes a coefficient
    assert theory.dry_whip_whirl_hz is theory.slipping_whirl_friction_hz
    w_half = theory.slipping_whirl_friction_hz(CASE1, friction_coefficient=0.15)
    assert w_half is not None and abs(w_half) < abs(w)  # less friction: a slower whirl
    assert float(theory.full_rub(CASE1, w_half).friction_ratio) == pytest.approx(0.15, rel=1e-9)
    assert theory.slipping_whirl_friction_hz(CASE1, 0.0) is None  # nothing drives the whirl


def _brute_force_root_hz(rig: Rig, mu: float) -> float | None:
    """The lowest |w| where the needed T/N rises through +mu with N > 0, from a fine grid."""
    plus = theory.crossing_frequencies(rig)[0]
    x = np.linspace(1e-3, 4 * max(plus, rig.rotor_natural_frequency_hz,
                                  rig.stator_natural_frequency_hz), 400_001)
    fr = theory.full_rub(rig, -x)
    g = np.where(fr.normal_force_n > 0, fr.friction_ratio - mu, np.nan)
    up = np.flatnonzero((g[:-1] < 0) & (g[1:] >= 0))
    return None if up.size == 0 else -float(x[up[0] + 1])


def test_root_choice_rule_against_a_grid() -> None:
    """The documented choice (N > 0, T/N = +mu rising with |w|, the slowest such root) against
    a brute-force scan of the model on 40 random rigs; the grid spacing (1e-5 of its span)
    bounds the agreement. The former rule took a root where T/N *falls* through mu (where
    rolling starts again, a whirl the friction pushes away from) on about half of them."""
    rng = np.random.default_rng(12)
    n_some = 0
    for _ in range(40):
        rig = _random_rig(rng)
        mu = float(rig.friction_coefficient)
        got = theory.slipping_whirl_friction_hz(rig)
        want = _brute_force_root_hz(rig, mu)
        assert (got is None) == (want is None), rig
        if got is not None:
            n_some += 1
            step = 4e-5 * max(theory.crossing_frequencies(rig)[0],
                              rig.rotor_natural_frequency_hz, rig.stator_natural_frequency_hz)
            assert abs(got - want) <= 2 * step
            # it is the top of a band where rolling holds under the friction criterion
            tops = [hi for _, hi in theory.rolling_bands_hz(rig, "friction") if hi is not None]
            t = theory.transitions(rig, "friction")
            if tops and abs(tops[0] + got) < 1e-6 * abs(got):
                assert t.backward_slipping_whirl_hz == pytest.approx(got)
    assert n_some >= 10


def test_vanishing_damping_tends_to_w_rs_plus() -> None:
    """As damping vanishes T/N stays small except within the coupled resonance, so the root
    tends to -w_rs+ from inside, monotonically; a rig without damping returns that limit
    (the former squared polynomial lost the root in rounding below about 1e-8 of damping)."""
    plus = theory.crossing_frequencies(CASE1)[0]
    scales = [2.0, 1.0, 0.3, 0.1, 1e-2, 1e-4, 1e-6, 1e-9, 1e-12, 1e-15, 1e-20, 1e-100, 1e-300]
    roots = []
    for s in scales:
        rig = CASE1.replace(rotor_loss_factor=0.02 * s, stator_loss_factor=0.08 * s)
        w = theory.slipping_whirl_friction_hz(rig)
        assert w is not None and -plus <= w < 0
        roots.append(w)
    assert np.all(np.diff(roots) <= 1e-12 * plus)  # moves towards -w_rs+ as damping falls
    assert roots[-1] == pytest.approx(-plus, rel=1e-12)
    undamped = CASE1.replace(rotor_loss_factor=0.0, stator_loss_factor=0.0)
    assert theory.slipping_whirl_friction_hz(undamped) == pytest.approx(-plus, rel=1e-12)
    # the friction scheme slips there (eccentricity unknown: with one, Omega_slip breaks the
    # slipping at once without damping, see test_edges)
    t = theory.transitions(undamped.replace(eccentricity_m=None), "friction")
    assert t.backward_slipping_whirl_hz == pytest.approx(-plus, rel=1e-12)


@pytest.mark.parametrize("name", ["choi1994-case1", "choi1994-case2"])
def test_transitions_json_and_table(name: str) -> None:
    rig = load_rig(name)
    d = theory.transitions(rig).to_dict()
    w = theory.slipping_whirl_friction_hz(rig)
    assert d["slipping_whirl_friction_hz"] == w and w is not None and w < 0
    assert d["dry_whip_whirl_hz"] == w  # the former key, same value
    res = CliRunner().invoke(main, ["theory", name, "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["slipping_whirl_friction_hz"] == pytest.approx(w)
    res = CliRunner().invoke(main, ["theory", name, "--friction", "0.25"])
    assert res.exit_code == 0, res.output
    row = next(s for s in res.output.splitlines() if s.startswith("friction-limited"))
    w_25 = theory.slipping_whirl_friction_hz(rig, 0.25)
    assert w_25 is not None and w_25 != w and f"{w_25:.2f}" in row
    # without a coefficient the key is None, the row says so
    bare = rig.replace(friction_coefficient=None)
    assert theory.transitions(bare).to_dict()["slipping_whirl_friction_hz"] is None


def test_cli_friction_option_named_as_typed() -> None:
    res = CliRunner().invoke(main, ["theory", "choi1994-case1", "--friction", "50"])
    assert res.exit_code == 2
    assert "--friction" in res.output and "Traceback" not in res.output


def test_forces_figure_marks_the_root() -> None:
    from rubexp.report.theory_figures import plot_forces

    p = plot_forces(CASE1, whirl_hz=np.linspace(-40, 40, 81))
    w = theory.slipping_whirl_friction_hz(CASE1)
    assert p.marks["slipping_whirl_friction_hz"] == w
    assert any(np.allclose(ln.get_xdata(), w) for ln in p.ax.get_lines())


# --- against the simulator -------------------------------------------------------------------

#: Speed of the simulated slipping, as a fraction above the slip onset C |w*| / a.
MARGIN = 0.05


def _mean_whirl_hz(motion) -> float:  # noqa: ANN001
    """Mean whirl of the relative orbit ``z_r - z_s``: its unwrapped angle over the window."""
    d = motion.rotor_m - motion.stator_m
    theta = np.unwrap(np.angle(d))
    return float((theta[-1] - theta[0]) / (2 * math.pi * (motion.time_s[-1] - motion.time_s[0])))


def _plan(rig: Rig, margin: float) -> tuple[float, float, float] | None:
    """(root, rolling speed, slipping speed) for a run-up from rolling into slip, or None when
    the theory says the rig cannot show it: no root; rolling does not reach the root; at
    the slipping speed rolling holds again (another band); or the theory's rigid contact
    does not describe the default penalty contact (N / k_c above 1 % of C)."""
    w = theory.slipping_whirl_friction_hz(rig)
    if w is None:
        return None
    bands = theory.rolling_bands_hz(rig, "friction")
    first = [lo for lo, hi in bands if hi is not None and abs(hi + w) <= 1e-6 * abs(w)]
    w1 = abs(w) / (1 - margin)
    if not first or any(lo <= w1 <= (math.inf if hi is None else hi) for lo, hi in bands):
        return None
    k_c = ContactSettings().contact_stiffness_n_m
    if float(theory.full_rub(rig, w).normal_force_n) / k_c > 0.01 * rig.clearance_m:
        return None
    to_speed = rig.clearance_m / rig.contact_radius_m
    return w, to_speed * 0.5 * (first[0] + abs(w)), to_speed * w1


def _run_up(rig: Rig, rolling_hz: float, slipping_hz: float):  # noqa: ANN202
    """Backward rolling started by a tap at ``rolling_hz`` (settling), a 1 s run-up to
    ``slipping_hz``, 5 s there, then the 2 s returned."""
    prof = SpeedProfile.piecewise([-6.0, -5.0], [rolling_hz, slipping_hz])
    motion, _ = rubexp.simulate_motion(rig, prof, 2.0, settle_s=8.0, output_rate_hz=4000.0,
                                       triggers=[Trigger(-7.5, backward_whirl=True)])
    return motion


def _slipped(motion) -> bool:  # noqa: ANN001
    return bool(motion.in_contact.all() and (motion.regime == 4).all())  # backward_slipping


def _slipping_rigs(margin: float, n: int = 4) -> list[tuple[Rig, tuple, object]]:
    """The first ``n`` rigs of the seeded draw that the theory says can slip ``margin`` above
    their onset and that do slip there (judged by contact and regime labels only), each with
    its plan and simulated motion; at most 10 admissible rigs are tried."""
    rng = np.random.default_rng(2024)
    out: list[tuple[Rig, tuple, object]] = []
    tried = 0
    while len(out) < n:
        rig = _random_rig(rng)
        plan = _plan(rig, margin)
        if plan is None:
            continue
        tried += 1
        assert tried <= 10, f"fewer than {n} of 10 admissible rigs slip"
        motion = _run_up(rig, plan[1], plan[2])
        if _slipped(motion):
            out.append((rig, plan, motion))
    return out


@pytest.fixture(scope="module")
def fresh_slipping() -> list[tuple[Rig, float, float]]:
    """The first 4 rigs of a seeded draw that the theory says can slip and that do slip.

    Of the rigs the theory admits, about 4 in 10 leave contact instead of slipping (9 of the
    first 24: the steady slip is linearly unstable, and on those the motion breaks contact);
    the test needs a slipping whirl to compare with, so it keeps the rigs that slip (judged by
    contact and regime labels only, never by the whirl) and asserts that enough do.
    """
    return [(rig, plan[0], _mean_whirl_hz(motion))
            for rig, plan, motion in _slipping_rigs(MARGIN)]


def test_simulated_slipping_whirl_is_the_friction_root(fresh_slipping) -> None:  # noqa: ANN001
    """Within 2 % of the whirl the simulator settles in, at 5 % above the slip onset.

    Why 2 %: the root is the steady slip of Eq. 4-7, which is linearly unstable
    (``full_rub_stability``: growth rates 11-115 /s on the rigs of this draw); the simulated
    dry whip is a stick-slip cycle about it whose mean whirl lags the root by an amount that
    grows with the speed above the onset C |w*| / a. Measured at 5 % above it: 0.06-1.53 % on
    the 15 rigs of the first 24 of this draw that slip (0.2-0.7 % on case 1); at 10 % above
    it 0.6-3.9 %, at 15 % 2.6-5.2 %. The penalty contact's compliance is not what shifts it:
    T/N of Eq. 4-7 does not depend on the contact radius, which the compliance enlarges by
    N / k_c (0.2-1.0 % of C here), and ten times the default contact stiffness moves the
    simulated whirl by 0.22 % at most. The mean over the 2 s window is reproducible to 0.12 %
    (its two halves). 2 % covers the cycle's lag at this speed (1.5 %) and that scatter.
    """
    assert len(fresh_slipping) >= 3
    for rig, root, whirl in fresh_slipping:
        assert whirl == pytest.approx(root, rel=0.02), rig


def test_case1_simulated_slipping_whirl() -> None:
    """Case 1 as bundled (e = 0.5 mm) slipping at 7 Hz, a run-up past the friction onset at
    5.90 Hz, and without eccentricity at 5 % above the onset: within 2 % of -18.23 Hz (the
    issue's -18.0 Hz; measured -18.10 and -18.19 Hz; the tolerance as argued above).
    Rolling at 7 Hz would be -21.6 Hz."""
    root = theory.slipping_whirl_friction_hz(CASE1)
    onset = CASE1.clearance_m * abs(root) / CASE1.contact_radius_m
    rolling = CASE1.clearance_m * 13.0 / CASE1.contact_radius_m  # |w| = 13 Hz: rolling holds
    for rig, speed in ((CASE1, 7.0), (CASE1.replace(eccentricity_m=0.0), onset / (1 - MARGIN))):
        motion = _run_up(rig, rolling, speed)
        assert _slipped(motion)
        assert _mean_whirl_hz(motion) == pytest.approx(root, rel=0.02)


# --- the runouts of steady slipping (issue 30) -------------------------------------------------

#: Speed of the slipping whose runouts are compared, as a fraction above the slip onset: the
#: steady slip of Eq. 4-7 is linearly unstable and the simulator slips in a stick-slip cycle
#: about it, which swings the orbit's radius more the farther above the onset it runs.
STEADY_MARGIN = 0.02


@pytest.fixture(scope="module")
def steady_slipping() -> list[tuple[Rig, object]]:
    """Case 1 as bundled (e = 0.5 mm) at 6.0 Hz (1.7 % above the onset at 5.90 Hz), and the
    first 4 rigs of a seeded draw that the theory says can slip and that do slip, at
    ``STEADY_MARGIN`` above their onset, each with its simulated motion."""
    rolling = CASE1.clearance_m * 13.0 / CASE1.contact_radius_m
    out: list[tuple[Rig, object]] = [(CASE1, _run_up(CASE1, rolling, 6.0))]
    out.extend((rig, motion) for rig, _, motion in _slipping_rigs(STEADY_MARGIN))
    return out


def test_simulated_slipping_runouts_are_eq7_at_the_simulated_whirl(steady_slipping) -> None:  # noqa: ANN001
    """Rotor and stator 0-peak runouts (as the pipeline measures them, the 99 % radius of
    the orbit about its mean) within 5 % of Eq. 7 at the whirl the simulator slips at, plus
    the 1X in contact (``|U / D_rs(Omega)|``, case 1); the mean radius within 1.5 %.

    Measured at 2 % above the onset on the 16 rigs of the first 24 admissible ones of this
    draw that slip: 0-peak +0.8 to +2.4 % (rotor) and +1.1 to +2.0 % (stator), mean radius
    +0.1 to +1.0 %; case 1 as bundled +0.1 % and +1.3 %. The mean radius is above Eq. 7 by the
    penalty contact's compliance: the radii scale with the clearance, which the contact
    enlarges by ``N / k_c`` (0.2-1 % of C here, see ``_plan``); the 0-peak is above the mean
    by the stick-slip cycle's swing of the radius (at 5 % above the onset up to +4.8 %).
    The whirl the rig slips at sets the runouts: Eq. 7 at the friction-limited whirl itself
    misses case 1 by -7 % (rotor) and -12 % (stator), as the bundled sample does (its
    eccentricity slows the whirl to -18.05 Hz from -18.23 Hz), and fresh rigs by up to 10 %
    (the radii are steep near ``w_rs+``; the cycle's mean whirl lags the root by 0.02-0.9 %).
    """
    from rubexp.analysis.features import orbit_runout

    assert len(steady_slipping) == 5
    for rig, motion in steady_slipping:
        w = _mean_whirl_hz(motion)
        speed = float(np.mean(motion.speed_hz))
        want = theory.runouts_at_whirl(rig, w, speed)
        for z, r_want, r_whirl in ((motion.rotor_m, want.rotor_runout_m, want.rotor_whirl_m),
                                   (motion.stator_m, want.stator_runout_m,
                                    want.stator_whirl_m)):
            assert orbit_runout(z)[0] == pytest.approx(float(r_want), rel=0.05), rig
            if rig.eccentricity_m == 0.0:
                mean_r = float(np.mean(np.abs(z - z.mean())))
                assert mean_r == pytest.approx(float(r_whirl), rel=0.015), rig

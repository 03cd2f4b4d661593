"""The penalty contact's penetration: measured, warned about, refused (issue 13).

Levels (derived in :mod:`rubexp.sim.penetration`): warn above 3 % of C sustained (window mean)
or sqrt(3 %) = 17 % at a peak; refuse from a whole clearance. On the code before, none of this
existed: C = 1 um ran silently at any penetration (each test below fails there).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from rubexp._validate import SettingsError
from rubexp.rig import load_rig
from rubexp.sim.dynamics import SimState, simulate_motion
from rubexp.sim.penetration import (
    REFUSE_PENETRATION_FRACTION,
    WARN_IMPACT_FRACTION,
    WARN_PENETRATION_FRACTION,
    Penetration,
    PenetrationWarning,
    measure_penetration,
    stiffness_needed,
)
from rubexp.sim.profiles import SpeedProfile
from rubexp.sim.sensors import SensorSettings, measure
from rubexp.sim.settings import ContactSettings

CASE1 = load_rig("choi1994-case1")
TINY = CASE1.replace(clearance_m=1e-6)  # the 1 um clearance
SOFT = ContactSettings(contact_stiffness_n_m=1e6)
SAMPLES = Path(__file__).resolve().parents[2] / "data_samples"


def _quiet(*args, **kw):  # noqa: ANN002, ANN003, ANN202
    with warnings.catch_warnings():
        warnings.simplefilter("error", PenetrationWarning)
        return simulate_motion(*args, **kw)


def test_levels_are_the_derived_ones() -> None:
    assert WARN_PENETRATION_FRACTION == 0.03
    assert WARN_IMPACT_FRACTION == pytest.approx(0.03 ** 0.5)
    assert REFUSE_PENETRATION_FRACTION == 1.0


def test_measures_peak_and_window_mean() -> None:
    # a 1 % step in contact for 0.1 s of a 1 s record at 1 kHz, 0.25 s windows: peak 1 %,
    # the window mean 0.1 / 0.25 of it
    n = 1000
    contact = np.zeros(n, dtype=bool)
    contact[300:400] = True
    rel = np.where(contact, 1.01e-3, 0.5e-3).astype(complex)
    p = measure_penetration(rel, contact, 1e-3, 1000.0, 0.25)
    assert p.max_fraction == pytest.approx(0.01)
    assert p.sustained_fraction == pytest.approx(0.01 * 0.1 / 0.25)
    # out of contact, |z| > C is no penetration (a stator-free rotor beyond C)
    assert measure_penetration(2 * rel, np.zeros(n, dtype=bool), 1e-3, 1000.0) == \
        Penetration(0.0, 0.0, 0.0)


def test_tiny_clearance_warns_and_the_truth_says_how_deep() -> None:
    # 10 Hz: the rotor 32 % of C into the stator at peaks, 9.7 % sustained
    with pytest.warns(PenetrationWarning, match=r"contact_stiffness_n_m >= [0-9.e+]+ N/m"):
        motion, _ = simulate_motion(TINY, SpeedProfile.steady(10.0), 0.5)
    frac = motion.attrs["max_penetration_fraction_c"]
    assert WARN_IMPACT_FRACTION < frac < REFUSE_PENETRATION_FRACTION
    assert motion.attrs["window_penetration_fraction_c"] > WARN_PENETRATION_FRACTION
    assert motion.attrs["max_penetration_m"] == pytest.approx(frac * TINY.clearance_m)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PenetrationWarning)
        rec = measure(motion, TINY, SensorSettings(), np.random.default_rng(0),
                      sample_rate_hz=4000.0, warmup_s=0.1)
    assert rec.truth().attrs["max_penetration_fraction_c"] == frac


def test_no_contact_model_is_refused_with_a_stiffness_that_works() -> None:
    # 1e6 N/m at 1 um and 10 Hz: the rotor 1.45 C into the stator
    with pytest.raises(SettingsError, match="no contact model") as info:
        _quiet(TINY, SpeedProfile.steady(10.0), 0.5, settings=SOFT)
    assert info.value.field == "contact_stiffness_n_m"
    m = re.search(r"contact_stiffness_n_m >= ([0-9.e+]+) N/m", str(info.value.expected))
    assert m is not None
    k = float(m.group(1))
    assert k > SOFT.contact_stiffness_n_m
    # the stiffness suggested really brings it under both warning levels: no warning
    motion, _ = _quiet(TINY, SpeedProfile.steady(10.0), 0.5,
                       settings=ContactSettings(contact_stiffness_n_m=k))
    assert motion.attrs["max_penetration_fraction_c"] < WARN_IMPACT_FRACTION
    assert motion.attrs["window_penetration_fraction_c"] < WARN_PENETRATION_FRACTION


def test_a_rotor_driven_through_the_stator_names_the_stiffness() -> None:
    # 15 Hz at 1e6 N/m: beyond the divergence guard (3 C) before any sample is judged
    with pytest.raises(SettingsError, match="diverged") as info:
        _quiet(TINY, SpeedProfile.steady(15.0), 0.5, settings=SOFT)
    assert info.value.field == "contact_stiffness_n_m"
    assert "contact_stiffness_n_m >=" in str(info.value.expected)


def test_suggested_stiffness_scalings() -> None:
    # sustained ~ 1/k, peaks ~ 1/sqrt(k); rounded up to two digits; nothing when under
    assert stiffness_needed(1e7, Penetration(0.0, 0.1, 0.06)) == pytest.approx(2e7)
    assert stiffness_needed(1e7, Penetration(0.0, 0.34, 0.0)) == pytest.approx(
        4.0e7, rel=0.03)
    assert stiffness_needed(1e7, Penetration(0.0, 0.01, 0.01)) == 1e7


@pytest.mark.parametrize(("speed_hz", "warns"), [(16.0, False), (20.0, True)])
def test_soft_contacts_are_legitimate(speed_hz: float, warns: bool) -> None:
    # 1e6 N/m rolling on case 1: a compliance of 2.7 % of C at 16 Hz (no warning) and 4.3 %
    # at 20 Hz (a warning), never a refusal
    rig0 = CASE1.replace(eccentricity_m=0.0)
    kw = dict(settle_s=1.0, initial_state=SimState.backward_whirl(rig0, speed_hz),
              settings=SOFT)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        motion, _ = simulate_motion(rig0, SpeedProfile.steady(speed_hz), 0.3, **kw)
    assert motion.in_contact.all()
    assert any(issubclass(w.category, PenetrationWarning) for w in seen) == warns
    assert 0.01 < motion.attrs["window_penetration_fraction_c"] < 0.07


def test_stator_free_rotor_beyond_the_clearance_does_not_penetrate() -> None:
    # no stator, no ring: a free orbit of 4.4 C near the critical speed is no penetration
    # (the old attribute was max |z_r - z_s| - C over all samples: 3.4 C here)
    motion, _ = _quiet(CASE1, SpeedProfile.steady(11.0), 0.5, settle_s=2.0,
                       stator_present=False)
    assert np.max(np.abs(motion.rotor_m)) > 4 * CASE1.clearance_m
    assert motion.attrs["max_penetration_m"] == 0.0
    assert motion.attrs["max_penetration_fraction_c"] == 0.0


def test_simulate_run_warns_once_per_run(tmp_path: Path) -> None:
    from rubexp.sim.sweeps import simulate_run

    rig0 = CASE1.replace(eccentricity_m=0.0)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        out = simulate_run(rig0, tmp_path / "run", speeds_hz=(19.0, 20.0), sweep="up",
                           duration_s=0.3, min_revolutions=0, settle_s=0.5, baseline=False,
                           backward_trigger_hz=19.0, sim_settings=SOFT)
    pen = [w for w in seen if issubclass(w.category, PenetrationWarning)]
    assert len(pen) == 1
    assert "of 2 records" in str(pen[0].message)
    from rubexp.io import read_run

    fracs = [r.truth().attrs["window_penetration_fraction_c"] for r in read_run(out).records]
    assert max(fracs) > WARN_PENETRATION_FRACTION


def test_default_stiffness_does_not_warn_on_the_paper_rigs() -> None:
    # the documented levels of the default 1e7 N/m on the samples: < 0.5 % sustained, < 4 %
    # at a peak, so both stay under the warning levels
    if not SAMPLES.is_dir():
        pytest.skip("data_samples not generated")
    from rubexp.io import read_run

    for case in ("choi1994-case1", "choi1994-case2"):
        run = read_run(SAMPLES / case)
        for rec in run.records:
            a = rec.truth().attrs
            assert a["window_penetration_fraction_c"] < 0.005
            assert a["max_penetration_fraction_c"] < 0.04

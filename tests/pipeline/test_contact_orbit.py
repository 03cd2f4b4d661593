"""The contact orbit (relative orbit over the settled stretch, acquisition low-pass undone) is
as good at the stretch's ends as in its middle.

Dividing the low-pass out over the stretch alone made the FFT's period jump ring through the
first and last tenth of it: on a steady backward-rolling record whose true relative radius is
constant to 1e-4 C, the measured one spread over 0.47-1.30 C there against 0.97-1.03 C in the
middle, and the contact judgement, finding the data far wider than its noise model, put the
confidence of 47 of the 74 case-1 windows near 0.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import rubexp
from rubexp.pipeline import record_work  # noqa: F401  (registers the products)
from rubexp.pipeline.graph import Context
from rubexp.pipeline.settings import ProcessSettings


@pytest.fixture(scope="module")
def rolling_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return rubexp.simulate_run("choi1994-case1", tmp_path_factory.mktemp("roll") / "run",
                               speeds_hz=[5.0], sweep="up", baseline=False,
                               backward_trigger_hz=4.0, sample_rate_hz=4800.0, seed=3,
                               truth_detail="full")


def _spread(rho: np.ndarray) -> float:
    lo, hi = np.percentile(rho, [1, 99])
    return float(hi - lo)


def test_the_contact_orbit_rings_no_more_at_its_ends_than_in_its_middle(
        rolling_run: Path) -> None:
    run = rubexp.read_run(rolling_run)
    rec = run.records[0]
    truth = rec.truth().arrays
    C = run.rig.clearance_m
    true_rho = np.abs((truth["rotor_x_m"] - truth["stator_x_m"])
                      + 1j * (truth["rotor_y_m"] - truth["stator_y_m"])) / C
    assert _spread(true_rho) < 1e-3  # rolling at the bore: the truth's radius is constant
    rctx = Context("record", Context("run", rig=run.rig, settings=ProcessSettings(),
                                     baseline=[]), raw_record=rec)
    (i0, i1), = rctx.get("windows").bounds
    wctx = Context("window", rctx, bounds=(i0, i1))
    assert wctx.get("stretch").settled
    rho = np.abs(wctx.get("contact_orbit")) / C
    tenth = rho.size // 10
    middle = max(_spread(rho[k * tenth:(k + 1) * tenth]) for k in range(1, 9))
    # the ends may be as noisy as the noisiest middle tenth, not more (before: 7x and 3x it)
    assert _spread(rho[:tenth]) <= 1.2 * middle
    assert _spread(rho[-tenth:]) <= 1.2 * middle
    # and the window's contact judgement trusts what it sees
    assert wctx.get("contact").state.state == "full"
    assert wctx.get("contact").state.confidence > 0.5


@pytest.fixture(scope="module")
def humming_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Steady backward rolling read through a shock accelerometer of 1 mV/g whose cable picks
    up 3 mV of 50 Hz hum: 3 g, which integrates to 0.3 mm (0.29 C) of "stator motion"."""
    from rubexp.sim.sensors import SensorSettings

    return rubexp.simulate_run("choi1994-case1", tmp_path_factory.mktemp("hum") / "run",
                               speeds_hz=[5.0], sweep="up", baseline=False,
                               backward_trigger_hz=4.0, sample_rate_hz=4800.0, seed=3,
                               sensor_settings=SensorSettings(acc_sensitivity_v_per_g=1e-3,
                                                              hum_hz=50.0, hum_v=3e-3))


def test_the_accelerometers_hum_is_no_stator_motion(humming_run: Path) -> None:
    """The hum made the relative radius beat at the whirl +- 50 Hz over 0.66-1.35 C and the
    rolling window came out ``partial_rub`` at confidence 0; without it the radius is the
    bore's again, and the window rolls."""
    run = rubexp.read_run(humming_run)
    rctx = Context("record", Context("run", rig=run.rig, settings=ProcessSettings(),
                                     baseline=[]), raw_record=run.records[0])
    removed = rctx.get("mains_hum").removed
    assert [round(line.frequency_hz) for line in removed] == [50]
    assert removed[0].stator_m == pytest.approx(0.3e-3, rel=0.2)
    (i0, i1), = rctx.get("windows").bounds
    wctx = Context("window", rctx, bounds=(i0, i1))
    rho = np.abs(wctx.get("contact_orbit")) / run.rig.clearance_m
    assert _spread(rho) < 0.1  # the noise's 1-99 % span; the hum's alone is 0.6 C
    res = rubexp.process_run(humming_run, only=["whirl", "regime"])
    row = res.table.iloc[0]
    assert row["regime"] == "backward_rolling"
    assert row["confidence"] > 0.9
    assert row["mains_hum_removed_hz"] == pytest.approx(50.0, abs=0.05)
    assert row["mains_hum_removed_mm"] == pytest.approx(0.3, rel=0.2)

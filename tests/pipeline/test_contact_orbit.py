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

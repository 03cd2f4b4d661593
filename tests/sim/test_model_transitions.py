"""The model's own transitions (rubexp.sim.model_transitions) against long steady simulations.

Each located edge of case 1 is checked on its own: a state on the branch (a tap, settled well
inside the branch) is stepped to the edge's speed plus and minus twice its stated error and
settled for 10 rotor decay times (3.3 times the continuation's settling, about 14 s): on the
branch's side it must still hold, beyond the edge it must have left. A stated error too small
for the settling it came from fails here.
"""

from __future__ import annotations

import math

import pytest

from rubexp.rig import load_rig
from rubexp.sim.continuation import ContinuationSettings, Step, settle_time_s, step_to
from rubexp.sim.model_transitions import model_transitions, on_rolling_line

pytestmark = pytest.mark.slow

CASE1 = load_rig("choi1994-case1")
SETTINGS = ContinuationSettings()
#: Settling of the check, in units of the continuation's (10 rotor decay times for case 1).
LONG = 10.0 / SETTINGS.settle_time_constants


@pytest.fixture(scope="module")
def model():  # noqa: ANN201
    return model_transitions(CASE1, SETTINGS)


def _rolling(step: Step) -> bool:
    return step.share("backward_rolling") >= 0.9


def _slipping(step: Step) -> bool:
    return step.share("backward_slipping") >= 0.9


# (key, seed speed offset from the edge (tapped there), the branch's side (+1 above), holds)
CASES = [
    ("backward_rolling_from_hz", +0.5, +1, _rolling),
    ("backward_rolling_to_hz", -0.5, -1, _rolling),
    ("omega_slip_hz", -1.5, -1, _slipping),
    ("rolling_down_to_hz", +1.0, +1, on_rolling_line(CASE1)),
]


@pytest.mark.parametrize(("key", "seed_offset", "side", "holds"), CASES,
                         ids=[c[0] for c in CASES])
def test_edges_agree_with_long_steady_simulations(model, key, seed_offset, side,  # noqa: ANN001
                                                  holds) -> None:
    value = getattr(model, key)
    err = model.error_hz[key]
    assert value is not None and math.isfinite(err) and err < SETTINGS.step_hz
    seed = step_to(CASE1, value + seed_offset, None, SETTINGS, tap=True)
    assert holds(seed), f"the tap at {seed.speed_hz:.2f} Hz is not on the branch"
    inside = value + side * 2 * err
    beyond = value - side * 2 * err
    kept = step_to(CASE1, inside, seed.state, SETTINGS, from_hz=seed.speed_hz,
                   settle_factor=LONG)
    lost = step_to(CASE1, beyond, seed.state, SETTINGS, from_hz=seed.speed_hz,
                   settle_factor=LONG)
    assert holds(kept), f"{key}: left the branch at {inside:.3f} Hz ({kept.regime})"
    assert not holds(lost), f"{key}: still on the branch at {beyond:.3f} Hz"


def test_values_beside_the_measured_sample_and_the_paper(model) -> None:  # noqa: ANN001
    # the simulator's own steady branches, not the paper's e = 0 criteria (3.78, 6.33,
    # 10.40, 10.99 Hz): where the bundled case-1 sample saw them (its brackets, 0.5 Hz steps)
    assert 4.0 <= model.backward_rolling_from_hz <= 4.5
    assert 5.5 <= model.backward_rolling_to_hz <= 6.0
    assert model.backward_slipping_from_hz == model.backward_rolling_to_hz
    assert 9.0 <= model.omega_slip_hz <= 9.5
    assert 8.5 <= model.rolling_down_to_hz <= 9.0
    # the slipping whirl locks below w_rs+ (19.5 Hz), near the friction-limited -18.23 Hz
    assert -18.5 < model.backward_slipping_whirl_hz < -17.5
    # out of contact the model is the Jeffcott rotor: its free band is the analytic one
    from rubexp.theory import free_contact_band_hz

    lo, hi = free_contact_band_hz(CASE1)
    got = model.free_contact_band_hz
    err = model.error_hz["free_contact_band_hz"]
    assert abs(got[0] - lo) <= err[0] and abs(got[1] - hi) <= err[1]
    d = model.to_dict()
    assert d["criterion"] == "model" and set(d["error_hz"]) >= {
        "backward_rolling_from_hz", "omega_slip_hz", "rolling_down_to_hz"}
    assert settle_time_s(CASE1, SETTINGS) == pytest.approx(
        3 * 2 / (0.02 * 2 * math.pi * 11.7))

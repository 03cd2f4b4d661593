"""Measured transition speeds from a results table (hand-made tables with known answers)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rubexp._validate import RubexpError
from rubexp.analysis.transitions import (
    TRANSITION_KEYS,
    measured_transitions,
    sweep_directions,
    transition_table,
)
from rubexp.record import REGIMES

A_OVER_C = 3.2 / 1.035  # case 1 rolling ratio a / C


def _paper_case1_table() -> pd.DataFrame:
    """A stepped run shaped like the paper's case 1 (Fig. 10): 1 Hz steps up then down."""
    rows = []
    up = np.arange(2.0, 19.0, 1.0)
    for s in up:
        if s < 4:
            reg, w = "no_rub", s
        elif s < 7:
            reg, w = "backward_rolling", -A_OVER_C * s
        elif s < 16:
            reg, w = "backward_slipping", -19.5 + 0.01 * s
        else:
            reg, w = "partial_rub", s
        rows.append({"record": f"up_{s:g}", "window": 0, "speed_hz": s, "whirl_hz": w,
                     "regime": reg, "sweep_direction": "up"})
    for s in up[::-1]:
        if s >= 11:
            reg, w = "backward_rolling", -A_OVER_C * s
        elif s >= 7:
            reg, w = "backward_slipping", -19.4
        elif s >= 4:
            reg, w = "backward_rolling", -A_OVER_C * s
        else:
            reg, w = "no_rub", s
        rows.append({"record": f"down_{s:g}", "window": 0, "speed_hz": s, "whirl_hz": w,
                     "regime": reg, "sweep_direction": "down"})
    return pd.DataFrame(rows)


def test_paper_shaped_run_gives_the_tabulated_speeds() -> None:
    m = measured_transitions(_paper_case1_table())
    # exact: the table is built on a 1 Hz grid, transitions are grid points
    assert m.backward_rolling_from_hz == 4.0
    assert m.brackets["backward_rolling_from_hz"] == (3.0, 4.0)
    assert m.backward_slipping_from_hz == 7.0
    assert m.brackets["backward_slipping_from_hz"] == (6.0, 7.0)
    assert m.omega_slip_hz == 15.0
    assert m.brackets["omega_slip_hz"] == (15.0, 16.0)
    # on the way down rolling holds from 18 to 11 Hz, then slipping: the lower rolling stretch
    # (6..4 Hz) must not count
    assert m.rolling_down_to_hz == 11.0
    assert m.brackets["rolling_down_to_hz"] == (10.0, 11.0)
    # median |whirl| of slipping rows: all lie within 19.4-19.35..19.43
    assert m.w_rs_plus_hz == pytest.approx(19.4, abs=0.06)
    assert m.backward_rolling_to_hz == 6.0
    assert m.regime_bands_hz["up"]["partial_rub"] == (16.0, 18.0)
    assert m.free_contact_band_hz == (16.0, 18.0)
    assert m.forward_whirl_bands_hz == ()
    assert m.n_windows == 34


def test_stretches_stop_at_the_first_other_regime() -> None:
    df = pd.DataFrame({"speed_hz": [4.0, 5.0, 6.0, 7.0, 8.0, 9.0],
                       "regime": ["backward_rolling", "backward_rolling", "backward_slipping",
                                  "partial_rub", "backward_rolling", "backward_rolling"],
                       "whirl_hz": -1.0, "sweep_direction": "up"})
    m = measured_transitions(df)
    # the second rolling stretch (8-9 Hz) is not the end of the first
    assert m.backward_rolling_to_hz == 5.0
    assert m.brackets["backward_rolling_to_hz"] == (5.0, 6.0)
    assert m.omega_slip_hz == 6.0


def test_rows_without_direction_count_as_run_up() -> None:
    df = _paper_case1_table()
    df = df[df["sweep_direction"] == "up"].drop(columns="sweep_direction")
    m = measured_transitions(df)
    assert m.backward_rolling_from_hz == 4.0
    assert m.rolling_down_to_hz is None


def test_ramp_direction_from_window_speeds() -> None:
    df = pd.DataFrame({"record": ["r"] * 3 + ["c"] * 3, "t_start_s": [0, 1, 2] * 2,
                       "speed_hz": [5.0, 6.0, 7.0, 7.0, 6.0, 5.0],
                       "whirl_hz": [1.0] * 6, "regime": ["no_rub"] * 6,
                       "sweep_direction": ["ramp"] * 6})
    assert list(sweep_directions(df)) == ["up"] * 3 + ["down"] * 3


def test_table_against_prediction() -> None:
    m = measured_transitions(_paper_case1_table())
    pred = {"backward_rolling_from_hz": 3.78, "backward_slipping_from_hz": 6.31,
            "omega_slip_hz": 10.4, "rolling_down_to_hz": 11.03, "w_rs_plus_hz": 19.5}
    t = transition_table(m, pred).set_index("key")
    assert list(t.index) == list(TRANSITION_KEYS)
    assert t.loc["backward_rolling_from_hz", "within_bracket"]  # 3 <= 3.78 <= 4
    assert t.loc["backward_slipping_from_hz", "within_bracket"]  # 6 <= 6.31 <= 7
    assert not t.loc["omega_slip_hz", "within_bracket"]  # 10.4 outside [15, 16]
    assert not t.loc["rolling_down_to_hz", "within_bracket"]  # 11.03 outside [10, 11]
    assert t.loc["omega_slip_hz", "difference_hz"] == pytest.approx(15.0 - 10.4)
    # bands: the predicted band overlapping the measured one is compared, edge by edge
    t3 = transition_table(m, {"free_contact_band_hz": [9.6, 16.27],
                              "forward_whirl_bands_hz": [[1.0, 2.0], [22.9, None]]}
                          ).set_index("key")
    assert t3.loc["free_contact_band_hz.low", "predicted_hz"] == 9.6
    assert t3.loc["free_contact_band_hz.high", "measured_hz"] == 18.0
    assert math.isnan(t3.loc["forward_whirl_bands_hz.low", "measured_hz"])
    # a key the theory lacks is NaN, not an error
    t2 = transition_table(m, {}).set_index("key")
    assert math.isnan(t2.loc["omega_slip_hz", "predicted_hz"])


def test_bad_tables_are_refused_with_the_source_named() -> None:
    with pytest.raises(RubexpError, match="results.csv.*regime"):
        measured_transitions(pd.DataFrame({"speed_hz": [1.0], "whirl_hz": [1.0]}),
                             source="results.csv")
    with pytest.raises(RubexpError, match="unknown regime"):
        measured_transitions(pd.DataFrame({"speed_hz": [1.0], "whirl_hz": [1.0],
                                           "regime": ["rolling"]}))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(0.5, 30.0), st.sampled_from(REGIMES),
                          st.sampled_from(["up", "down"])), min_size=1, max_size=40),
       st.randoms(use_true_random=False))
def test_laws_first_last_and_order_independence(rows, rnd) -> None:
    df = pd.DataFrame(rows, columns=["speed_hz", "regime", "sweep_direction"])
    df["whirl_hz"] = -1.0
    m = measured_transitions(df)
    up = df[df["sweep_direction"] == "up"]  # never empty of up rows here unless all are down
    slip = up[up["regime"] == "backward_slipping"]["speed_hz"]
    if len(slip):
        assert m.backward_slipping_from_hz == slip.min()
        assert m.omega_slip_hz in set(slip)
        assert m.backward_slipping_from_hz <= m.omega_slip_hz
        # the stretch: every run-up row above its start (where one slipping row suffices)
        # up to its end slips
        inside = up[(up["speed_hz"] > m.backward_slipping_from_hz)
                    & (up["speed_hz"] <= m.omega_slip_hz)]
        assert (inside["regime"] == "backward_slipping").all()
    else:
        assert m.backward_slipping_from_hz is None and m.omega_slip_hz is None
    idx = list(range(len(df)))
    rnd.shuffle(idx)
    assert measured_transitions(df.iloc[idx]).to_dict() == m.to_dict()


def test_slipping_on_the_rolling_line_does_not_end_the_coast_down_stretch() -> None:
    """Coast-down 20 -> 8 Hz rolling, but at 19 Hz one row slips by 2 % (still on the line)."""
    rows = []
    for s in np.arange(20.0, 7.0, -1.0):
        reg, ratio = ("backward_rolling", 0.998) if s >= 9 else ("partial_rub", 0.4)
        if s == 19:
            reg, ratio = "backward_slipping", 0.98
        rows.append({"record": f"down_{s:g}", "window": 0, "speed_hz": s,
                     "whirl_hz": -A_OVER_C * s * ratio, "regime": reg,
                     "sweep_direction": "down", "feature_rolling_ratio": ratio})
    df = pd.DataFrame(rows)
    assert measured_transitions(df).rolling_down_to_hz == pytest.approx(9.0)
    # a slip well off the line (dry whip at w_rs+) does end it
    df.loc[df["speed_hz"] == 12, ["regime", "feature_rolling_ratio"]] = ["backward_slipping",
                                                                         0.5]
    assert measured_transitions(df).rolling_down_to_hz == pytest.approx(13.0)
    # without the feature column the rule is the strict one: only rolling rows count
    assert measured_transitions(df.drop(columns="feature_rolling_ratio")
                                ).rolling_down_to_hz == pytest.approx(20.0)

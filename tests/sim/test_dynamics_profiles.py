"""Speed profiles: the shaft angle is the exact integral of the piecewise-linear speed."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from rubexp._validate import SettingsError
from rubexp.sim.profiles import SpeedProfile


def test_steady_and_ramp_values() -> None:
    p = SpeedProfile.steady(7.5)
    np.testing.assert_allclose(p.speed_hz([-1.0, 0.0, 3.0]), 7.5)
    np.testing.assert_allclose(p.angle_rad([0.0, 2.0]), [0.0, 2 * math.pi * 15.0])
    r = SpeedProfile.ramp(4.0, 16.0, 12.0, t0_s=1.0)
    np.testing.assert_allclose(r.speed_hz([0.0, 1.0, 7.0, 13.0, 20.0]), [4, 4, 10, 16, 16])
    # angle over the ramp: 2 pi * (4 * 1 + (4 + 16) / 2 * 12 + 16 * 2) at t = 15
    assert r.angle_rad(15.0) == pytest.approx(2 * math.pi * (4 + 120 + 32), rel=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.1, 5.0), min_size=1, max_size=6),
       st.lists(st.floats(0.0, 30.0), min_size=7, max_size=7), st.floats(-3.0, 0.0))
@example([1.0, 0.1, 3.0, 5.0, 4.669921875], [0.0, 10.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0.0)
def test_angle_is_integral_of_speed(gaps: list[float], speeds: list[float],
                                    t_first: float) -> None:
    times = t_first + np.concatenate(([0.0], np.cumsum(gaps)))
    prof = SpeedProfile.piecewise(times, speeds[: len(times)])
    t = np.linspace(times[0] - 2.0, times[-1] + 2.0, 20001)
    # the trapezoid rule is exact for a piecewise-linear function on a grid holding its knots
    # (off them it errs by up to (dt^2 / 8) |jump of slope| at each knot: 4e-5 rev for a
    # 10 Hz step over 0.1 s), so the reference is integrated on the grid with the knots added
    grid = np.union1d(t, times)
    f = prof.speed_hz(grid)
    rev = np.concatenate(([0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(grid))))
    rev = rev[np.searchsorted(grid, t)]
    ang = prof.angle_rad(t)
    np.testing.assert_allclose(ang - ang[0], 2 * math.pi * rev, atol=2 * math.pi * 1e-9)
    # angle is zero at t = 0 by definition
    assert prof.angle_rad(0.0) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("bad", [
    lambda: SpeedProfile.steady(-1.0),
    lambda: SpeedProfile.ramp(1.0, 2.0, 0.0),
    lambda: SpeedProfile.piecewise([0.0, 0.0], [1.0, 2.0]),
    lambda: SpeedProfile.piecewise([0.0, 1.0], [1.0]),
    lambda: SpeedProfile.steady(float("nan")),
])
def test_bad_profiles_are_refused(bad) -> None:  # noqa: ANN001
    with pytest.raises(SettingsError):
        bad()

"""The stator's motion below the integration high-pass, from the rotor's force balance
(rubexp.analysis.forces.quasi_static_stator).

What the accelerometers cannot see: a partial rub whose contact force drifts slowly round the
bore moves a soft stator by ``z_s = -(D_r / D_s) z_r`` at those frequencies. On seed 42's
rig-01 of the generalization suite this motion (0.13 C at 0.83 Hz) spread the measured
relative radius of two partial rubs to 1.2 C and they were reported ``forward_whirl``; with
the estimate the relative orbit's error against the simulator's truth fell from 0.16 C to
0.04 C rms, and the suite's bars (97 %, 90 % per rig) are met (tests/pipeline/
test_generalize.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rubexp.analysis.forces import quasi_static_stator
from rubexp.rig import load_rig
from rubexp.theory.stiffness import dynamic_stiffness

FS = 2000.0


def _line(f_hz: float, n: int, amp: float = 1e-4) -> np.ndarray:
    t = np.arange(n) / FS
    return amp * np.exp(2j * math.pi * f_hz * t)


@pytest.mark.parametrize("f_hz", [0.5, -0.75, 1.0])
def test_a_slow_rotor_motion_moves_the_stator_by_the_stiffness_ratio(f_hz: float) -> None:
    rig = load_rig("choi1994-case1")
    n = int(20 * FS)  # a whole number of periods: the line is one FFT bin
    z_r = _line(f_hz, n)
    zs = quasi_static_stator(z_r, FS, rig, highpass_hz=8.0)
    d = dynamic_stiffness(rig, f_hz)
    want = -(d.rotor / d.stator) * z_r
    mid = slice(n // 4, 3 * n // 4)
    assert np.max(np.abs(zs[mid] - want[mid])) <= 1e-3 * np.max(np.abs(want))


def test_nothing_where_the_accelerometers_measure_or_near_the_stator_resonance() -> None:
    rig = load_rig("choi1994-case1")
    f_s = math.sqrt(rig.stator_stiffness_n_m / rig.stator_mass_kg) / (2 * math.pi)
    n = int(20 * FS)
    amp = 1e-4
    for z, hp in ((_line(12.0, n, amp), 8.0),  # above the high-pass: left to the integration
                  (_line(f_s, n, amp), 2.0 * f_s)):  # at the stator's resonance: D_s ~ 0
        q = np.abs(quasi_static_stator(z, FS, rig, hp))
        settle = int(4.5 * FS / min(hp, 0.5 * f_s)) + 2  # the fades (1.5 x the padding)
        # the reflections' leakage, faded out at the ends, stays below 1 % of the line, and
        # below 0.1 % (0.3 um of a 1 mm 1X: far below any noise) in between
        assert np.max(q) < 1e-2 * amp
        assert np.max(q[settle:n - settle]) < 1e-3 * amp
    # and no motion for a rotor at rest
    assert np.max(np.abs(quasi_static_stator(np.zeros(n, complex), FS, rig, 8.0))) == 0.0


def test_the_estimate_is_linear_and_turns_with_the_orbit() -> None:
    rig = load_rig("choi1994-case1")
    rng = np.random.default_rng(5)
    n = 8000
    a = np.cumsum(rng.standard_normal(n) + 1j * rng.standard_normal(n)) * 1e-7
    b = np.cumsum(rng.standard_normal(n) + 1j * rng.standard_normal(n)) * 1e-7
    qa, qb = (quasi_static_stator(x, FS, rig, 6.0) for x in (a, b))
    np.testing.assert_allclose(quasi_static_stator(a + 2 * b, FS, rig, 6.0), qa + 2 * qb,
                               atol=1e-15)
    rot = np.exp(0.7j)
    np.testing.assert_allclose(quasi_static_stator(rot * a, FS, rig, 6.0), rot * qa,
                               atol=1e-15)


@pytest.mark.parametrize("on", [True, False])
def test_the_setting_turns_the_estimate_on_and_off(on: bool, clean_record: object) -> None:
    from rubexp.pipeline import record_work  # noqa: F401  (registers the products)
    from rubexp.pipeline.graph import Context
    from rubexp.pipeline.settings import ProcessSettings

    st = ProcessSettings.from_dict({"quasi_static_stator": on})
    rig = load_rig("choi1994-case1")
    rctx = Context("record", Context("run", rig=rig, settings=st, baseline=[]),
                   raw_record=clean_record)  # type: ignore[arg-type]
    parts = rctx.get("stator_parts")
    assert (parts.quasi_static is not None) is on
    want = parts.lines + parts.residual + (parts.quasi_static if on else 0)
    np.testing.assert_allclose(parts.total, want - want.mean(), atol=1e-15)
    assert st.settings_hash() != ProcessSettings.from_dict(
        {"quasi_static_stator": not on}).settings_hash()

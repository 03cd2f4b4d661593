"""The mains hum on the accelerometers: removed where no contact can move the stator so, kept
where the rotor's line carries the force the stator's needs (rubexp.signal.mains)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rubexp.rig import load_rig
from rubexp.signal.mains import impedance_n_m, remove_mains_hum

RIG = load_rig("choi1994-case1").replace(lowpass_hz=200.0)
FS = 4000.0


def _record(duration_s: float, rng: np.random.Generator, *, hum_hz: float, hum_m_s2: float,
            driven_hz: float | None = None, driven_m: float = 0.0
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A stator acceleration (m/s^2) and rotor orbit (m) of a backward whirl the contact
    drives (both bodies' lines carry one force), a line ``driven_hz`` the contact drives too,
    and a hum of ``hum_m_s2`` on each accelerometer at its own phase; and the acceleration
    without the hum."""
    t = np.arange(int(duration_s * FS)) / FS
    acc_motion = np.zeros(t.size, dtype=complex)
    rotor = 0.2e-3 * np.exp(2j * math.pi * 6.0 * t)  # the 1X (the unbalance drives it)
    lines = [(-18.0, 0.5e-3)] + ([(driven_hz, driven_m)] if driven_hz is not None else [])
    for f, xs in lines:
        w = 2 * math.pi * f
        zs = impedance_n_m(RIG.stator_mass_kg, RIG.stator_natural_frequency_hz,
                           RIG.stator_loss_factor, abs(f))
        zr = impedance_n_m(RIG.rotor_mass_kg, RIG.rotor_natural_frequency_hz,
                           RIG.rotor_loss_factor, abs(f))
        stator = xs * np.exp(1j * w * t)
        acc_motion += -(w ** 2) * stator
        rotor = rotor - stator * zs / zr  # the same force on the rotor, the other way
    phase = rng.uniform(0, 2 * math.pi, 2)
    hum = hum_m_s2 * (np.cos(2 * math.pi * hum_hz * t + phase[0])
                      + 1j * np.cos(2 * math.pi * hum_hz * t + phase[1]))
    noise = 0.02 * (rng.standard_normal(t.size) + 1j * rng.standard_normal(t.size))
    return acc_motion + hum + noise, rotor, acc_motion + noise


def _line(z: np.ndarray, f_hz: float) -> float:
    t = np.arange(z.size) / FS
    w = np.hanning(z.size)
    return float(sum(abs(z @ (w * np.exp(s * 2j * math.pi * f_hz * t))) for s in (-1, 1))
                 / w.sum())


@pytest.mark.parametrize("hum_hz", [49.8, 50.0, 60.3])
def test_a_hum_the_rotor_does_not_carry_is_removed(hum_hz: float) -> None:
    rng = np.random.default_rng(1)
    acc, rotor, clean = _record(3.0, rng, hum_hz=hum_hz, hum_m_s2=20.0)
    out = remove_mains_hum(acc, rotor, FS, RIG)
    assert [round(line.frequency_hz, 1) for line in out.removed] == [round(hum_hz, 1)]
    # 20 m/s^2 of hum (0.2 mm of "stator motion" at 50 Hz) down to the noise's share
    assert _line(out.acc, hum_hz) < 0.01 * _line(acc, hum_hz)
    # the whirl and the noise stay as they were
    assert _line(out.acc, -18.0) == pytest.approx(_line(clean, -18.0), rel=1e-3)
    assert np.std(out.acc - clean) < 0.05 * 20.0


def test_a_line_the_contact_drives_at_the_mains_stays() -> None:
    """A contact force's line at 50 Hz moves both bodies: the stator's line keeps its force
    on the rotor, so it is motion, however like a hum its frequency is."""
    rng = np.random.default_rng(2)
    acc, rotor, _ = _record(3.0, rng, hum_hz=60.0, hum_m_s2=0.0, driven_hz=50.0,
                            driven_m=0.2e-3)
    out = remove_mains_hum(acc, rotor, FS, RIG)
    assert out.removed == ()
    assert out.acc is acc
    kept = [line for line in out.lines if abs(line.frequency_hz - 50.0) < 0.5]
    assert kept and kept[0].force_ratio == pytest.approx(1.0, rel=0.5)


def test_without_hum_nothing_changes() -> None:
    rng = np.random.default_rng(3)
    acc, rotor, _ = _record(2.0, rng, hum_hz=50.0, hum_m_s2=0.0)
    out = remove_mains_hum(acc, rotor, FS, RIG)
    assert out.acc is acc and out.removed == ()


@settings(max_examples=15, deadline=None)
@given(hum_hz=st.floats(49.6, 50.4) | st.floats(59.5, 60.5),
       amplitude=st.floats(2.0, 200.0), duration_s=st.floats(1.0, 4.0),
       seed=st.integers(0, 2**16))
def test_the_hum_left_is_a_small_share_of_it(hum_hz: float, amplitude: float,
                                             duration_s: float, seed: int) -> None:
    """Within the grid's +-1 %, any amplitude and record length: at most 2 % of the hum
    remains (the frequency is refined to a small share of a bin), the whirl untouched."""
    acc, rotor, clean = _record(duration_s, np.random.default_rng(seed), hum_hz=hum_hz,
                                hum_m_s2=amplitude)
    out = remove_mains_hum(acc, rotor, FS, RIG)
    assert _line(out.acc, hum_hz) < 0.02 * _line(acc, hum_hz) + 3 * _line(clean, hum_hz)
    assert _line(out.acc, -18.0) == pytest.approx(_line(clean, -18.0), rel=1e-2)


def test_a_hum_on_the_proximeters_too_is_removed() -> None:
    """The cables put hum on the proximeters as well: the rotor then shows a line at the
    mains as large as a contact would give it (0.8 of the stator's force, passing the test
    of the magnitudes alone), but at a phase of its own, so the two forces do not cancel;
    before the balance was tested this hum stayed as stator motion (seed 42's rig 4 of the
    lab box: 26 um of "motion" at 60 Hz, and the normal force negative at times)."""
    rng = np.random.default_rng(3)
    acc, rotor, clean = _record(3.0, rng, hum_hz=60.0, hum_m_s2=20.0)
    w = 2 * math.pi * 60.0
    zs = impedance_n_m(RIG.stator_mass_kg, RIG.stator_natural_frequency_hz,
                       RIG.stator_loss_factor, 60.0)
    zr = impedance_n_m(RIG.rotor_mass_kg, RIG.rotor_natural_frequency_hz,
                       RIG.rotor_loss_factor, 60.0)
    stator_hum_m = -(acc - clean) / w ** 2  # what the hum would be as stator motion
    # 0.8 of the force that would balance it, a quarter turn off that phase
    rotor = rotor + 1j * 0.8 * (-stator_hum_m * zs / zr)
    out = remove_mains_hum(acc, rotor, FS, RIG)
    line = out.lines[0]
    assert line.force_ratio >= 0.5  # the magnitudes alone would keep it
    assert line.removed and line.imbalance > 0.5
    assert _line(out.acc - clean, 60.0) < 0.02 * _line(acc - clean, 60.0)


def test_a_line_at_the_shaft_speed_near_the_mains_stays() -> None:
    """A shaft turning at 50.16 Hz: its stator 1X (the contact's force at the whirl plus the
    unbalance's on the rotor) lies within the mains' +-1 %, and the rotor's 1X carries more
    than the contact's force (the unbalance drives it), so the forces do not balance. It is
    the rotor's own line, not hum (lab box issue 10, seed 42, rig 9: 0.15 mm of stator 1X was
    taken out as hum, and the rolling windows at that speed fell to confidence 0)."""
    t = np.arange(int(3.0 * FS)) / FS
    w = 2 * math.pi * 50.16
    stator = 0.1e-3 * np.exp(1j * w * t)
    acc = -(w ** 2) * stator + 0.02 * np.random.default_rng(5).standard_normal(t.size)
    rotor = 0.3e-3 * np.exp(1j * (w * t + 1.0))
    out = remove_mains_hum(acc, rotor, FS, RIG, shaft_hz=(50.1, 50.2))
    assert out.removed == ()
    assert out.acc is acc
    # the same line is judged by the force tests alone when the shaft is elsewhere
    elsewhere = remove_mains_hum(acc, rotor, FS, RIG, shaft_hz=(10.0, 10.1))
    assert elsewhere.lines[0].why != out.lines[0].why


@settings(max_examples=200, deadline=None)
@given(n=st.integers(8, 5000), fs=st.floats(10.0, 1e5),
       bands=st.lists(st.tuples(st.floats(-0.6, 0.6), st.floats(0.0, 0.3)), min_size=1,
                      max_size=4))
def test_the_search_bins_hold_every_bin_of_their_bands(n: int, fs: float,
                                                       bands: list[tuple[float, float]]) -> None:
    # the hum search tests only these candidates: they must hold every bin a test of the
    # whole spectrum would pick, so that the lines found are the same to the bit
    from rubexp.signal.mains import _bins

    freq = np.fft.fftfreq(n, 1.0 / fs)
    hz = tuple((lo * fs, (lo + width) * fs) for lo, width in bands)
    cand = _bins(freq, hz)
    assert np.all(np.diff(cand) > 0)  # ascending, each once
    assert cand.min(initial=0) >= 0 and cand.max(initial=0) < n
    for lo, hi in hz:
        whole = np.flatnonzero((freq >= lo) & (freq <= hi))
        assert np.isin(whole, cand).all()

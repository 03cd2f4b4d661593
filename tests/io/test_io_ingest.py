"""Ingestion: the spin frame, SI conversion, the matching low-pass, quality flags."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import scipy.constants
from hypothesis import given, settings
from hypothesis import strategies as st
from io_samples import counts_record

from rubexp._validate import RecordError, RigError
from rubexp.io import prepare, spin_frame, validate
from rubexp.io.ingest import LOWPASS_MARGIN, lowpass_needed
from rubexp.record import CHANNELS, Record
from rubexp.rig import load_rig


# --- spin frame ----------------------------------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(spin=st.sampled_from(["x_to_y", "y_to_x"]),
       whirl_bin=st.integers(1, 200), radius=st.floats(1e-6, 1e-2),
       phase=st.floats(0, 2 * np.pi), backward=st.booleans())
def test_circular_whirl_sign(spin: str, whirl_bin: int, radius: float, phase: float,
                             backward: bool) -> None:
    """A circular whirl in (or against) the spin direction lands on the +f (or -f) bin only.

    The orbit is built from the physical rotation: spin x_to_y is counter-clockwise in the
    probes' (x, y) plane, y_to_x clockwise; forward whirl turns with the spin.
    """
    n = 1024
    k = np.arange(n)
    ccw = (spin == "x_to_y") != backward  # is this whirl counter-clockwise in (x, y)?
    angle = 2 * np.pi * whirl_bin * k / n + phase
    x = radius * np.cos(angle)
    y = radius * np.sin(angle) * (1 if ccw else -1)
    spectrum = np.fft.fft(spin_frame(x, y, spin)) / n
    expected_bin = -whirl_bin if backward else whirl_bin
    # exact-period sampling: all energy in one bin, up to float rounding (1e-9 relative)
    assert abs(spectrum[expected_bin]) == pytest.approx(radius, rel=1e-9)
    others = np.delete(np.abs(spectrum), expected_bin % n)
    assert others.max() <= 1e-9 * radius


def test_spin_frame_mapping_and_errors() -> None:
    x, y = np.array([1.0, 2.0]), np.array([3.0, -4.0])
    np.testing.assert_array_equal(spin_frame(x, y, "x_to_y"), x + 1j * y)
    np.testing.assert_array_equal(spin_frame(x, y, "y_to_x"), np.conj(x + 1j * y))
    with pytest.raises(RigError, match="spin"):
        spin_frame(x, y, "clockwise")  # type: ignore[arg-type]
    with pytest.raises(RecordError, match="shape"):
        spin_frame(x, y[:1], "x_to_y")


# --- prepare: SI and the low-pass ------------------------------------------------------------
def _tones(fs_hz: float, freqs_hz: tuple[float, ...], n: int) -> Record:
    t = np.arange(n) / fs_hz
    sig = sum(np.sin(2 * np.pi * f * t) for f in freqs_hz)
    chans = {c: sig.copy() for c in CHANNELS}
    units = {"prox_x": "mm", "prox_y": "um", "acc_x": "g", "acc_y": "m/s^2", "gear": "V"}
    return Record.from_arrays(chans, units, fs_hz, scale={"prox_x": 2.0},
                              offset={"prox_x": 0.5})


def _amplitude(x: np.ndarray, f_hz: float, fs_hz: float) -> float:
    t = np.arange(x.shape[0]) / fs_hz
    return float(2 * abs(np.mean(x * np.exp(-2j * np.pi * f_hz * t))))


def test_prepare_lowpass_matches_butterworth_squared() -> None:
    """20 Hz passes, 300 Hz is cut by |H|^2 of the order-4 Butterworth, gear untouched."""
    rig = load_rig("choi1994-case1")
    fs, n = 2000.0, 20000  # 10 s: both tones have whole periods, 0.1 Hz resolution
    rec = _tones(fs, (20.0, 300.0), n)
    out = prepare(rec, rig)
    order = rig.lowpass_order or 4
    mid = slice(2000, -2000)  # away from the ends, where filtfilt's padding acts

    def h2(f: float) -> float:  # |H(f)|^2 of a digital Butterworth (bilinear, prewarped)
        w = np.tan(np.pi * f / fs) / np.tan(np.pi * rig.lowpass_hz / fs)
        return 1.0 / (1.0 + w ** (2 * order))

    to_si = {"prox_x": 2e-3, "prox_y": 1e-6, "acc_x": scipy.constants.g, "acc_y": 1.0}
    for c, k in to_si.items():
        x = out.si(c)[mid]
        # amplitude estimates on whole periods are exact to ~1e-6 here
        assert _amplitude(x, 20.0, fs) == pytest.approx(k * h2(20.0), rel=1e-4)
        assert _amplitude(x, 300.0, fs) == pytest.approx(k * h2(300.0), rel=2e-3)
        assert out.channels[c].units in ("m", "m/s^2") and out.channels[c].scale == 1.0
    assert h2(300.0) < 1e-3  # the test is meaningful: the 300 Hz tone is really removed
    np.testing.assert_array_equal(out.si("gear"), rec.si("gear"))  # never filtered
    # prox_x has offset 0.5 mm: stored*scale+offset, then mm -> m (the tones average to 0
    # over the whole periods of the middle slice; 1e-9 m is far below their 2e-3 m amplitude)
    assert out.si("prox_x")[mid].mean() == pytest.approx(0.5e-3, abs=1e-9)
    # the state is data: the fields and the steps say what was done, the text follows them
    assert (out.lowpass_applied_hz, out.lowpass_applied_order) == (rig.lowpass_hz, order)
    assert [s.name for s in out.steps] == ["si", "lowpass"]
    lp = out.steps[-1].params
    assert lp["applied"] is True and lp["cutoff_hz"] == 100.0 and lp["order"] == 4
    assert lp["channels"] == ("prox_x", "prox_y", "acc_x", "acc_y")  # never the gear
    assert out.provenance == tuple(str(s) for s in out.steps)
    assert out.provenance[-1].startswith("lowpass: applied = True; design = zero-phase")
    # zero phase: the 20 Hz tone keeps its phase
    t = np.arange(n) / fs
    ref = np.exp(-2j * np.pi * 20.0 * t[mid])
    phase = np.angle(np.mean(out.si("acc_y")[mid] * ref) / np.mean(rec.si("acc_y")[mid] * ref))
    assert abs(phase) < 1e-6


def test_prepare_skips_filter_when_nyquist_is_at_the_lowpass() -> None:
    rig = load_rig("choi1994-case1")
    fs = 2 * LOWPASS_MARGIN * rig.lowpass_hz  # exactly at the margin: not filtered
    assert not lowpass_needed(fs, rig.lowpass_hz)
    rec = _tones(fs, (20.0, 105.0), 4400)
    out = prepare(rec, rig)
    for c in CHANNELS:
        np.testing.assert_array_equal(out.si(c), rec.si(c))
    assert out.lowpass_applied_hz is None and out.lowpass_applied_order is None
    assert out.steps[-1].name == "lowpass" and out.steps[-1].params["applied"] is False


def test_prepare_never_filters_twice_and_pickles() -> None:
    rig = load_rig("choi1994-case1")
    rec = _tones(2000.0, (20.0, 300.0), 4000)
    once = prepare(rec, rig)
    twice = prepare(once, rig)
    np.testing.assert_array_equal(twice.si("acc_x"), once.si("acc_x"))
    assert twice.steps[-1].params["applied"] is False
    assert twice.steps[-1].params["reason"] == "already low-passed by rubexp"
    assert (twice.lowpass_applied_hz, twice.lowpass_applied_order) == (100.0, 4)
    back = pickle.loads(pickle.dumps(once))
    np.testing.assert_array_equal(back.si("acc_x"), once.si("acc_x"))
    assert rec.provenance == () and rec.steps == ()  # the input record is unchanged
    assert rec.lowpass_applied_hz is None


def test_prepare_short_record_is_a_clear_error() -> None:
    # order 4 = two second-order sections: sosfiltfilt pads 3 * (2 * 2 + 1) = 15 samples
    out = prepare(_tones(2000.0, (20.0,), 12), load_rig("choi1994-case1"))
    with pytest.raises(RecordError, match="too short to low-pass"):
        out.si("prox_x")


# --- quality flags -------------------------------------------------------------------------
def test_validate_clean_record_has_no_flags() -> None:
    assert validate(counts_record()) == []


def test_validate_clipping_and_flat() -> None:
    rec = counts_record(truth=False)
    chans = {c: rec.raw(c).copy() for c in rec.channels}
    chans["prox_x"][500:520] = np.iinfo(np.int16).max  # ADC saturation
    chans["acc_x"] = chans["acc_x"].astype(np.float64)
    chans["acc_x"][1000:1012] = 5000.0  # an amplifier stuck at its rail (channel maximum)
    chans["acc_y"][:] = 7  # a dead sensor
    bad = Record.from_arrays(chans, {c: i.units for c, i in rec.channels.items()},
                             rec.sample_rate_hz, scale={c: i.scale for c, i in
                                                        rec.channels.items()},
                             source="bad.h5")
    flags = {(f.field, f.kind): f for f in validate(bad)}
    assert set(flags) == {("channels/prox_x", "clipped"), ("channels/acc_x", "clipped"),
                          ("channels/acc_y", "flat")}
    assert flags[("channels/prox_x", "clipped")].first_sample == 500
    assert flags[("channels/acc_x", "clipped")].first_sample == 1000
    assert flags[("channels/acc_x", "clipped")].n_samples == 12
    assert all(f.source == "bad.h5" and f.severity == "warning" for f in flags.values())
    assert str(flags[("channels/acc_y", "flat")]).startswith("bad.h5: channels/acc_y: flat")


def _one_channel(acc_x: np.ndarray, fs_hz: float) -> Record:
    n = acc_x.shape[0]
    rng = np.random.default_rng(2)
    chans = {c: rng.standard_normal(n) for c in CHANNELS}
    chans["acc_x"] = acc_x
    units = {"prox_x": "m", "prox_y": "m", "acc_x": "g", "acc_y": "g", "gear": "V"}
    return Record.from_arrays(chans, units, fs_hz)


def test_validate_quantised_slow_peak_is_not_clipping() -> None:
    """A 5 Hz sine of 20 counts at 10 kHz sits ~70 samples on its top level: not a rail."""
    fs = 10_000.0
    t = np.arange(20_000) / fs
    counts = np.round(20 * np.sin(2 * np.pi * 5 * t)).astype(np.int16)
    rec = _one_channel(counts, fs)
    from rubexp.io.quality import EXTREME_RUN, longest_run

    assert longest_run(counts == counts.max())[0] > EXTREME_RUN  # run length alone would flag
    assert validate(rec) == []


def test_validate_clipped_sine_is_flagged() -> None:
    """The same sine at 1.5 x the amplifier's rail: both rails are flagged."""
    fs = 10_000.0
    t = np.arange(20_000) / fs
    x = np.clip(1.5 * np.sin(2 * np.pi * 5 * t), -1.0, 1.0)
    kinds = {(f.field, f.kind) for f in validate(_one_channel(x, fs))}
    assert kinds == {("channels/acc_x", "clipped")}
    assert len(validate(_one_channel(x, fs))) == 2  # the maximum and the minimum

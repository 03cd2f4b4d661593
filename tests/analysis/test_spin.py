"""The spin check (rubexp.analysis.spin): a run whose 1X whirls backward has its spin or its
probes the wrong way round. Before it, ``acquisition.spin`` reversed in the case-1 sample's
rig.toml gave ``forward_whirl`` for all 53 backward-whirl windows and an eccentricity of
4e-5 mm, with exit 0."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rubexp.analysis.kinematics import K_SIGMA, phi
from rubexp.analysis.spin import spin_check
from rubexp.analysis.whirl import line_noise_mm
from rubexp.signal.spectrum import full_spectrum


def _rows(fwd: np.ndarray, bwd: np.ndarray, sigma: float | np.ndarray) -> list[dict[str, float]]:
    s = np.broadcast_to(np.asarray(sigma, dtype=float), np.shape(fwd))
    return [{"x1_forward_mm": float(f), "x1_backward_mm": float(b), "x1_sigma_mm": float(v)}
            for f, b, v in zip(fwd, bwd, s, strict=True)]


def test_a_forward_1x_passes_and_its_mirror_fails() -> None:
    fwd, bwd = np.full(10, 0.2), np.full(10, 0.01)
    ok = spin_check(_rows(fwd, bwd, 0.002))
    assert ok is not None and not ok.reversed
    assert ok.z == pytest.approx(-K_SIGMA * math.sqrt(10))  # every window clipped at -K
    assert (ok.n_forward, ok.n_backward, ok.n_windows) == (10, 0, 10)
    bad = spin_check(_rows(bwd, fwd, 0.002))
    assert bad is not None and bad.reversed and bad.z == pytest.approx(-ok.z)
    assert "'y_to_x'" in bad.message("x_to_y") and "72" not in bad.message("x_to_y")


def test_one_window_never_decides_two_clear_ones_do() -> None:
    """One window, however clear, sums to K exactly (not beyond); two clear ones to K sqrt 2."""
    one = spin_check(_rows(np.array([0.01]), np.array([0.5]), 1e-4))
    two = spin_check(_rows(np.array([0.01, 0.01]), np.array([0.5, 0.5]), 1e-4))
    assert one is not None and not one.reversed
    assert two is not None and two.reversed


def test_a_split_critical_does_not_outvote_the_rest() -> None:
    """Anisotropic supports: between the split criticals the 1X ellipse is backward. Three
    such windows, however large, against twelve clear forward ones stay well below."""
    fwd = np.r_[np.full(3, 0.05), np.full(12, 0.15)]
    bwd = np.r_[np.full(3, 5.0), np.full(12, 0.0)]
    check = spin_check(_rows(fwd, bwd, 0.02))
    assert check is not None and not check.reversed and check.z < 0


def test_no_usable_rows_gives_none() -> None:
    assert spin_check([]) is None
    assert spin_check([{"x1_forward_mm": math.nan, "x1_backward_mm": 0.1,
                        "x1_sigma_mm": 0.01}]) is None
    assert spin_check([{"x1_forward_mm": 0.1, "x1_backward_mm": 0.1}]) is None  # old results


@settings(max_examples=40, deadline=None)
@given(st.integers(min_value=1, max_value=60), st.integers(min_value=0, max_value=2**32 - 1))
def test_mirroring_negates_z(n: int, seed: int) -> None:
    """Mirroring an orbit (conj) swaps F and B at every line and leaves the noise: z -> -z."""
    rng = np.random.default_rng(seed)
    f, b, s = rng.uniform(0, 1, n), rng.uniform(0, 1, n), rng.uniform(0.01, 0.5, n)
    a, m = spin_check(_rows(f, b, s)), spin_check(_rows(b, f, s))
    assert a is not None and m is not None
    assert a.z == pytest.approx(-m.z, abs=1e-12)
    assert (a.n_forward, a.n_backward) == (m.n_backward, m.n_forward)


@pytest.mark.parametrize("amp", [0.0, 2.0, 3.0, 4.0, 10.0])
@pytest.mark.parametrize("n", [2, 8, 40])
def test_false_alarm_rate_of_line_orbits_is_below_phi_minus_k(n: int, amp: float) -> None:
    """The least favourable correct spin: a line 1X orbit (F = B = amp, in sigmas) in every
    window, measured with complex Gaussian noise of rms sigma on each line, from no line to
    a clear one (the window selection's edge at 3 sigma included). 4000 runs of n windows
    each: the check must call fewer than 0.4 % reversed (Phi(-3) = 0.135 %; 0.4 % is 4
    binomial standard deviations above it)."""
    rng = np.random.default_rng(20261215 + n + int(10 * amp))
    runs, sigma = 4000, 1.0
    noise = (rng.normal(size=(runs, n, 2)) + 1j * rng.normal(size=(runs, n, 2))) / math.sqrt(2)
    lines = np.abs(amp + sigma * noise)
    checks = [spin_check(_rows(lines[i, :, 0], lines[i, :, 1], sigma)) for i in range(runs)]
    hits = sum(c is not None and c.reversed for c in checks)
    assert phi(-K_SIGMA) < 0.0014
    assert hits / runs < 0.004


def test_line_noise_matches_white_noise_and_is_never_understated() -> None:
    """White complex noise of mean square s^2: the line noise is the rms of one Hann bin's
    noise, s sqrt(sum w^2) / sum w, within 25 % (a median of 64 correlated bins: about 3 of
    its standard errors). Under a 1 mm forward 1X the window's leakage beside the line adds
    to it (overstated, not understated) and stays below 1e-4 of the line, so a clear 1X still
    stands thousands of its sigma above the noise."""
    fs, n, speed = 2000.0, 8000, 12.3
    t = np.arange(n) / fs
    rng = np.random.default_rng(3)
    s = 2e-6
    noise = s * (rng.normal(size=n) + 1j * rng.normal(size=n)) / math.sqrt(2)
    w = np.hanning(n + 1)[:-1]
    expected_mm = s * math.sqrt(np.sum(w**2)) / np.sum(w) * 1e3
    quiet = line_noise_mm(full_spectrum(noise, fs), speed)
    assert quiet == pytest.approx(expected_mm, rel=0.25)
    spec = full_spectrum(1e-3 * np.exp(2j * np.pi * speed * t) + noise, fs)
    loud = line_noise_mm(spec, speed)
    assert 0.9 * quiet <= loud < 1e-4 * 1.0  # mm: the line is 1 mm
    assert math.isnan(line_noise_mm(spec, 0.0))


@pytest.fixture
def mirrored_run(case2_run_dir: Path, tmp_path: Path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(case2_run_dir, out, ignore=shutil.ignore_patterns("results"))
    rig = out / "rig.toml"
    text = rig.read_text()
    assert 'spin = "x_to_y"' in text
    rig.write_text(text.replace('spin = "x_to_y"', 'spin = "y_to_x"'))
    return out


def test_a_reversed_spin_fails_the_run_and_zeroes_its_confidence(mirrored_run: Path,
                                                                 case2_run_dir: Path,
                                                                 tmp_path: Path) -> None:
    from click.testing import CliRunner

    from rubexp.cli import main
    from rubexp.pipeline.process import process_run

    good = process_run(case2_run_dir, out_dir=tmp_path / "good", report=False, jobs=1)
    assert good.ok and good.run_level["spin_check"]["reversed"] is False
    assert not good.table["flag_spin_reversed"].any()
    assert good.run_level["stator_sense_check"]["reversed"] is False
    assert not good.table["flag_stator_mirrored"].any()
    assert (good.table["x1_sigma_mm"] > 0).all()

    bad = process_run(mirrored_run, report=False, jobs=1)
    assert not bad.ok
    (where, why), = [f for f in bad.failures if f[0].endswith("rig.toml")]
    assert where == str(mirrored_run / "rig.toml")
    assert "acquisition.spin = 'y_to_x'" in why and "'x_to_y'" in why
    assert bad.run_level["spin_check"]["reversed"] is True
    assert bad.run_level["stator_sense_check"]["reversed"] is False  # both mirrored alike
    assert bad.table["flag_spin_reversed"].all()
    assert (bad.table["confidence"] == 0).all()
    assert bad.table["reasons"].str.contains("wrong way round").all()
    # the mirrored run's windows are kept out of the run's fits
    assert "transitions" not in bad.run_level
    assert bad.run_level["friction_coefficient"]["n_windows"] == 0

    result = CliRunner().invoke(main, ["process", str(mirrored_run), "--no-report", "--jobs",
                                       "1"])
    assert result.exit_code == 1
    assert "acquisition.spin" in result.output


def test_the_stator_sense_of_a_rubbing_rotor() -> None:
    """A rotor rolling backward at -30 Hz drags the stator round at -30 Hz: its line there
    wins over its mirror, and an accelerometer pair mirrored (conj) makes the mirror win."""
    from rubexp.analysis.spin import stator_sense_check
    from rubexp.analysis.whirl import stator_sense_mm

    fs, n = 2000.0, 4000
    t = np.arange(n) / fs
    rng = np.random.default_rng(11)
    rotor = 1e-3 * np.exp(-2j * np.pi * 30.0 * t) + 2e-5 * np.exp(2j * np.pi * 10.0 * t)
    stator = 3e-4 * np.exp(-2j * np.pi * 30.0 * t + 0.4j)
    rows: list[dict[str, float]] = []
    mirrored: list[dict[str, float]] = []
    for _ in range(3):
        noise = 1e-6 * (rng.normal(size=n) + 1j * rng.normal(size=n))
        rs = full_spectrum(rotor, fs)
        for out, z in ((rows, stator + noise), (mirrored, np.conj(stator) + noise)):
            out.append(stator_sense_mm(rs, full_spectrum(z, fs), 1.0))
    assert rows[0]["stator_sense_hz"] == pytest.approx(-30.0, abs=0.01)
    assert rows[0]["stator_same_sense_mm"] == pytest.approx(0.3, rel=1e-3)
    assert rows[0]["stator_other_sense_mm"] < 1e-3 * rows[0]["stator_same_sense_mm"]
    ok, bad = stator_sense_check(rows), stator_sense_check(mirrored)
    assert ok is not None and not ok.reversed and ok.n_forward == 3
    assert bad is not None and bad.reversed and bad.n_backward == 3
    assert "accelerometers" in bad.message("x_to_y")
    assert math.isnan(stator_sense_mm(rs, None, 1.0)["stator_same_sense_mm"])


def _negate(path: Path, channel: str) -> None:
    import h5py

    with h5py.File(path, "r+") as f:
        ds = f[f"channels/{channel}"]
        values, attrs = -ds[...].astype(np.float64), dict(ds.attrs)
        del f[f"channels/{channel}"]
        f.create_dataset(f"channels/{channel}", data=values).attrs.update(attrs)


def test_mirrored_accelerometers_fail_the_records(case2_run_dir: Path, tmp_path: Path) -> None:
    """acc_y wired reversed on every record (the stator's orbit mirrored against the rotor's):
    the run fails its records with one line, every window flagged and at confidence 0, and
    the rotor's spin, which is right, is not blamed."""
    from rubexp.pipeline.process import process_run

    run = tmp_path / "run"
    shutil.copytree(case2_run_dir, run, ignore=shutil.ignore_patterns("results"))
    for rec in sorted((run / "records").glob("*.h5")):
        _negate(rec, "acc_y")
    res = process_run(run, report=False, jobs=1)
    assert not res.ok
    (where, why), = [f for f in res.failures if f[0] == str(run / "records")]
    assert "accelerometers' x and y are swapped or one is reversed" in why
    assert res.run_level["stator_sense_check"]["reversed"] is True
    assert res.run_level["spin_check"]["reversed"] is False
    assert res.table["flag_stator_mirrored"].all() and not res.table["flag_spin_reversed"].any()
    assert (res.table["confidence"] == 0).all()

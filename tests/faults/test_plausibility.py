"""Plausibility from physics (issue 13): dead channels, runouts no rig allows, baselines no
rotor gives. Each case of the issue's list failed on the main of its day: a flat ``prox_x``
gave the whirl +19.46 Hz instead of -19.46 Hz at confidence 0.998, ``prox_x`` times 1e-30 the
same, times 1e30 runouts of 1.5e30 mm and ``backward_slipping`` at 0.88, one baseline times
1e30 an eccentricity of 1.7e24 mm; all with exit 0 and no warning."""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest

from rubexp.analysis import plausibility as P
from rubexp.analysis.eccentricity import fit_jeffcott_robust, jeffcott_model
from rubexp.pipeline.caps import FLAG_CAPS
from rubexp.pipeline.process import process_run

SAMPLES = Path(__file__).resolve().parents[2] / "data_samples"


def _rewrite(path: Path, channel: str, fn: Callable[[np.ndarray], np.ndarray]) -> None:
    """Replace a stored channel's values by ``fn`` of them (float64, attributes kept)."""
    with h5py.File(path, "r+") as f:
        ds = f[f"channels/{channel}"]
        values, attrs = fn(ds[...].astype(np.float64)), dict(ds.attrs)
        del f[f"channels/{channel}"]
        new = f.create_dataset(f"channels/{channel}", data=values)
        new.attrs.update(attrs)


def _flat(a: np.ndarray) -> np.ndarray:
    return np.full_like(a, a[0])


def _times(k: float) -> Callable[[np.ndarray], np.ndarray]:
    return lambda a: a * k


@pytest.fixture
def run_copy(case2_run_dir: Path, tmp_path: Path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(case2_run_dir, out, ignore=shutil.ignore_patterns("results"))
    return out


def _one_record(run: Path) -> Path:
    return sorted((run / "records").glob("*.h5"))[-1]


@pytest.mark.parametrize(("channel", "fn", "named", "words"), [
    ("prox_x", _flat, "prox_x", "no variation"),
    ("prox_x", _times(1e-30), "prox_x", "prox_y"),  # flat at float precision beside its offset
    ("prox_x", _times(1e30), "prox_y", "of prox_x's"),
])
def test_a_dead_proximeter_fails_its_record(run_copy: Path, channel: str, fn: Callable,
                                            named: str, words: str) -> None:
    """One axis of the orbit dead (flat, or either probe's scale off by 1e30): an orbit with
    one axis is a line, which has no whirl direction, so the record fails, named, in one
    line; the other records are processed as without it."""
    rec = _one_record(run_copy)
    _rewrite(rec, channel, fn)
    res = process_run(run_copy, report=False)
    assert rec.name not in set(res.table["record"])
    (source, msg), = [f for f in res.failures if Path(f[0]).name == rec.name]
    assert f"channels/{named}" in msg and "dead" in msg and words in msg, msg
    assert "\n" not in msg
    assert len(res.table) > 0


def test_both_proximeters_near_zero_fail_the_record(run_copy: Path) -> None:
    """Both probes moving 1e-30 of what they should: below any probe's resolution (1 nm)."""
    rec = _one_record(run_copy)
    for ch in ("prox_x", "prox_y"):
        _rewrite(rec, ch, _times(1e-30))
    res = process_run(run_copy, report=False)
    (_, msg), = [f for f in res.failures if Path(f[0]).name == rec.name]
    assert "near zero" in msg and "wrong units" in msg, msg


@pytest.mark.parametrize("fn", [_flat, _times(1e-30)])
def test_a_dead_accelerometer_caps_the_confidence(run_copy: Path, fn: Callable) -> None:
    """A dead accelerometer leaves the stator's motion on that axis unknown: the rotor's
    speed and whirl are still measured, the regime judged on the relative orbit is capped
    at 0.5 and flagged, the channel named in ``quality`` and the run warns."""
    rec = _one_record(run_copy)
    _rewrite(rec, "acc_y", fn)
    res = process_run(run_copy, report=False)
    t = res.table
    mine, others = t[t["record"] == rec.name], t[t["record"] != rec.name]
    assert len(mine) and mine["flag_dead_channel"].all() and not others["flag_dead_channel"].any()
    assert (mine["confidence"] <= FLAG_CAPS["flag_dead_channel"][0]).all()
    assert mine["quality"].str.contains("channels/acc_y").all()
    assert mine["whirl_hz"].notna().all()
    assert any("dead accelerometer" in w[1] and rec.name in w[1] for w in res.warnings)


def test_runouts_beyond_the_clearance_are_flagged_and_kept_out(run_copy: Path) -> None:
    """Both probes scaled by 1e30 (mm written as nm, say): a relative runout of 1e29 C is
    no rub. The windows get confidence 0 and ``flag_implausible_runout``, the run warns, and
    the run's fits (friction coefficient, transitions) do not use them."""
    rec = _one_record(run_copy)
    for ch in ("prox_x", "prox_y"):
        _rewrite(rec, ch, _times(1e30))
    res = process_run(run_copy, report=False)
    t = res.table
    mine = t[t["record"] == rec.name]
    assert len(mine) and mine["flag_implausible_runout"].all()
    assert (mine["confidence"] == 0).all() and mine["flag_low_confidence"].all()
    assert mine["implausible_runout"].str.contains("beyond the 3 C").all()
    assert not t[t["record"] != rec.name]["flag_implausible_runout"].any()
    (w,) = [w for w in res.warnings if "kept out of the friction fit" in w[1]]
    assert rec.name in w[1]
    from rubexp.analysis.friction import SLIDING_REGIMES

    usable = t[~t["flag_implausible_runout"] & t["regime"].isin(SLIDING_REGIMES)]
    fc = res.run_level["friction_coefficient"]
    assert fc["n_windows"] == int(usable["kinetic_friction_ratio"].notna().sum())


def test_runout_rules_follow_the_geometry() -> None:
    """The relative runout is bounded by the clearance circle's diameter: 2 C is possible,
    3 C is not; without a stator only 0.1 m (the largest air gap) binds the rotor."""
    C = 0.2e-3
    assert P.runout_implausible(2.0 * C, 2.0 * C, C) is None
    assert P.runout_implausible(3.01 * C, 1.0 * C, C) is not None
    assert P.runout_implausible(math.nan, 0.05, C) is None  # a stator-free record
    assert "beyond any rotor's orbit" in P.runout_implausible(math.nan, 0.2, C)


def test_dead_axes_rules() -> None:
    """A line-like orbit 5 degrees off a probe's axis is live (ratio 0.09); a thousandth is
    not; both axes below the floor are named together."""
    assert P.dead_axes({"x": 1.0, "y": math.sin(math.radians(5))}, 1e-9, "m") == {}
    assert set(P.dead_axes({"x": 1.0, "y": 0.9e-3}, 1e-9, "m")) == {"y"}
    assert set(P.dead_axes({"x": 1e-12, "y": 2e-12}, 1e-9, "m")) == {"x", "y"}
    assert P.ac_rms(np.array([1e30, -1e30] * 4)) == pytest.approx(1e30)
    assert P.ac_rms(np.full(8, 3.0)) == 0.0


@pytest.fixture(scope="module")
def case2_baselines(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """A copy of the bundled case 2 and its clean eccentricity."""
    out = tmp_path_factory.mktemp("ecc") / "run"
    shutil.copytree(SAMPLES / "choi1994-case2", out, ignore=shutil.ignore_patterns("results"))
    clean = process_run(out, out_dir=out / "clean", only=["eccentricity"], report=False)
    return out, clean.run_level["eccentricity"]


def test_a_baseline_beyond_any_orbit_is_left_out(case2_baselines: tuple[Path, dict],
                                                 tmp_path: Path) -> None:
    """One baseline scaled by 1e30 on both probes (its 1X: 1e27 m): no rotor orbits beyond
    0.1 m, so it is left out of the fit, named in a warning, and the eccentricity is the
    clean one's within its own standard uncertainty (it was 1.7e24 mm)."""
    src, clean = case2_baselines
    run = tmp_path / "run"
    shutil.copytree(src, run, ignore=shutil.ignore_patterns("results", "clean"))
    bad = sorted((run / "baseline").glob("*.h5"))[4]
    for ch in ("prox_x", "prox_y"):
        _rewrite(bad, ch, _times(1e30))
    res = process_run(run, only=["eccentricity"], report=False)
    ecc = res.run_level["eccentricity"]
    assert ecc["source"] == "baseline_fit" and ecc["n_points"] == clean["n_points"] - 1
    assert ecc["eccentricity_mm"] == pytest.approx(clean["eccentricity_mm"],
                                                   abs=2 * clean["eccentricity_std_mm"])
    (w,) = [w for w in res.warnings if "beyond any rotor's orbit" in w[1]]
    assert Path(w[0]).name == bad.name


def test_a_baseline_with_a_wrong_gain_is_left_out(case2_baselines: tuple[Path, dict],
                                                  tmp_path: Path) -> None:
    """One baseline's probes with twice their sensitivity: the other baselines' fit misses
    it by half its vector, so it is left out and named; the clean set keeps every point."""
    src, clean = case2_baselines
    run = tmp_path / "run"
    shutil.copytree(src, run, ignore=shutil.ignore_patterns("results", "clean"))
    bad = sorted((run / "baseline").glob("*.h5"))[2]
    for ch in ("prox_x", "prox_y"):
        _rewrite(bad, ch, _times(2.0))
    res = process_run(run, only=["eccentricity"], report=False)
    ecc = res.run_level["eccentricity"]
    assert ecc["n_points"] == clean["n_points"] - 1
    assert ecc["eccentricity_mm"] == pytest.approx(clean["eccentricity_mm"], rel=0.01)
    (w,) = [w for w in res.warnings if "not explained by the other baselines" in w[1]]
    assert Path(w[0]).name == bad.name


def test_robust_fit_keeps_clean_sets_and_finds_gross_points() -> None:
    """40 random Jeffcott rotors (f_n 5-50 Hz, zeta 0.005-0.1, 8-12 speeds over 0.3-2 f_n,
    1X noise 0.5 % of the peak): no clean point left out; one point with a gain of 2 or a
    phase 30 degrees off (among those standing 20 sigma out of the noise), left out and the
    right one."""
    rng = np.random.default_rng(2026)
    for _ in range(40):
        fn, zeta = rng.uniform(5, 50), 10 ** rng.uniform(np.log10(0.005), -1)
        n = int(rng.integers(8, 13))
        f = np.sort(fn * rng.uniform(0.3, 2.0, n))
        e = 10 ** rng.uniform(-5, -3)
        z = jeffcott_model(f, e, fn, 2 * zeta, e * 0.05 * np.exp(2j), rng.uniform(-3, 3))
        z = z + 0.005 * np.abs(z).max() * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
        _, kept = fit_jeffcott_robust(f, z)
        assert kept.all(), (fn, zeta, f)
        # a point can be told from the noise only where its vector stands out of it
        sigma = 0.005 * np.abs(z).max()
        k = int(rng.choice(np.flatnonzero(np.abs(z) > 20 * sigma)))
        bad = z.copy()
        bad[k] *= 2.0 if rng.random() < 0.5 else np.exp(1j * np.radians(30))
        _, kept = fit_jeffcott_robust(f, bad)
        assert not kept[k] and kept.sum() == n - 1, (fn, zeta, f, k)

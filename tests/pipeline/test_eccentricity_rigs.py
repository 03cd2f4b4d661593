"""The eccentricity on simulated lab-like rigs (issue 25): anisotropic supports, a precision
gear sampled at 2560 Hz, a baseline whose gear gives no shaft angle.

Short runs: 7-9 stator-free records of 0.5 s, settled six decay times of the free rotor's
transient (the fit's model is the steady 1X), one stator record (a run needs one); the rotor's
loss factor 0.05 keeps that settling short. The 20-rig evaluation is
:mod:`rubexp.bench.eccentricity`.
"""

from __future__ import annotations

import math
from pathlib import Path

import h5py
import numpy as np
import pytest

from rubexp.pipeline.process import process_run
from rubexp.rig import Rig
from rubexp.sim.sensors import SensorSettings
from rubexp.sim.settings import SimSettings, SupportSettings
from rubexp.sim.sweeps import simulate_run

ETA = 0.05
E_M = 0.2e-3


def _rig(fn_hz: float) -> Rig:
    return Rig(name="ecc-test", rotor_mass_kg=0.4, rotor_natural_frequency_hz=fn_hz,
               rotor_loss_factor=ETA, contact_radius_m=3e-3, stator_mass_kg=0.4,
               stator_natural_frequency_hz=1.5 * fn_hz, stator_loss_factor=0.04,
               clearance_m=1e-3, eccentricity_m=E_M, friction_coefficient=0.2, gear_teeth=60,
               lowpass_order=4)


def _simulate(out: Path, rig: Rig, fractions: tuple[float, ...], *, ratio: float = 1.0,
              sample_rate_hz: float = 5000.0, sensors: SensorSettings | None = None) -> Path:
    fn = rig.rotor_natural_frequency_hz
    return simulate_run(
        rig, out, speeds_hz=[0.4 * fn], sweep="up", duration_s=0.5, min_revolutions=4.0,
        settle_s=0.2, sample_rate_hz=sample_rate_hz, seed=25,
        baseline_speeds_hz=[round(r * fn, 2) for r in fractions],
        baseline_settle_s=6.0 / (math.pi * ETA * fn), eccentricity_phase_rad=1.1,
        sensor_settings=sensors,
        sim_settings=SimSettings(supports=SupportSettings(stiffness_ratio_y=ratio)))


@pytest.fixture(scope="module")
def anisotropic_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """Ky/Kx = 0.8 about a 12 Hz geometric mean (10.7 and 13.4 Hz)."""
    run = _simulate(tmp_path_factory.mktemp("aniso") / "run", _rig(12.0),
                    (0.45, 0.7, 0.85, 0.95, 1.05, 1.2, 1.45), ratio=0.8)
    res = process_run(run, out_dir=run / "out", only=["eccentricity"], report=False)
    return run, {"ecc": res.run_level["eccentricity"], "warnings": res.warnings,
                 "failures": res.failures}


def test_anisotropic_supports_found_and_e_unbiased(anisotropic_run: tuple[Path, dict]) -> None:
    """The fit finds two natural frequencies (their ratio within 3 of its sigmas of the
    true sqrt(1 / 0.8) = 1.118), names them in a warning, and its e is within 2 % and 3
    sigma of the truth, where the isotropic fit's is several % off."""
    _, out = anisotropic_run
    ecc = out["ecc"]
    assert ecc["source"] == "baseline_fit" and ecc["anisotropic"] and ecc["model"] == "anisotropic"
    assert ecc["anisotropy_test"]["found"] and ecc["anisotropy_test"]["p_value"] < 1e-3
    true_ratio = math.sqrt(1 / 0.8)
    assert abs(ecc["natural_frequency_ratio"] - true_ratio) <= max(
        3 * ecc["natural_frequency_ratio_std"], 2e-3 * true_ratio)
    assert ecc["natural_frequency_low_hz"] * ecc["natural_frequency_high_hz"] == \
        pytest.approx(144.0, rel=0.01)
    # the stiffer support is the x axis (K_y < K_x): 0 (mod pi) in the probes' frame
    ang = ecc["stiff_axis_angle_rad"]
    assert min(ang, math.pi - ang) < math.radians(3)
    e_mm = ecc["eccentricity_mm"]
    assert abs(e_mm / (E_M * 1e3) - 1) < 0.02
    assert abs(e_mm - E_M * 1e3) <= 3 * ecc["eccentricity_std_mm"]
    assert abs(ecc["isotropic_eccentricity_mm"] / (E_M * 1e3) - 1) > 0.02
    (w,) = [w for w in out["warnings"] if "anisotropic rotor supports" in w[1]]
    assert f"{ecc['natural_frequency_ratio']:.4f}" in w[1]
    assert not out["failures"]


def test_free_orbit_from_the_larger_axis(anisotropic_run: tuple[Path, dict]) -> None:
    """The free rotor's largest 1X radius is the ellipse's semi-major axis |F| + |B|: beyond
    the forward 1X alone between the two natural frequencies, and what the true rotor
    reaches there (the records' own peak radius)."""
    from rubexp.analysis.baseline_fit import fit_baselines
    from rubexp.results import read_results

    run, out = anisotropic_run
    ecc = out["ecc"]
    rows = ecc["baselines"]
    res = read_results(run / "out")
    assert res.run_level["eccentricity"]["eccentricity_mm"] == ecc["eccentricity_mm"]
    speeds = np.array([r["speed_hz"] for r in rows])
    fit = fit_baselines(speeds, np.array(ecc["vectors_mm"])[:, 0] * 1e-3
                        + 1j * np.array(ecc["vectors_mm"])[:, 1] * 1e-3,
                        np.array([r["backward_mm"] for r in rows]) * 1e-3)
    radius, std = fit.free_radius(12.0)
    forward = abs(complex(np.atleast_1d(fit.predict(12.0))[0]))
    assert radius > forward + 3 * std
    assert fit.predict_backward(12.0) != 0


def test_free_contact_band_from_the_larger_axis(anisotropic_run: tuple[Path, dict]) -> None:
    """run.json's free contact band is where the true rotor's larger semi-axis reaches C
    (within 0.5 %: the fit's f_n and eta to ~0.1 %), wider than an isotropic rotor's of the
    rig's f_n would give."""
    from rubexp import theory
    from rubexp.analysis.eccentricity_aniso import anisotropic_model

    _, out = anisotropic_run
    band = out["ecc"]["free_contact_band_hz"]
    f = np.linspace(5.0, 25.0, 200001)
    fwd, bwd = anisotropic_model(f, E_M, 12.0, ETA, 0j, 0.0, 0.5 * math.log(0.8))
    touch = f[np.abs(fwd) + np.abs(bwd) >= 1e-3]
    assert band[0] == pytest.approx(touch[0], rel=5e-3)
    assert band[1] == pytest.approx(touch[-1], rel=5e-3)
    iso = theory.free_contact_band_hz(_rig(12.0))
    assert iso is not None and iso[1] is not None
    assert band[0] < iso[0] and band[1] > iso[1]


@pytest.fixture(scope="module")
def precision_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """A precision gear (tooth errors 0.05 % of a pitch) at 2560 Hz on a 7 Hz rotor; the
    gear channel of one baseline replaced by a flat line (no shaft angle)."""
    sensors = SensorSettings(gear_tooth_error_rms_rad=5e-4 * 2 * math.pi / 60)
    run = _simulate(tmp_path_factory.mktemp("precision") / "run", _rig(7.0),
                    (0.3, 0.45, 0.6, 0.75, 0.85, 1.15, 1.3, 1.45), sample_rate_hz=2560.0,
                    sensors=sensors)
    dead = sorted((run / "baseline").glob("*.h5"))[3]
    with h5py.File(dead, "r+") as f:
        ds = f["channels/gear"]
        ds[...] = np.zeros(ds.shape, dtype=ds.dtype)
    res = process_run(run, out_dir=run / "out", only=["eccentricity"], report=False)
    return dead, {"ecc": res.run_level["eccentricity"], "warnings": res.warnings,
                  "failures": res.failures}


def test_precision_gear_fitted_from_amplitudes(precision_run: tuple[Path, dict]) -> None:
    """No usable tooth signature: most baselines give amplitudes only, none fails, and e is
    within 3 % and 2 sigma of the truth; an isotropic rotor is not called anisotropic."""
    _, out = precision_run
    ecc = out["ecc"]
    assert not out["failures"]
    assert ecc["source"] == "baseline_fit"
    assert ecc["fit_source"] in ("amplitude", "complex+amplitude")
    assert ecc["phase_aligned"].count(False) >= 4
    assert ecc["n_points"] == 8
    e_mm = ecc["eccentricity_mm"]
    assert abs(e_mm / (E_M * 1e3) - 1) < 0.03
    assert abs(e_mm - E_M * 1e3) <= 2 * ecc["eccentricity_std_mm"]
    assert not ecc["anisotropic"]


def test_baseline_without_shaft_angle_gives_its_amplitude(
        precision_run: tuple[Path, dict]) -> None:
    """The baseline whose gear is flat takes its speed from the orbit's 1X, its amplitude
    into the fit (not aligned), with a note, and no failure."""
    dead, out = precision_run
    (row,) = [r for r in out["ecc"]["baselines"] if Path(r["record"]).name == dead.name]
    assert row["speed_source"] in ("orbit_1x", "nominal")
    assert row["used"] and not row["phase_aligned"]
    assert row["speed_hz"] == pytest.approx(round(0.75 * 7.0, 2), rel=1e-3)
    assert any(Path(w[0]).name == dead.name and "no shaft angle" in w[1]
               for w in out["warnings"])
    assert not any("no shaft angle" in f[1] for f in out["failures"])


def _decimate(path: Path, factor: int) -> None:
    """Keep every ``factor``-th sample of a record (a DAQ at a lower rate: the gear channel,
    not low-passed, is sampled as it is; the proximeters' band is far below the new
    Nyquist frequency)."""
    with h5py.File(path, "r+") as f:
        for group in ("channels", "truth"):
            for name, ds in list(f[group].items()):
                if ds.ndim == 1 and ds.shape[0] > 1000:
                    values, attrs = ds[...][::factor], dict(ds.attrs)
                    del f[f"{group}/{name}"]
                    f.create_dataset(f"{group}/{name}", data=values).attrs.update(attrs)
        f.attrs["sample_rate_hz"] = float(f.attrs["sample_rate_hz"]) / factor


def test_low_daq_rate_baselines_fitted_not_failed(tmp_path: Path) -> None:
    """Recorded at 2560 Hz (simulated at 5120 Hz, every second sample kept): the baselines
    above 14.2 Hz have fewer than 3 samples per gear tooth (2.2 at 19.2 Hz, where the gear
    gives no shaft angle: that baseline failed the run before). None fails the run; e is
    within 3 % and 2 sigma of the truth."""
    run = _simulate(tmp_path / "run", _rig(12.0), (0.45, 0.7, 0.85, 1.15, 1.3, 1.45, 1.6),
                    sample_rate_hz=5120.0)
    for path in (run / "baseline").glob("*.h5"):
        _decimate(path, 2)
    for path in (run / "records").glob("*.h5"):
        _decimate(path, 2)
    res = process_run(run, out_dir=run / "out", only=["eccentricity"], report=False)
    ecc = res.run_level["eccentricity"]
    assert not res.failures, res.failures
    assert ecc["source"] == "baseline_fit" and ecc["n_points"] == 7
    rows = {round(r["speed_hz"], 1): r for r in ecc["baselines"]}
    assert all(r["used"] for r in rows.values())
    assert rows[19.2]["speed_source"] == "orbit_1x" and not rows[19.2]["phase_aligned"]
    e_mm = ecc["eccentricity_mm"]
    assert abs(e_mm / (E_M * 1e3) - 1) < 0.03
    assert abs(e_mm - E_M * 1e3) <= 2 * ecc["eccentricity_std_mm"]


def test_bode_draws_the_anisotropic_forward_response(anisotropic_run: tuple[Path, dict]
                                                     ) -> None:
    """The Bode plot's fit curve is the two axes' forward response: through the measured
    compensated amplitudes within 2 % (an isotropic curve of the same e, f_n and eta misses
    the ones near the resonances by more than 10 %)."""
    from rubexp.report.fig_bently import plot_bode

    _, out = anisotropic_run
    ecc = out["ecc"]
    data = plot_bode(ecc, "ecc-test")
    curve = data.theory["fit_amplitude"]
    measured = data.measured["amplitude_mm"]
    fitted = np.interp(data.measured["speed_hz"], curve[:, 0], curve[:, 1])
    assert np.max(np.abs(fitted / measured - 1)) < 0.02
    iso = plot_bode({**ecc, "anisotropic": False}, "ecc-test").theory["fit_amplitude"]
    iso_fitted = np.interp(data.measured["speed_hz"], iso[:, 0], iso[:, 1])
    assert np.max(np.abs(iso_fitted / measured - 1)) > 0.1
    data.figure.clear()

"""Jeffcott fit: exact data recovers parameters; noisy data within the stated uncertainty."""

import numpy as np
import pytest

from rubexp._validate import RubexpError
from rubexp.analysis.eccentricity import fit_jeffcott, jeffcott_model

SPEEDS = np.linspace(3.0, 25.0, 45)
TRUE = dict(eccentricity_m=0.5e-3, natural_frequency_hz=11.7, loss_factor=0.04,
            slow_roll_m=2e-5 + 1e-5j, phase_rad=0.7)


def _truth(speed):
    return jeffcott_model(speed, TRUE["eccentricity_m"], TRUE["natural_frequency_hz"],
                          TRUE["loss_factor"], TRUE["slow_roll_m"], TRUE["phase_rad"])


def test_exact_data_recovers_parameters():
    fit = fit_jeffcott(SPEEDS, _truth(SPEEDS))
    assert fit.eccentricity_m == pytest.approx(0.5e-3, rel=1e-8)
    assert fit.natural_frequency_hz == pytest.approx(11.7, rel=1e-8)
    assert fit.loss_factor == pytest.approx(0.04, rel=1e-6)
    assert fit.slow_roll_m == pytest.approx(2e-5 + 1e-5j, abs=1e-12)
    assert fit.phase_rad == pytest.approx(0.7, abs=1e-8)
    assert fit.residual_rms_m < 1e-12


def test_noisy_data_within_reported_uncertainty():
    sigma = 1e-5  # 10 um per component against a 0.5 mm eccentricity and ~6 mm peak
    rng = np.random.default_rng(7)
    z_scores = []
    for _ in range(20):
        noise = sigma * (rng.standard_normal(SPEEDS.size) + 1j * rng.standard_normal(SPEEDS.size))
        fit = fit_jeffcott(SPEEDS, _truth(SPEEDS) + noise, sigma=sigma)
        assert fit.eccentricity_m == pytest.approx(0.5e-3, rel=0.05)  # the 5 %
        z_scores.append([(fit.eccentricity_m - 0.5e-3) / fit.eccentricity_std_m,
                         (fit.natural_frequency_hz - 11.7) / fit.natural_frequency_std_hz,
                         (fit.loss_factor - 0.04) / fit.loss_factor_std])
    z_scores = np.array(z_scores)
    # if the uncertainties are right the z-scores are ~N(0, 1): over 20 fits their RMS lies in
    # [0.6, 1.5] with probability > 99 % (chi-square with 20 dof)
    rms = np.sqrt(np.mean(z_scores**2, axis=0))
    assert np.all((rms > 0.6) & (rms < 1.5)), rms


def test_too_few_points_raise():
    with pytest.raises(RubexpError, match="distinct"):
        fit_jeffcott([5.0, 5.0, 6.0, 7.0], np.ones(4, complex))


def test_magnitude_matches_theory_when_available():
    theory = pytest.importorskip("rubexp.theory")
    if not hasattr(theory, "jeffcott_response"):
        pytest.skip("rubexp.theory.jeffcott_response not there yet")
    from rubexp.rig import load_rig

    rig = load_rig("choi1994-case1")
    speed = np.linspace(2.0, 30.0, 15)
    expected = theory.jeffcott_response(rig, speed, 0.5e-3)
    mine = jeffcott_model(speed, 0.5e-3, rig.rotor_natural_frequency_hz, rig.rotor_loss_factor)
    np.testing.assert_allclose(np.abs(mine), np.abs(expected), rtol=1e-9)

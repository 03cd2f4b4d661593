"""Inputs shared by the report's figure tests: a baseline fit as ``run.json`` holds it."""

from __future__ import annotations

import numpy as np

from rubexp.analysis.eccentricity import fit_jeffcott, jeffcott_model

#: Baseline speeds of case 1's sample (both sides of the 11.7 Hz critical, 13 % away).
SPEEDS_HZ = np.array([3.51, 5.26, 7.02, 8.19, 9.36, 10.18, 13.45, 14.04, 15.21, 18.72])


def eccentricity_entry(seed: int = 1) -> dict:
    """``run.json["eccentricity"]`` of a fit to noisy 1X vectors (e 0.5 mm, f_n 11.7 Hz,
    eta 0.026, slow roll 16 um, unbalance at 0.7 rad), written as processing writes it."""
    rng = np.random.default_rng(seed)
    z = jeffcott_model(SPEEDS_HZ, 5e-4, 11.7, 0.026, 1.2e-5 - 1.0e-5j, 0.7)
    z = z + 5e-6 * (rng.standard_normal(z.size) + 1j * rng.standard_normal(z.size))
    fit = fit_jeffcott(SPEEDS_HZ, z)
    return {
        "source": "baseline_fit", "eccentricity_mm": fit.eccentricity_m * 1e3,
        "eccentricity_std_mm": fit.eccentricity_std_m * 1e3,
        "natural_frequency_hz": fit.natural_frequency_hz,
        "natural_frequency_std_hz": fit.natural_frequency_std_hz,
        "loss_factor": fit.loss_factor, "loss_factor_std": fit.loss_factor_std,
        "slow_roll_mm": abs(fit.slow_roll_m) * 1e3, "n_points": fit.n_points,
        "speeds_hz": list(SPEEDS_HZ),
        "vectors_mm": [[v.real * 1e3, v.imag * 1e3] for v in z],
        "slow_roll_vector_mm": [fit.slow_roll_m.real * 1e3, fit.slow_roll_m.imag * 1e3],
        "phase_rad": fit.phase_rad, "phase_std_rad": fit.phase_std_rad,
        "covariance": fit.covariance.tolist(),
        "_fit": fit,
    }


ECC = eccentricity_entry()

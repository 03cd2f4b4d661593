"""The anisotropic Jeffcott rotor's 1X and the baseline fit over complex vectors and
amplitudes (issue 25)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rubexp._validate import RubexpError
from rubexp.analysis.baseline_fit import fit_baselines, fit_baselines_robust
from rubexp.analysis.eccentricity import jeffcott_model
from rubexp.analysis.eccentricity_aniso import anisotropic_model

#: The simulator's default baseline speeds, as fractions of f_n.
FRACTIONS = np.array([0.3, 0.45, 0.6, 0.7, 0.8, 0.87, 1.15, 1.2, 1.3, 1.45, 1.6])


def _axes_1x(f_hz: float, e_m: float, b: float, f1: float, f2: float, g: float,
             alpha: float) -> tuple[complex, complex]:
    """Forward and backward 1X of two 1-DOF oscillators (axes at alpha and alpha + 90 deg)
    driven by the rotating unbalance force, from their time responses over one turn."""
    w = 2 * math.pi * f_hz
    t = np.linspace(0.0, 1.0 / f_hz, 4096, endpoint=False)
    force = e_m * w**2 * np.exp(1j * (w * t + b)) * np.exp(-1j * alpha)  # per unit mass
    x_axes = []
    for fj, part in ((f1, force.real), (f2, force.imag)):
        wj = 2 * math.pi * fj
        # steady response of x'' + c x' + wj^2 x = part: the complex amplitude of part over
        # wj^2 - w^2 + i c w, with c = 2 pi g (g = c / (2 pi m) in Hz)
        amp = 2 * np.mean(part * np.exp(-1j * w * t))
        x_axes.append(np.real(amp / (wj**2 - w**2 + 1j * 2 * math.pi * g * w)
                              * np.exp(1j * w * t)))
    z = (x_axes[0] + 1j * x_axes[1]) * np.exp(1j * alpha)
    return complex(np.mean(z * np.exp(-1j * w * t))), complex(np.mean(z * np.exp(1j * w * t)))


@settings(max_examples=25, deadline=None)
@given(st.floats(5, 50), st.floats(-0.4, 0.4), st.floats(0.005, 0.2), st.floats(0, 2 * math.pi),
       st.floats(0, math.pi), st.floats(0.3, 2.0))
def test_model_is_two_one_dof_axes(f0: float, d: float, eta: float, b: float, alpha: float,
                                   frac: float) -> None:
    """The closed form (forward R0 + e e^{ib} h_s, backward e e^{i(2 alpha - b)} conj(h_d))
    against the two axes' own steady responses, to rounding."""
    f1, f2 = f0 * math.exp(-d / 2), f0 * math.exp(d / 2)
    fwd, bwd = anisotropic_model(frac * f0, 1e-4, f0, eta, 0j, b, d, 2 * alpha - b)
    ref_f, ref_b = _axes_1x(frac * f0, 1e-4, b, f1, f2, eta * f0, alpha)
    scale = abs(ref_f) + abs(ref_b)
    assert abs(complex(fwd) - ref_f) <= 1e-9 * scale
    assert abs(complex(bwd) - ref_b) <= 1e-9 * scale


def test_isotropic_limit_is_the_jeffcott_rotor() -> None:
    f = 12.0 * FRACTIONS
    fwd, bwd = anisotropic_model(f, 3e-4, 12.0, 0.03, 1e-5 - 2e-5j, 0.4, 0.0, 1.3)
    assert np.allclose(fwd, jeffcott_model(f, 3e-4, 12.0, 0.03, 1e-5 - 2e-5j, 0.4),
                       rtol=1e-14, atol=0)
    assert np.all(bwd == 0)


def _noisy(rng: np.random.Generator, f0: float, d: float, sigma_rel: float, *,
           unaligned: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    f = f0 * FRACTIONS
    e = 10 ** rng.uniform(-5, -3)
    fwd, bwd = anisotropic_model(f, e, f0, rng.uniform(0.02, 0.06), e * 0.05 * np.exp(2j),
                                 rng.uniform(-3, 3), d, rng.uniform(-3, 3))
    s = sigma_rel * float(np.abs(fwd).max())
    fwd = fwd + s * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
    bwd = bwd + s * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size))
    groups = np.arange(f.size) if unaligned else np.zeros(f.size, dtype=int)
    if unaligned:  # every record its own shaft-angle origin
        phi = rng.uniform(-np.pi, np.pi, f.size)
        fwd, bwd = fwd * np.exp(-1j * phi), bwd * np.exp(1j * phi)
    return f, fwd, bwd, groups, e


@pytest.mark.parametrize("unaligned", [False, True])
def test_anisotropic_rotor_found_and_unbiased(unaligned: bool) -> None:
    """Ky/Kx = 0.8 (f_2/f_1 = 0.894): the isotropic fit is 5-12 % off, the anisotropic one
    within 3 of its sigmas (noise 0.2 % of the peak), its frequency ratio within 3 sigmas,
    from complex vectors and from amplitudes alike."""
    rng = np.random.default_rng(7 + unaligned)
    d = 0.5 * math.log(0.8)
    f, fwd, bwd, groups, e = _noisy(rng, 12.0, d, 0.002, unaligned=unaligned)
    fit = fit_baselines(f, fwd, bwd, groups)
    assert fit.anisotropic and fit.anisotropy is not None and fit.anisotropy.p_value < 1e-10
    assert fit.source == ("amplitude" if unaligned else "complex")
    assert abs(fit.isotropic_eccentricity_m / e - 1) > 0.03
    assert abs(fit.eccentricity_m - e) <= 3 * fit.eccentricity_std_m
    assert abs(fit.natural_frequency_ratio - math.exp(-d)) <= 3 * fit.natural_frequency_ratio_std
    lo, hi = fit.natural_frequencies_hz
    assert lo * hi == pytest.approx(fit.natural_frequency_hz**2, rel=1e-12)


def test_isotropic_rotors_raise_few_false_alarms_and_cover_the_truth() -> None:
    """12 noisy isotropic sets, half amplitude-only: the test's false-alarm rate is 1e-3, so
    none is expected (two or more: chance 7e-5); the 2-sigma interval covers e on >= 10 of
    12 (95 % nominal; 9 or fewer: chance 2 %)."""
    rng = np.random.default_rng(25)
    alarms = covered = 0
    for k in range(12):
        f, fwd, bwd, groups, e = _noisy(rng, rng.uniform(5, 50), 0.0, 0.003,
                                        unaligned=bool(k % 2))
        fit = fit_baselines(f, fwd, bwd, groups)
        alarms += fit.anisotropic
        covered += abs(fit.eccentricity_m - e) <= 2 * fit.eccentricity_std_m
    assert alarms <= 1
    assert covered >= 10


def test_missing_phase_widens_the_uncertainty() -> None:
    """The same vectors fitted as complex and as amplitudes: the amplitudes' e is as right
    (within 3 sigma) and its sigma larger (less information, same scatter)."""
    rng = np.random.default_rng(3)
    f, fwd, bwd, _, e = _noisy(rng, 15.0, 0.0, 0.003, unaligned=False)
    both = [fit_baselines(f, fwd, bwd, g) for g in (np.zeros(f.size), np.arange(f.size))]
    assert [b.source for b in both] == ["complex", "amplitude"]
    assert both[1].eccentricity_std_m > both[0].eccentricity_std_m
    for b in both:
        assert abs(b.eccentricity_m - e) <= 3 * b.eccentricity_std_m
    mixed = fit_baselines(f, fwd, bwd, np.r_[np.zeros(6), np.arange(1, 6)].astype(int))
    assert mixed.source == "complex+amplitude"
    assert mixed.phase_aligned == (True,) * 6 + (False,) * 5


def test_amplitude_outlier_left_out() -> None:
    """An amplitude-only record with twice its gain is left out, and only it."""
    rng = np.random.default_rng(11)
    f, fwd, bwd, groups, _ = _noisy(rng, 14.0, 0.0, 0.002, unaligned=True)
    k = 4  # 0.8 f_n: its 1X far above the noise
    fwd[k], bwd[k] = 2 * fwd[k], 2 * bwd[k]
    _, kept = fit_baselines_robust(f, fwd, bwd, groups)
    assert not kept[k] and kept.sum() == f.size - 1


def test_too_little_information_is_refused() -> None:
    """Five amplitude-only records give 5 + 1 forward numbers for 6 parameters."""
    f = 10.0 * FRACTIONS[:5]
    fwd, bwd = anisotropic_model(f, 1e-4, 10.0, 0.03)
    with pytest.raises(RubexpError, match="forward numbers"):
        fit_baselines(f, fwd, bwd, np.arange(5))


def test_free_whirl_at_either_axis_natural_frequency_is_explained() -> None:
    """On anisotropic supports a free rotor rings at f_low and at f_high: a no_rub window
    whirling at f_high (10 % above the geometric mean) is unexplained for an isotropic fit
    and explained for the anisotropic one; a whirl at neither stays unexplained."""
    from rubexp.pipeline.settings import ProcessSettings
    from rubexp.pipeline.window_checks import window_checks
    from rubexp.rig import load_rig

    rig = load_rig("choi1994-case1")
    row = {"regime": "no_rub", "t_start_s": 0.0, "t_end_s": 2.0, "speed_hz": 5.0,
           "rotor_free_line_hz": -12.87, "rotor_free_line_sigma_hz": 0.002,
           "rotor_free_line_mm": 0.5, "rotor_free_line_mirror_mm": 0.01,
           "rotor_free_line_sigma_mm": 0.002, "rotor_free_line_order": 0.0}
    iso = {"source": "baseline_fit", "natural_frequency_hz": 11.7,
           "natural_frequency_std_hz": 0.01, "loss_factor": 0.02}
    aniso = {**iso, "anisotropic": True, "natural_frequency_low_hz": 11.7 / 1.1,
             "natural_frequency_high_hz": 11.7 * 1.1}

    def judged(ecc: dict, r: dict) -> str | None:
        (check,) = [c for c in window_checks(rig, ProcessSettings(), {"eccentricity": ecc})
                    if c.check == "free_whirl"]
        return check.judge(r)

    assert judged(iso, row) is not None
    assert judged(aniso, row) is None
    assert judged(aniso, {**row, "rotor_free_line_hz": -10.64}) is None
    assert judged(aniso, {**row, "rotor_free_line_hz": -20.0}) is not None

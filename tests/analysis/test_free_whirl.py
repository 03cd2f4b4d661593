"""Out of contact a rotor whirls only as a free rotor can, and a stator moves only as a free
stator can (rubexp.analysis.free_whirl). Before the checks, the case-1 sample with its
clearance doubled in rig.toml came out ``no_rub`` at confidence 1 in all 74 windows, 60 of
them whirling backward at up to 2.3 mm, with exit 0 (64 of them wrong); with its
accelerometers' scale a third of the truth, 18 rolling windows were ``no_rub`` at confidence
1. The rotor's check left 4 of the doubled clearance's windows (their slip within half a bin
of 2X or 3X) and 4 of a proximeter scale halved; the stator's check catches those 8. With one
axis's scale halved (acc_x or prox_x alone) the relative orbit of a rolling rotor is an
ellipse that leaves the clearance, and 16 and 23 rolling windows came out ``partial_rub`` at
confidence 0.7 or more; the rolling check (a whirl at -(a/C) Omega takes a continuous
contact) leaves none and 2."""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from rubexp.analysis.eccentricity import JeffcottFit
from rubexp.analysis.free_whirl import (
    driven_stator,
    free_band_hz,
    free_orbit_beyond_clearance,
    rolling_off_clearance,
    unexplained_whirl,
)
from rubexp.analysis.whirl import free_line
from rubexp.signal.spectrum import full_spectrum

_FN, _ETA = 11.7, 0.02


def _row(f_hz: float, own: float = 0.5, mirror: float = 0.01, order: float = 0.0,
         regime: str = "no_rub") -> dict[str, object]:
    return {"regime": regime, "t_start_s": 0.0, "t_end_s": 2.0, "speed_hz": 10.0,
            "rotor_free_line_hz": f_hz, "rotor_free_line_sigma_hz": 0.002,
            "rotor_free_line_mm": own, "rotor_free_line_mirror_mm": mirror,
            "rotor_free_line_sigma_mm": 0.002, "rotor_free_line_order": order}


def test_a_whirl_off_the_natural_frequency_is_unexplained() -> None:
    why = unexplained_whirl(_row(-30.9), _FN, 0.01, _ETA)
    assert why is not None and "backward whirl" in why and "radial_mm" in why
    assert unexplained_whirl(_row(+30.9), _FN, 0.01, _ETA) is not None  # forward alike
    assert "natural_frequency_hz" not in why
    unfitted = unexplained_whirl(_row(-30.9), _FN, 0.0, _ETA, fitted=False)
    assert unfitted is not None and "[rotor] natural_frequency_hz" in unfitted


@pytest.mark.parametrize(("row", "what"), [
    (_row(-11.75), "a free whirl at -f_n (after a contact or a tap)"),
    (_row(+11.65), "a free whirl at +f_n"),
    (_row(-30.0, order=3.0), "a line the shaft carries (3X runout)"),
    (_row(-30.9, own=0.5, mirror=0.499), "a line orbit (mains pickup on both probes)"),
    (_row(-30.9, own=0.005, mirror=0.0), "a whirl within its noise"),
    (_row(-30.9, regime="backward_rolling"), "a window in contact"),
    (_row(math.nan), "no line"),
])
def test_what_a_free_rotor_can_do_passes(row: dict[str, object], what: str) -> None:
    assert unexplained_whirl(row, _FN, 0.01, _ETA) is None, what


def test_the_free_band_holds_the_decay_the_fit_and_a_bin() -> None:
    """K sigma of the line and of f_n, the half-power half-width eta f_n / 2, one bin."""
    band = free_band_hz(_FN, 0.04, _ETA, 0.03, 2.0)
    assert band == pytest.approx(3 * 0.05 + 0.5 * _ETA * _FN + 0.5)
    edge = _FN + free_band_hz(_FN, 0.0, _ETA, 0.002, 2.0)  # the rows' line sigma and window
    assert unexplained_whirl(_row(-(edge - 0.01)), _FN, 0.0, _ETA) is None
    assert unexplained_whirl(_row(-(edge + 0.01)), _FN, 0.0, _ETA) is not None
    assert unexplained_whirl(_row(-(edge + 0.01)), _FN, 0.04, _ETA) is None  # f_n less sure


_FS, _ETA_S = 23.0, 0.06  # the stator's natural frequency (Hz) and loss factor


def _stator_row(f_hz: float, same: float = 1.26, other: float = 0.01, floor: float = 0.0093,
                regime: str = "no_rub") -> dict[str, object]:
    return {"regime": regime, "t_start_s": 0.0, "t_end_s": 2.0, "speed_hz": 6.0,
            "stator_sense_hz": f_hz, "stator_same_sense_mm": same,
            "stator_other_sense_mm": other, "stator_sense_sigma_mm": 0.001,
            "stator_noise_floor_mm": floor}


def test_a_stator_moving_with_its_rotor_out_of_contact_is_driven() -> None:
    why = driven_stator(_stator_row(-18.04), _FS, _ETA_S)
    assert why is not None and "with its rotor" in why and "135 x its noise floor" in why
    assert "radial_mm" in why
    # a slip on a multiple of the speed: runout lines push nothing, so no exemption
    assert driven_stator(_stator_row(-18.0), _FS, _ETA_S) is not None  # -3X
    assert driven_stator(_stator_row(+12.0), _FS, _ETA_S) is not None  # 2X


@pytest.mark.parametrize(("row", "what"), [
    (_stator_row(6.2), "the 1X, within a bin (the unbalance through the base)"),
    (_stator_row(-5.8), "a backward 1X (anisotropic supports)"),
    (_stator_row(-23.5), "the stator ringing at -f_s"),
    (_stator_row(22.0), "the stator ringing at +f_s, inside eta_s f_s / 2 + one bin"),
    (_stator_row(-18.04, same=0.009), "a line below the noise floor"),
    (_stator_row(-18.04, same=0.5, other=0.499), "not turning with the rotor"),
    (_stator_row(-18.04, regime="backward_slipping"), "a window in contact"),
    (_stator_row(-18.04, floor=math.nan), "no noise floor (no stator)"),
    (_stator_row(math.nan), "no line"),
])
def test_what_a_free_stator_can_do_passes(row: dict[str, object], what: str) -> None:
    assert driven_stator(row, _FS, _ETA_S) is None, what


def test_the_stator_band_holds_its_decay_and_a_bin() -> None:
    edge = _FS + 0.5 * _ETA_S * _FS + 0.5  # eta_s f_s / 2 plus one bin of the 2 s window
    assert driven_stator(_stator_row(-(edge - 0.01)), _FS, _ETA_S) is None
    assert driven_stator(_stator_row(-(edge + 0.01)), _FS, _ETA_S) is not None
    assert driven_stator(_stator_row(-(edge + 0.01)), _FS, 2 * _ETA_S) is None

_AC, _AC_TOL = 3.0918, 0.0206  # the case-1 rig's a / C and its tolerance (a and C combined)


def _partial_row(whirl_hz: float, directivity: float = -0.69,
                 regime: str = "partial_rub") -> dict[str, object]:
    return {"regime": regime, "speed_hz": 9.0, "whirl_hz": whirl_hz, "whirl_sigma_hz": 4e-5,
            "directivity": directivity}


def test_a_partial_rub_at_the_rolling_ratio_rolls() -> None:
    rolling = -_AC * 9.0
    why = rolling_off_clearance(_partial_row(rolling * 1.001), _AC, _AC_TOL)
    assert why is not None and "ellipse of axis ratio 0.69" in why and "prox_x" in why
    edge = 3 * _AC_TOL  # K sigma of the tolerances (the whirl's own sigma is negligible)
    assert rolling_off_clearance(_partial_row(rolling * (1 + edge - 1e-4)), _AC, _AC_TOL)
    assert rolling_off_clearance(_partial_row(rolling * (1 - edge + 1e-4)), _AC, _AC_TOL)
    assert rolling_off_clearance(_partial_row(rolling * (1 + edge + 1e-4)), _AC, _AC_TOL) is None
    circle = rolling_off_clearance(_partial_row(rolling, directivity=-1.0), _AC, _AC_TOL)
    assert circle is not None and "no circle of radius C" in circle


@pytest.mark.parametrize(("row", "what"), [
    (_partial_row(-17.8), "a bouncing or slipping backward whirl (-2X, far from -3.09X)"),
    (_partial_row(+27.8), "a forward whirl"),
    (_partial_row(-27.83, regime="backward_rolling"), "a window judged rolling"),
    (_partial_row(math.nan), "no whirl"),
])
def test_what_a_partial_rub_can_do_passes(row: dict[str, object], what: str) -> None:
    assert rolling_off_clearance(row, _AC, _AC_TOL) is None, what


def _fit(std_fn_hz: float = 0.01) -> JeffcottFit:
    cov = np.diag([(2e-6) ** 2, std_fn_hz**2, 0.002**2, 1e-12, 1e-12, 0.005**2])
    return JeffcottFit(eccentricity_m=0.5e-3, natural_frequency_hz=11.7, loss_factor=0.02,
                       slow_roll_m=15e-6 + 0j, phase_rad=0.3, eccentricity_std_m=2e-6,
                       natural_frequency_std_hz=std_fn_hz, loss_factor_std=0.002,
                       slow_roll_std_m=1e-6 + 1e-6j, phase_std_rad=0.005,
                       residual_rms_m=1e-5, n_points=10, covariance=cov)


def test_out_of_contact_where_the_free_rotor_exceeds_the_clearance_is_misjudged() -> None:
    c_m = 1.035e-3
    at = {"regime": "no_rub", "speed_hz": 11.0}  # |h| = 7.8: a free 1X of 3.9 mm
    why = free_orbit_beyond_clearance(at, _fit(), c_m, 0.02)
    assert why is not None and "cannot turn free" in why and "radial_mm" in why
    assert free_orbit_beyond_clearance({**at, "speed_hz": 5.0}, _fit(), c_m, 0.02) is None
    assert free_orbit_beyond_clearance({**at, "regime": "forward_whirl"}, _fit(), c_m,
                                       0.02) is None
    # where the fit cannot tell (f_n uncertain by 1 Hz), the rotor may be free
    assert free_orbit_beyond_clearance(at, _fit(std_fn_hz=1.0), c_m, 0.02) is None
    assert free_orbit_beyond_clearance(at, None, c_m, 0.02) is None  # no baseline fit

def test_free_line_finds_the_strongest_line_beside_the_1x() -> None:
    fs, n, speed = 2000.0, 4000, 10.0
    t = np.arange(n) / fs
    rng = np.random.default_rng(5)
    noise = 1e-7 * (rng.normal(size=n) + 1j * rng.normal(size=n))
    one_x = 2e-3 * np.exp(2j * np.pi * speed * t)
    whirl = full_spectrum(one_x + 5e-4 * np.exp(-2j * np.pi * 31.0 * t) + noise, fs)
    out = free_line(whirl, speed, 1.0)
    assert out["rotor_free_line_hz"] == pytest.approx(-31.0, abs=1e-3)
    assert out["rotor_free_line_mm"] == pytest.approx(0.5, rel=1e-3)
    assert out["rotor_free_line_mirror_mm"] < 1e-3 * out["rotor_free_line_mm"]
    assert out["rotor_free_line_order"] == 0
    assert 0 < out["rotor_free_line_sigma_hz"] < 1e-3
    runout = full_spectrum(one_x + 2e-5 * np.exp(-2j * np.pi * 2 * speed * t) + noise, fs)
    assert free_line(runout, speed, 1.0)["rotor_free_line_order"] == 2
    assert math.isnan(free_line(runout, 0.0, 1.0)["rotor_free_line_hz"])
    # a whirl 0.6 bin off 3X is no shaft line (the gear's speed is good to 1e-4), unless
    # the speed spread that much in the window (a ramp)
    near = full_spectrum(one_x + 1e-3 * np.exp(-2j * np.pi * 30.3 * t) + noise, fs)
    assert free_line(near, speed, 1.0)["rotor_free_line_order"] == 0
    assert free_line(near, speed, 1.0, speed_std_hz=0.1)["rotor_free_line_order"] == 3


def test_a_clearance_too_large_in_rig_toml_caps_the_no_rub_it_gives(case2_run_dir: Path,
                                                                    tmp_path: Path) -> None:
    """Twice the clearance in rig.toml: the relative orbit never reaches it, every window is
    judged out of contact, and the whirling ones are flagged, capped at 0.5 and warned of;
    the true rig's run flags none."""
    from rubexp.pipeline.process import process_run
    from rubexp.rig import load_rig

    good = process_run(case2_run_dir, out_dir=tmp_path / "good", report=False, jobs=1)
    assert good.ok and not good.table["flag_unexplained_whirl"].any()
    assert not good.table["flag_stator_driven"].any()
    whirling = good.table["regime"].isin(["backward_rolling", "backward_slipping"])
    assert whirling.any()

    run = tmp_path / "run"
    shutil.copytree(case2_run_dir, run, ignore=shutil.ignore_patterns("results"))
    c_mm = load_rig(run).clearance_m * 1e3
    text = (run / "rig.toml").read_text()
    assert f"radial_mm = {c_mm:g}" in text or "radial_mm" in text
    lines = [f"radial_mm = {2 * c_mm!r}" if ln.strip().startswith("radial_mm") else ln
             for ln in text.splitlines()]
    (run / "rig.toml").write_text("\n".join(lines) + "\n")
    res = process_run(run, report=False, jobs=1)
    t = res.table.set_index(["record", "window"])
    g = good.table.set_index(["record", "window"])
    moved = g.index[whirling.to_numpy()]
    assert (t.loc[moved, "regime"] == "no_rub").all()  # the contact is lost ...
    assert t.loc[moved, "flag_unexplained_whirl"].all()  # ... and the check says so
    assert (t.loc[moved, "confidence"] <= 0.5).all()
    assert t.loc[moved, "reasons"].str.contains("no free rotor whirls so").all()
    assert any("judged out of contact whirl as no free rotor does" in w for _, w in
               res.warnings)
    assert res.run_level["free_whirl_check"]["n_unexplained"] == len(moved)
    from rubexp.pipeline.caps import plausible

    kept = plausible(res.table.to_dict("records"))  # what the transitions are fitted on
    assert not any(r["flag_unexplained_whirl"] for r in kept)
    assert len(kept) == len(res.table) - len(moved)


def _double_clearance(run: Path) -> None:
    text = (run / "rig.toml").read_text()
    assert "radial_mm = 1.035" in text
    (run / "rig.toml").write_text(text.replace("radial_mm = 1.035", "radial_mm = 2.07"))


def _third_of_the_accelerometer_scale(run: Path) -> None:
    import h5py

    for rec in (run / "records").glob("*.h5"):
        with h5py.File(rec, "r+") as f:
            for name in ("acc_x", "acc_y"):
                f[f"channels/{name}"].attrs["scale"] = f[f"channels/{name}"].attrs["scale"] / 3
                # (the records' own truth is left as it was: the motion did not change)


def _half_the_proximeter_scale(run: Path) -> None:
    _scale(run, ("prox_x", "prox_y"), 0.5)


def _scale(run: Path, channels: tuple[str, ...], k: float) -> None:
    import h5py

    for rec in (*(run / "records").glob("*.h5"), *(run / "baseline").glob("*.h5")):
        with h5py.File(rec, "r+") as f:
            for name in channels:
                if f"channels/{name}" in f:
                    f[f"channels/{name}"].attrs["scale"] = f[f"channels/{name}"].attrs["scale"] * k


def _half_the_x_accelerometer_scale(run: Path) -> None:
    _scale(run, ("acc_x",), 0.5)


def _half_the_x_proximeter_scale(run: Path) -> None:
    _scale(run, ("prox_x",), 0.5)


@pytest.mark.parametrize("spoil", [_double_clearance, _third_of_the_accelerometer_scale,
                                   _half_the_proximeter_scale, _half_the_x_accelerometer_scale,
                                   _half_the_x_proximeter_scale])
def test_no_confident_wrong_regime_from_a_misjudged_contact(
        spoil: Callable[[Path], None], tmp_path: Path) -> None:
    """The case-1 sample (74 windows with their truth) under a wrong clearance, a wrong
    accelerometer scale or a wrong proximeter scale (both axes, or x alone): most regimes
    come out wrong, as they must, but none at confidence 0.7 or more (before the checks:
    64, 18, 6, 16 and 23 such windows, most at confidence 1), except, with prox_x alone
    halved, 2 slipping windows judged ``partial_rub``: their slip is far from rolling, and
    the rotor and the stator are in contact either way."""
    from rubexp.analysis.truth import compare_with_truth
    from rubexp.pipeline.process import process_run

    samples = Path(__file__).resolve().parents[2] / "data_samples" / "choi1994-case1"
    run = tmp_path / "run"
    shutil.copytree(samples, run, ignore=shutil.ignore_patterns("results"))
    spoil(run)
    res = process_run(run, report=False, jobs=2, only=["regime"])
    df = compare_with_truth(run, res.table)
    wrong = df[~df["regime_ok"]]
    assert len(wrong) >= 30  # the contact is misjudged in most windows ...
    sure = wrong[wrong["confidence"] >= 0.7]
    shown = sure[["record", "regime", "true_regime", "confidence"]]
    if spoil is not _half_the_x_proximeter_scale:
        assert sure.empty, shown  # ... and it says so
    else:
        assert len(sure) <= 2 and (sure["regime"] == "partial_rub").all(), shown
        assert (sure["true_regime"] == "backward_slipping").all(), shown


@pytest.mark.parametrize("k", [0.5, 2.0])
def test_a_proximeter_scale_off_shows_in_the_eccentricity_against_the_rig(
        tmp_path: Path, k: float) -> None:
    """The baseline fit's eccentricity scales with the proximeters' scale: the case-2 sample
    with both probes' scale times k on its baselines warns that the fit is k x rig.toml's; as
    recorded it does not (the fit within 3 of its sigma of the rig's 0.5 mm)."""
    import h5py

    from rubexp.pipeline.process import process_run

    samples = Path(__file__).resolve().parents[2] / "data_samples" / "choi1994-case2"
    run = tmp_path / "run"
    shutil.copytree(samples, run, ignore=shutil.ignore_patterns("results"))
    good = process_run(run, out_dir=tmp_path / "good", report=False, jobs=1,
                       only=["eccentricity"])
    assert good.run_level["eccentricity"]["source"] == "baseline_fit"
    assert not any("fitted eccentricity" in w for _, w in good.warnings)
    for rec in (run / "baseline").glob("*.h5"):
        with h5py.File(rec, "r+") as f:
            for name in ("prox_x", "prox_y"):
                f[f"channels/{name}"].attrs["scale"] = f[f"channels/{name}"].attrs["scale"] * k
    res = process_run(run, report=False, jobs=1, only=["eccentricity"])
    (why,) = [w for _, w in res.warnings if "fitted eccentricity" in w]
    ratio = float(why.split(" is ")[1].split(" x ")[0])
    assert ratio == pytest.approx(k, rel=0.01) and "rig.toml's 0.5 mm" in why


@pytest.mark.parametrize("exponent", [-0.25, 0.25])
def test_an_anisotropic_rotors_free_mode_is_no_unexplained_whirl(exponent: float) -> None:
    """Supports with K_y / K_x = 0.75 split the rotor's natural frequency into
    ``f_n 0.75^(-+1/4)`` about the geometric mean the rig file states, each mode a line along
    its axis: on the lab box such a free mode (10.61 Hz = 1.03 f_n, directivity 0.02, its
    sigma 0.1 % of it) capped 6 of 200 right no_rub windows at 0.5. A circular whirl at the
    same frequency is still flagged."""
    f = _FN * 0.75 ** exponent
    sigma = 0.001 * 0.13
    line = {**_row(f, own=0.13, mirror=0.125), "rotor_free_line_sigma_mm": sigma}
    assert abs(f - _FN) > free_band_hz(_FN, 0.0, _ETA, 0.002, 2.0)  # off the isotropic band
    assert unexplained_whirl(line, _FN, 0.0, _ETA, fitted=False) is None
    whirl = {**line, "rotor_free_line_mirror_mm": 0.01}
    assert unexplained_whirl(whirl, _FN, 0.0, _ETA, fitted=False) is not None

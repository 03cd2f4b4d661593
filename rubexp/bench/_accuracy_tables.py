"""Table 2 of ``rubexp bench process``: time against error of the whirl and runout estimates.

See :mod:`rubexp.bench.process` for what the table holds; this module builds it.
"""

from __future__ import annotations

import math
import shutil
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from rubexp._validate import SettingsError
from rubexp.pipeline.settings import ProcessSettings

__all__ = ["tail_run", "table2"]

def tail_run(source_run: str | Path, dst: str | Path, length_s: float) -> Path:
    """A run directory whose records are the last ``length_s`` of those of ``source_run``.

    Channels (stored values, scale and offset unchanged) and truth arrays are cut alike;
    root attributes are kept. Raises :class:`SettingsError` when a record is shorter.
    """
    from rubexp import io
    from rubexp.record import Record, Truth

    src, out = Path(source_run), Path(dst)
    (out / "records").mkdir(parents=True)
    shutil.copy2(src / "rig.toml", out / "rig.toml")
    for rec in io.read_run(src).records:
        n = int(round(length_s * rec.sample_rate_hz))
        if not 0 < n <= rec.n_samples:
            raise SettingsError(f"{rec.n_samples} samples, cannot keep {n}", source=rec.source,
                                field="length_s", expected="a length within the record")
        truth = rec.truth()
        cut = None if truth is None else Truth(
            {k: np.asarray(v)[-n:] for k, v in truth.arrays.items()}, dict(truth.attrs))
        infos = rec.channels
        new = Record.from_arrays(
            {k: rec.raw(k)[-n:] for k in infos}, {k: i.units for k, i in infos.items()},
            rec.sample_rate_hz, stator_present=rec.stator_present,
            scale={k: i.scale for k, i in infos.items()},
            offset={k: i.offset for k, i in infos.items()}, truth=cut,
            nominal_speed_hz=rec.nominal_speed_hz, start_time=rec.start_time,
            description=rec.description, source=Path(rec.source).name, extra=rec.extra)
        io.write(new, out / "records" / Path(rec.source).name)
    return out


#: Table 2: simulated speeds (Hz, run-up), record lengths analysed (s) and the sampling.
ACCURACY_SPEEDS_HZ = (3.0, 5.0, 7.0, 9.0, 13.0, 17.0)
LENGTHS_S = (0.5, 1.0, 2.0, 4.0)
#: The default length: the samples' record length and ``ProcessSettings().window_s``.
DEFAULT_LENGTH_S = ProcessSettings().window_s
WINDOWS = ("hann", "blackmanharris", "flattop", "boxcar")
_SIM_RATE_HZ = 4800.0
_SIM_CASES = ("choi1994-case1", "choi1994-case2")
_SEARCH_HALF_BINS = 3  # 2c: search +-3 bins around the pipeline's line (a window main lobe)


def _simulate_cases(work: Path) -> dict[str, Path]:
    from rubexp.rig import load_rig
    from rubexp.sim.sweeps import paper_triggers, simulate_run

    out = {}
    for case in _SIM_CASES:
        rig = load_rig(case)
        out[case] = simulate_run(
            rig, work / "sim" / case, speeds_hz=ACCURACY_SPEEDS_HZ, sweep="up",
            duration_s=max(LENGTHS_S), settle_s=1.0, sample_rate_hz=_SIM_RATE_HZ, seed=11,
            baseline=False, truth_detail="full",
            backward_trigger_hz=paper_triggers(rig)["backward_trigger_hz"])
    return out


def _through_lowpass(z: np.ndarray, fs_hz: float, lowpass_hz: float, order: int) -> np.ndarray:
    """``z`` through the acquisition's causal Butterworth and ingestion's zero-phase one."""
    from scipy import signal as sps

    sos = sps.butter(order, lowpass_hz, btype="lowpass", output="sos", fs=fs_hz)
    npad = min(z.size - 1, int(0.05 * fs_hz))  # > 10 time constants of the causal filter
    ext = np.concatenate([2 * z[0] - z[npad:0:-1], z])
    analog = (sps.sosfilt(sos, ext.real) + 1j * sps.sosfilt(sos, ext.imag))[npad:]
    return sps.sosfiltfilt(sos, analog.real) + 1j * sps.sosfiltfilt(sos, analog.imag)


def _true_orbits(run_dir: Path) -> dict[str, dict[str, np.ndarray]]:
    """Per record: the true rotor and stator orbits (spin frame), raw and low-passed."""
    from rubexp.io import read_run
    from rubexp.io.ingest import spin_frame

    run = read_run(run_dir)
    rig = run.rig
    order = rig.effective_lowpass_order
    out = {}
    for rec in run.records:
        truth = rec.truth()
        if truth is None:
            raise SettingsError("has no simulator truth", source=rec.source, field="truth",
                                expected="a simulated run")
        a = truth.arrays
        rotor = spin_frame(a["rotor_x_m"], a["rotor_y_m"], rig.spin)
        stator = spin_frame(a["stator_x_m"], a["stator_y_m"], rig.spin)
        fs = rec.sample_rate_hz
        out[Path(rec.source).name] = {
            "rotor_raw": rotor, "rotor": _through_lowpass(rotor, fs, rig.lowpass_hz, order),
            "stator": _through_lowpass(stator, fs, rig.lowpass_hz, order)}
    return out


def _timed_process(runs: Sequence[Path], out_root: Path, settings: ProcessSettings, only: str
                   ) -> tuple[pd.DataFrame, float, int, int]:
    """Process every run; (results joined with the truth, wall s per record, n, n failed)."""
    from rubexp.analysis.truth import compare_with_truth
    from rubexp.pipeline.process import process_run

    frames, wall, n, n_failed = [], 0.0, 0, 0
    for i, run_dir in enumerate(runs):
        t0 = time.perf_counter()
        res = process_run(run_dir, out_dir=out_root / f"{i}", settings=settings, only=only,
                          force=True)
        wall += time.perf_counter() - t0
        n += res.n_records
        n_failed += res.n_failed
        if res.results_csv is not None and res.n_records > res.n_failed:
            df = compare_with_truth(run_dir, pd.read_csv(res.results_csv))
            frames.append(df.assign(case=run_dir.name))
    df = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    return df, wall / max(n, 1), n, n_failed


def _whirl_errors(df: pd.DataFrame) -> tuple[pd.DataFrame, int]:
    """Rows where the whirl is one line (not mostly partial rub), with |error| in Hz and bins;
    and how many rows were left out."""
    if df.empty:
        return df, 0
    keep = df[df["true_regime"] != "partial_rub"].copy()
    keep["abs_err_hz"] = (keep["whirl_hz"] - keep["true_whirl_hz"]).abs()
    keep["abs_err_bins"] = keep["abs_err_hz"] * (keep["t_end_s"] - keep["t_start_s"])
    return keep, len(df) - len(keep)


def _fmt(x: float, spec: str) -> str:
    return "n/a" if not np.isfinite(x) else format(x, spec)


def _table2a(tails: dict[float, list[Path]], work: Path
             ) -> tuple[list[str], dict[float, pd.DataFrame]]:
    """Whirl error against record length and window, through the pipeline."""
    lines = ["2a. Whirl frequency through the pipeline (only='whirl'): |error| against truth",
             f"{'length s':>8} {'window':>15} {'n':>3} {'excl':>4} {'fail':>4} "
             f"{'median Hz':>9} {'max Hz':>8} {'max bins':>8} {'ms/rec':>7}"]
    default_window = ProcessSettings().spectrum_window
    kept: dict[float, pd.DataFrame] = {}
    for length in LENGTHS_S:
        for window in WINDOWS:
            df, per_rec, _, n_failed = _timed_process(
                tails[length], work / f"2a_{length}_{window}",
                ProcessSettings(spectrum_window=window), "whirl")
            ok, n_excl = _whirl_errors(df)
            if window == default_window:
                kept[length] = ok
            e = ok["abs_err_hz"] if len(ok) else pd.Series([math.nan])
            b = ok["abs_err_bins"] if len(ok) else pd.Series([math.nan])
            mark = "*" if window == default_window and length == DEFAULT_LENGTH_S else " "
            lines.append(f"{length:>8g} {window:>15} {len(ok):>3} {n_excl:>4} {n_failed:>4} "
                         f"{_fmt(e.median(), '9.4f'):>9} {_fmt(e.max(), '8.4f'):>8} "
                         f"{_fmt(b.max(), '8.3f'):>8} {1e3 * per_rec:>7.1f} {mark}")
        lines.append("")
    return lines, kept


def _table2b(tails: dict[float, list[Path]], truths: dict[tuple[str, str], dict],
             clearance_m: dict[str, float], work: Path) -> list[str]:
    """Runout errors against record length (in % of the clearance)."""
    from rubexp.analysis.features import orbit_runout

    trim = ProcessSettings().edge_trim_fraction
    lines = ["2b. Runouts (only='runout'): measured - true 0-peak radius, % of C (true orbit "
             "through |H|^3; 'raw': unfiltered true orbit, so the low-pass and the probes' "
             "slow-roll runout count); stator over rubbing records, 'no-rub floor' = largest "
             "stator runout measured where the true one is 0",
             f"{'length s':>8} {'n':>3} {'fail':>4} {'rotor mean':>10} {'rotor max':>9} "
             f"{'raw mean':>8} {'stator mean':>11} {'stator max':>10} {'no-rub floor':>12} "
             f"{'ms/rec':>7}"]
    for length in LENGTHS_S:
        df, per_rec, _, n_failed = _timed_process(tails[length], work / f"2b_{length}",
                                                  ProcessSettings(), "runout")
        err: dict[str, list[float]] = {"rotor": [], "raw": [], "stator": [], "floor": []}
        for row in df.itertuples(index=False):
            t = truths[(row.case, row.record)]
            n = int(round((row.t_end_s - row.t_start_s) * _SIM_RATE_HZ))
            e = int(trim * n)
            c = clearance_m[row.case]
            err["rotor"].append(100 * (row.rotor_runout_mm * 1e-3
                                       - orbit_runout(t["rotor"][-n:])[0]) / c)
            err["raw"].append(100 * (row.rotor_runout_mm * 1e-3
                                     - orbit_runout(t["rotor_raw"][-n:])[0]) / c)
            stator_err = 100 * (row.stator_runout_mm * 1e-3
                                - orbit_runout(t["stator"][-n:][e:n - e])[0]) / c
            err["floor" if row.true_regime == "no_rub" else "stator"].append(stator_err)
        a = {k: np.asarray(v) if v else np.array([math.nan]) for k, v in err.items()}
        mark = "*" if length == DEFAULT_LENGTH_S else " "
        lines.append(f"{length:>8g} {len(df):>3} {n_failed:>4} "
                     f"{_fmt(np.mean(a['rotor']), '+10.3f'):>10} "
                     f"{_fmt(np.max(np.abs(a['rotor'])), '9.3f'):>9} "
                     f"{_fmt(np.mean(a['raw']), '+8.3f'):>8} "
                     f"{_fmt(np.mean(a['stator']), '+11.3f'):>11} "
                     f"{_fmt(np.max(np.abs(a['stator'])), '10.3f'):>10} "
                     f"{_fmt(np.max(a['floor']), '12.3f'):>12} "
                     f"{1e3 * per_rec:>7.1f} {mark}")
    return lines


def _table2c(tails: dict[float, list[Path]], kept: dict[float, pd.DataFrame]) -> list[str]:
    """Peak interpolation at the signal level on the pipeline's rotor orbit."""
    from rubexp.io import read_run
    from rubexp.io.ingest import prepare, spin_frame
    from rubexp.signal.peaks import PEAK_METHODS
    from rubexp.signal.spectrum import DEFAULT_PEAK_METHOD, full_spectrum

    st = ProcessSettings()
    lines = [f"2c. Peak interpolation ({st.spectrum_window} window, rotor orbit, search within "
             f"+-{_SEARCH_HALF_BINS} bins of the pipeline's line): |error| against truth",
             f"{'length s':>8} {'peak':>14} {'n':>3} {'median bins':>11} {'max bins':>8} "
             f"{'median Hz':>9} {'us/rec':>8}"]
    for length in LENGTHS_S:
        ok = kept[length]
        orbits = []
        for run_dir in tails[length]:
            run = read_run(run_dir)
            want = ok[ok["case"] == run_dir.name].set_index("record")
            for rec in run.records:
                name = Path(rec.source).name
                if name in want.index:
                    r = prepare(rec, run.rig)
                    z = spin_frame(r.si("prox_x"), r.si("prox_y"), run.rig.spin)
                    orbits.append((z, r.sample_rate_hz, float(want.loc[name, "whirl_hz"]),
                                   float(want.loc[name, "true_whirl_hz"])))
        for method in PEAK_METHODS:
            errs, bins, best_s = [], [], []
            for z, fs, picked, true in orbits:
                df_hz = fs / z.size
                band = (picked - _SEARCH_HALF_BINS * df_hz, picked + _SEARCH_HALF_BINS * df_hz)
                times, peak = [], None
                for _ in range(3):
                    t0 = time.perf_counter()
                    peak = full_spectrum(z, fs, window=st.spectrum_window).dominant(
                        f_min_hz=st.min_whirl_hz, exclude=[(-fs, band[0]), (band[1], fs)],
                        peak_method=method)
                    times.append(time.perf_counter() - t0)
                best_s.append(min(times))
                assert peak is not None
                errs.append(abs(peak.whirl_hz - true))
                bins.append(errs[-1] / df_hz)
            mark = "*" if method == DEFAULT_PEAK_METHOD and length == DEFAULT_LENGTH_S else " "
            e, b = np.asarray(errs or [math.nan]), np.asarray(bins or [math.nan])
            lines.append(f"{length:>8g} {method:>14} {len(orbits):>3} "
                         f"{_fmt(np.median(b), '11.4f'):>11} {_fmt(np.max(b), '8.4f'):>8} "
                         f"{_fmt(np.median(e), '9.4f'):>9} "
                         f"{_fmt(1e6 * float(np.mean(best_s)) if best_s else math.nan, '8.0f'):>8} "
                         f"{mark}")
        lines.append("")
    return lines


def table2(work: Path) -> str:
    from rubexp.rig import load_rig

    sims = _simulate_cases(work)
    tails = {length: [tail_run(src, work / f"tail_{length}" / case, length)
                      for case, src in sims.items()] for length in LENGTHS_S}
    truths = {(case, name): t for case, src in sims.items()
              for name, t in _true_orbits(src).items()}
    clearance = {case: load_rig(case).clearance_m for case in sims}
    a_lines, kept = _table2a(tails, work)
    b_lines = _table2b(tails, truths, clearance, work)
    c_lines = _table2c(tails, kept)
    head = [f"Table 2: time against error, simulated run-ups {', '.join(_SIM_CASES)} at "
            f"{', '.join(f'{f:g}' for f in ACCURACY_SPEEDS_HZ)} Hz (paper triggers, "
            f"{_SIM_RATE_HZ:g} Hz), last 0.5-4 s of 4 s records; * = defaults "
            f"({DEFAULT_LENGTH_S:g} s = sample record length = window_s); n = records scored, "
            "excl = mostly partial rub, fail = too short (< 2 revolutions after settle_s)", ""]
    return "\n".join(head + a_lines + b_lines + [""] + c_lines)



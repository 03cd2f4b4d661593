"""Regime transition speeds measured in a results table, to set against the theory's.

The theory (:func:`rubexp.theory.transitions`) predicts rotor speeds where a regime becomes
possible or impossible, and the whirl speed at which slipping locks. This module reads the same
quantities from a processed run (``results.csv``: one row per analysed window, with
``speed_hz``, signed ``whirl_hz``, ``regime`` and ``sweep_direction``) under the same keys, so
the report can tabulate measured against predicted.

Measured definitions (run-up = ``"up"`` rows, coast-down = ``"down"`` rows):

``backward_rolling_from_hz``
    Lowest run-up speed classified ``backward_rolling``. Its bracket: the rolling state
    exists at or below that speed; a lower tested speed bounds it only where backward whirl
    was there and could not roll - on the run-up, the previous speed in contact (a previous
    ``no_rub`` speed, out of contact, never tested rolling: a backward whirl seen first
    after it was started from outside, by a tap, and the states coexist), and on the
    coast-down, the speed below the lowest rolling one, where rolling followed down was lost
    (:func:`_rolling_onset_bracket`).
``backward_rolling_to_hz``
    Top of the run-up rolling stretch that starts at ``backward_rolling_from_hz`` (the
    highest speed reached through speeds whose windows all roll).
``backward_slipping_from_hz``
    Lowest run-up speed classified ``backward_slipping``.
``omega_slip_hz``
    Top of the run-up slipping stretch that starts at ``backward_slipping_from_hz`` (where
    slip is broken).
``rolling_down_to_hz``
    On the coast-down, the lowest speed of the rolling stretch that starts at the highest
    rolling speed (rolling holds down to here, then the whirl jumps); slipping rows still on
    the rolling line (whirl >= 0.9 of ``-a Omega / C``) do not end it.
``w_rs_plus_hz``
    Median ``|whirl_hz|`` of the backward-slipping windows (the whirl locks near ``w_rs+``).
``free_contact_band_hz``
    ``[lowest, highest]`` speed classified ``partial_rub`` or ``forward_whirl`` (the free,
    forward-whirling rotor touches the stator; the paper's 9.7-16.3 Hz for case 1).
``forward_whirl_bands_hz``
    ``[[lowest, highest]]`` speed classified ``forward_whirl`` (one band).

Band keys appear in the comparison table as ``<key>.low`` and ``<key>.high``; for a list of
predicted bands the one overlapping the measured band (else the first) is used.

A speed where a regime is first seen is known only to lie between the previous speed tested
and this one; that bracket is kept (``brackets``) so a prediction can be judged against it.
When a table has no run-up rows, its rows of unknown direction count as run-up (coast-down
rows never do).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from rubexp._validate import RubexpError, as_float
from rubexp.record import REGIMES

__all__ = [
    "MeasuredTransitions",
    "TRANSITION_KEYS",
    "sweep_directions",
    "measured_transitions",
    "transition_table",
]

#: Keys compared with the theory, with what each one means (for tables meant for people).
TRANSITION_KEYS: dict[str, str] = {
    "backward_rolling_from_hz": "backward rolling from (rotor speed, run-up)",
    "backward_rolling_to_hz": "backward rolling up to (rotor speed, run-up)",
    "backward_slipping_from_hz": "backward slipping from (rotor speed, run-up)",
    "omega_slip_hz": "backward slipping ends / Omega_slip (rotor speed, run-up)",
    "rolling_down_to_hz": "backward rolling holds down to (rotor speed, coast-down)",
    "w_rs_plus_hz": "whirl while slipping / w_rs+ (|whirl|)",
    "free_contact_band_hz.low": "forward contact (partial rub / forward whirl) from",
    "free_contact_band_hz.high": "forward contact (partial rub / forward whirl) up to",
    "forward_whirl_bands_hz.low": "forward whirl from (rotor speed)",
    "forward_whirl_bands_hz.high": "forward whirl up to (rotor speed)",
}

_UP = {"up", "run-up", "runup", "run_up", "increasing", "ramp_up", "ramp-up"}
_DOWN = {"down", "coast-down", "coastdown", "coast_down", "decreasing", "ramp_down",
         "ramp-down"}
_REQUIRED = ("speed_hz", "whirl_hz", "regime")


@dataclass(frozen=True)
class MeasuredTransitions:
    """Transition speeds read from a results table (Hz; None where not observed).

    Attributes
    ----------
    backward_rolling_from_hz, backward_slipping_from_hz, omega_slip_hz, rolling_down_to_hz
        Rotor speeds (see the module docstring for each definition).
    w_rs_plus_hz : float or None
        Median ``|whirl|`` while backward slipping.
    brackets : dict
        For each rotor-speed key, ``(low, high)``: the transition lies between these two
        tested speeds (``low`` is None when the first speed tested already shows it).
    regime_bands_hz : dict
        ``{direction: {regime: (lowest, highest speed where it was seen)}}``.
    n_windows : int
        Rows of the table used (finite speed and a regime).
    """

    backward_rolling_from_hz: float | None = None
    backward_rolling_to_hz: float | None = None
    backward_slipping_from_hz: float | None = None
    omega_slip_hz: float | None = None
    rolling_down_to_hz: float | None = None
    w_rs_plus_hz: float | None = None
    free_contact_band_hz: tuple[float, float] | None = None
    forward_whirl_bands_hz: tuple[tuple[float, float], ...] = ()
    brackets: dict[str, tuple[float | None, float | None]] = field(default_factory=dict)
    regime_bands_hz: dict[str, dict[str, tuple[float, float]]] = field(default_factory=dict)
    n_windows: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict with the theory's key names (plus brackets and bands)."""
        out: dict[str, Any] = {k: getattr(self, k) for k in TRANSITION_KEYS if "." not in k}
        out["free_contact_band_hz"] = (None if self.free_contact_band_hz is None
                                       else list(self.free_contact_band_hz))
        out["forward_whirl_bands_hz"] = [list(b) for b in self.forward_whirl_bands_hz]
        out["brackets"] = {k: list(v) for k, v in self.brackets.items()}
        out["regime_bands_hz"] = {d: {r: list(b) for r, b in bands.items()}
                                  for d, bands in self.regime_bands_hz.items()}
        out["n_windows"] = self.n_windows
        return out


def _check_table(df: pd.DataFrame, source: str) -> None:
    if not isinstance(df, pd.DataFrame):
        raise RubexpError(f"expected a pandas DataFrame, got {type(df).__name__}",
                          source=source, field="results")
    missing = [c for c in _REQUIRED if c not in df.columns]
    if missing:
        raise RubexpError(f"missing column(s) {', '.join(missing)}", source=source,
                          field="columns", expected=", ".join(_REQUIRED))


def sweep_directions(df: pd.DataFrame) -> np.ndarray:
    """Sweep direction of each row: ``"up"``, ``"down"`` or ``""`` when unknown.

    Uses ``sweep_direction`` when it says up or down; otherwise, for a record analysed in
    several windows (a ramp), the sign of its speed change from first to last window.
    """
    n = len(df)
    out = np.full(n, "", dtype=object)
    if "sweep_direction" in df.columns:
        raw = df["sweep_direction"].fillna("").astype(str).str.strip().str.lower().to_numpy()
        out[np.isin(raw, list(_UP))] = "up"
        out[np.isin(raw, list(_DOWN))] = "down"
    if "record" in df.columns:
        speed = pd.to_numeric(df["speed_hz"], errors="coerce").to_numpy(dtype=float)
        order = (pd.to_numeric(df["t_start_s"], errors="coerce").to_numpy(dtype=float)
                 if "t_start_s" in df.columns else np.arange(n, dtype=float))
        for _, idx in df.groupby("record", sort=False).indices.items():
            idx = np.asarray(idx)
            unknown = idx[out[idx] == ""]
            if unknown.size < 2:
                continue
            s = speed[unknown][np.argsort(order[unknown], kind="stable")]
            s = s[np.isfinite(s)]
            if s.size >= 2 and s[-1] != s[0]:
                out[unknown] = "up" if s[-1] > s[0] else "down"
    return out


def _first_seen(speeds: np.ndarray, is_regime: np.ndarray
                ) -> tuple[float | None, tuple[float | None, float | None]]:
    """Lowest speed with the regime, and the bracket (previous tested speed, that speed)."""
    if not is_regime.any():
        return None, (None, None)
    first = float(np.min(speeds[is_regime]))
    below = speeds[(speeds < first) & ~is_regime]
    return first, (float(below.max()) if below.size else None, first)


def _stretch_end(speeds: np.ndarray, is_regime: np.ndarray
                 ) -> tuple[float | None, tuple[float | None, float | None]]:
    """Highest speed of the stretch that starts at the lowest speed with the regime and goes up
    through speeds whose rows all show it; bracket (that speed, next tested speed)."""
    if not is_regime.any():
        return None, (None, None)
    levels = np.unique(speeds)
    start = float(speeds[is_regime].min())
    end = start
    for s in levels[levels > start]:
        if not is_regime[speeds == s].all():
            break
        end = float(s)
    above = levels[levels > end]
    return end, (end, float(above.min()) if above.size else None)


def _rolling_onset_bracket(up_speeds: np.ndarray, up_regimes: np.ndarray,
                           down_speeds: np.ndarray, down_regimes: np.ndarray
                           ) -> tuple[float | None, tuple[float | None, float | None]]:
    """Lowest run-up rolling speed and the bracket of where rolling becomes possible.

    Upper end: the lowest speed seen rolling, on the run-up or the coast-down. Lower end: the
    highest of (the run-up speed below the first rolling one, if its rows were in contact;
    the coast-down speed below its lowest rolling one, if it does not roll); None when no
    tested speed shows rolling lost.
    """
    first, (below, _) = _first_seen(up_speeds, up_regimes == "backward_rolling")
    if first is None:
        return None, (None, None)
    lows: list[float] = []
    if below is not None and not (up_regimes[up_speeds == below] == "no_rub").all():
        lows.append(below)
    high = first
    rolling_down = down_regimes == "backward_rolling"
    if rolling_down.any():
        lowest = float(down_speeds[rolling_down].min())
        high = min(high, lowest)
        under = down_speeds[down_speeds < lowest]
        if under.size:
            nxt = float(under.max())
            if not (down_regimes[down_speeds == nxt] == "backward_rolling").any():
                lows.append(nxt)
    low = max((x for x in lows if x < high), default=None)
    return first, (low, high)


#: A backward whirl at this fraction of the rolling whirl or more is still on the rolling line.
ROLLING_LINE_RATIO = 0.9


def _rolling_down_to(speeds: np.ndarray, regimes: np.ndarray,
                     rolling_ratio: np.ndarray | None = None
                     ) -> tuple[float | None, tuple[float | None, float | None]]:
    """Lowest speed of the contiguous rolling stretch from the top rolling speed, going down.

    Speeds may repeat (several windows at one speed): the stretch starts at the highest speed
    with any rolling row and continues through lower speeds whose rows all roll. A slipping
    row whose whirl stays on the rolling line (``rolling_ratio >= ROLLING_LINE_RATIO``: a
    slip of a few % of ``a Omega``) does not break the stretch: the whirl has not jumped.
    """
    rolling = regimes == "backward_rolling"
    if rolling_ratio is not None:
        on_line = np.nan_to_num(np.asarray(rolling_ratio, dtype=float)) >= ROLLING_LINE_RATIO
        rolling = rolling | ((regimes == "backward_slipping") & on_line)
    if not rolling.any():
        return None, (None, None)
    levels = np.unique(speeds)[::-1]
    top = float(speeds[rolling].max())
    lowest = top
    for s in levels[levels < top]:
        if not rolling[speeds == s].all():
            break
        lowest = float(s)
    below = levels[levels < lowest]
    return lowest, (float(below.max()) if below.size else None, lowest)


def measured_transitions(results: pd.DataFrame, *, source: str = "results"
                         ) -> MeasuredTransitions:
    """Transition speeds observed in a results table.

    Parameters
    ----------
    results : DataFrame
        The run's results table (``results.csv``): needs ``speed_hz``, ``whirl_hz``,
        ``regime``; uses ``sweep_direction``, ``record`` and ``t_start_s`` when present.
    source : str
        Name used in error messages (the file the table came from).

    Returns
    -------
    MeasuredTransitions

    Raises
    ------
    RubexpError
        When the table misses a required column or names an unknown regime.
    """
    _check_table(results, source)
    speed = pd.to_numeric(results["speed_hz"], errors="coerce").to_numpy(dtype=float)
    whirl = pd.to_numeric(results["whirl_hz"], errors="coerce").to_numpy(dtype=float)
    regime = results["regime"].fillna("").astype(str).to_numpy(dtype=object)
    unknown = sorted({r for r in regime if r and r not in REGIMES})
    if unknown:
        raise RubexpError(f"unknown regime(s) {', '.join(unknown)}", source=source,
                          field="regime", expected="one of " + ", ".join(REGIMES))
    direction = sweep_directions(results)
    keep = np.isfinite(speed) & (regime != "")
    speed, whirl, regime, direction = speed[keep], whirl[keep], regime[keep], direction[keep]
    up = direction == "up"
    if not up.any():
        up = direction != "down"
    down = direction == "down"

    brackets: dict[str, tuple[float | None, float | None]] = {}
    values: dict[str, float | None] = {}
    values["backward_rolling_from_hz"], brackets["backward_rolling_from_hz"] = (
        _rolling_onset_bracket(speed[up], regime[up], speed[down], regime[down]))
    for key, reg, fn in (("backward_rolling_to_hz", "backward_rolling", _stretch_end),
                         ("backward_slipping_from_hz", "backward_slipping", _first_seen),
                         ("omega_slip_hz", "backward_slipping", _stretch_end)):
        values[key], brackets[key] = fn(speed[up], regime[up] == reg)
    ratio = (results["feature_rolling_ratio"].to_numpy(dtype=float)
             if "feature_rolling_ratio" in results.columns else None)
    values["rolling_down_to_hz"], brackets["rolling_down_to_hz"] = _rolling_down_to(
        speed[down], regime[down], None if ratio is None else ratio[down])
    slipping = (regime == "backward_slipping") & np.isfinite(whirl)
    w_rs = float(np.median(np.abs(whirl[slipping]))) if slipping.any() else None

    contact = np.isin(regime, ["partial_rub", "forward_whirl"])
    free_band = ((float(speed[contact].min()), float(speed[contact].max()))
                 if contact.any() else None)
    fwd = regime == "forward_whirl"
    fwd_bands = (((float(speed[fwd].min()), float(speed[fwd].max())),) if fwd.any() else ())
    bands: dict[str, dict[str, tuple[float, float]]] = {}
    for name, mask in (("up", up), ("down", down), ("all", np.ones_like(up))):
        per: dict[str, tuple[float, float]] = {}
        for reg in REGIMES:
            m = mask & (regime == reg)
            if m.any():
                per[reg] = (float(speed[m].min()), float(speed[m].max()))
        if per:
            bands[name] = per
    return MeasuredTransitions(w_rs_plus_hz=w_rs, free_contact_band_hz=free_band,
                               forward_whirl_bands_hz=fwd_bands, brackets=brackets,
                               regime_bands_hz=bands,
                               n_windows=int(keep.sum()), **values)


def _band(value: Any, near: Any = None) -> tuple[float, float]:
    """(low, high) of a band value: ``[lo, hi]``, ``[[lo, hi], ...]`` or None (NaN)."""
    if value is None or (isinstance(value, (list, tuple)) and len(value) == 0):
        return math.nan, math.nan
    if isinstance(value[0], (list, tuple)):
        bands = [_band(b) for b in value]
        ref = _band(near) if near is not None else (math.nan, math.nan)
        if math.isfinite(ref[0]):
            for lo, hi in bands:
                if lo <= ref[1] and (not math.isfinite(hi) or hi >= ref[0]):
                    return lo, hi
        return bands[0]
    hi = as_float(value[1])
    return as_float(value[0]), (math.inf if value[1] is None else hi)


def _value(d: Mapping[str, Any], key: str, near: Mapping[str, Any] | None = None) -> float:
    if "." not in key:
        return as_float(d.get(key))
    base, side = key.split(".")
    lo, hi = _band(d.get(base), None if near is None else near.get(base))
    return lo if side == "low" else hi


def _model_error(model: Mapping[str, Any], key: str) -> float:
    err = model.get("error_hz") or {}
    if "." not in key:
        return as_float(err.get(key))
    base, side = key.split(".")
    pair = err.get(base)
    if not isinstance(pair, (list, tuple)) or len(pair) != 2:
        return math.nan
    return as_float(pair[0] if side == "low" else pair[1])


def transition_table(measured: MeasuredTransitions | Mapping[str, Any],
                     predicted: Mapping[str, Any],
                     model: Mapping[str, Any] | None = None) -> pd.DataFrame:
    """Measured against predicted transitions, one row per key of :data:`TRANSITION_KEYS`.

    Parameters
    ----------
    measured : MeasuredTransitions or mapping
        From :func:`measured_transitions` (or its ``to_dict()``).
    predicted : mapping
        The theory's ``transitions(rig).to_dict()`` (the paper's criteria); keys it lacks
        give NaN.
    model : mapping, optional
        The model's own transitions (``rubexp.sim.model_transitions``' ``to_dict()``, with
        ``error_hz``); adds the model's columns.

    Returns
    -------
    DataFrame
        Columns ``key``, ``quantity``, ``predicted_hz``, ``measured_hz``, ``difference_hz``
        (measured - predicted), ``bracket_low_hz``, ``bracket_high_hz``, ``within_bracket``
        (the prediction lies between the tested speeds that bracket the observation; None
        where there is no bracket); with ``model``: ``model_hz``, ``model_error_hz``,
        ``model_within_bracket`` (the measurement agrees with the model: the model's value,
        give or take its error, reaches into the bracket; None where there is no bracket)
        and ``paper_minus_model_hz`` (how far the paper's criterion is from the model).
    """
    m = measured.to_dict() if isinstance(measured, MeasuredTransitions) else dict(measured)
    br = m.get("brackets", {}) or {}
    rows = []
    for key, label in TRANSITION_KEYS.items():
        p, v = _value(predicted, key, near=m), _value(m, key)
        lo, hi = (list(br.get(key) or [None, None]) + [None, None])[:2]
        lo_f, hi_f = as_float(lo), as_float(hi)
        a = lo_f if math.isfinite(lo_f) else -math.inf
        b = hi_f if math.isfinite(hi_f) else math.inf
        bracketed = math.isfinite(v) and key in br
        within: bool | None = None
        if math.isfinite(p) and bracketed:
            within = bool(a <= p <= b)
        row: dict[str, Any] = {
            "key": key, "quantity": label, "predicted_hz": p, "measured_hz": v,
            "difference_hz": v - p, "bracket_low_hz": lo_f, "bracket_high_hz": hi_f,
            "within_bracket": within}
        if model is not None:
            mv, me = _value(model, key, near=m), _model_error(model, key)
            agree: bool | None = None
            if math.isfinite(mv) and bracketed:
                e = me if math.isfinite(me) else 0.0
                agree = bool(a - e <= mv <= b + e)
            row.update(model_hz=mv, model_error_hz=me, model_within_bracket=agree,
                       paper_minus_model_hz=p - mv)
        rows.append(row)
    return pd.DataFrame(rows)

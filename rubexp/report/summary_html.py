"""The summary page of a report (``summary.html``): HTML that shows the figures beside it.

Drawn by :func:`rubexp.report.summary.make_report` from a :class:`~rubexp.results.RunResults`
and the figures it drew: provenance, failures and warnings, the regime transitions measured
against predicted (each row saying whether they agree, and by how much), the run's friction
coefficient against the rig's, the accelerometers' noise, the figures, the rig and the table.

The page shows the PNGs of its folder by name (each a link to the full-size file, with its
content hash as a query so that a browser never shows a figure it cached from other results):
the page and its figures are one folder, and the page stays small (tens of kB, where the eight
figures embedded as base64 made it 2.7 MB, slow to open and to diff).
"""

from __future__ import annotations

import html
import math
from collections.abc import Collection, Mapping, Sequence
from typing import Any

import pandas as pd

from rubexp._validate import as_float
from rubexp.results import RunResults
from rubexp.rig import Rig

__all__ = ["render_summary_html", "TABLE_COLUMNS", "MAX_TABLE_ROWS", "table_rows",
           "transition_agreement", "friction_text", "WITHIN_BRACKET_NOTE", "model_agreement",
           "model_verdict", "MODEL_NOTE"]

#: Columns of the results table shown in the summary (those present).
TABLE_COLUMNS: tuple[str, ...] = (
    "record", "window", "sweep_direction", "speed_hz", "whirl_hz", "regime", "confidence",
    "rotor_runout_mm", "stator_runout_mm", "relative_runout_mm", "normal_force_n",
    "friction_ratio",
)
#: What the transition table's ``within_bracket`` column means, shown under it.
WITHIN_BRACKET_NOTE = (
    "A sweep tests the rig at discrete speeds, so a measured transition is only known to lie "
    "between two tested speeds, the <i>bracket</i> (the last speed before the change and the "
    "first after it). <b>prediction within the bracket</b> says whether the theory's speed "
    "lies inside it: <i>yes</i> means theory and measurement agree to the resolution of the "
    "sweep; <i>no</i> means they disagree by more than one speed step, and the "
    "<b>agreement</b> column says on which side and by how much (for a transition that needs "
    "a trigger, such as a tap into backward whirl, the measurement shows where the trigger "
    "was, not where the regime first became possible). A blank means the quantity has no "
    "bracket (it is not a change between tested speeds) or was not observed.")


#: The most windows the summary's results table lists (results.csv holds them all).
MAX_TABLE_ROWS = 1000


def table_rows(low: Sequence[bool], limit: int = MAX_TABLE_ROWS) -> list[int]:
    """The positions of the windows the summary lists, in order: all when at most ``limit``,
    else every low-confidence one and then the first others, ``limit`` in all.

    >>> table_rows([False, True, False, False], 2)
    [0, 1]
    >>> table_rows([False, False, True, True], 3)
    [0, 2, 3]
    """
    n = len(low)
    if n <= limit:
        return list(range(n))
    lows = [i for i in range(n) if low[i]][:limit]
    others = [i for i in range(n) if not low[i]][:limit - len(lows)]
    return sorted(lows + others)


def _fmt(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "&ndash;"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.3f}"
    return html.escape(str(v))


def _html_table(df: pd.DataFrame, low: Sequence[bool] | None = None) -> str:
    """``df`` as an HTML table; rows where ``low`` is true get class ``low`` (low
    confidence, shaded and marked in the summary)."""
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    flags = list(low) if low is not None else [False] * len(df)
    body = "".join(("<tr class=\"low\" title=\"low confidence\">" if lo else "<tr>")
                   + "".join(f"<td>{_fmt(v)}</td>" for v in row) + "</tr>"
                   for row, lo in zip(df.itertuples(index=False), flags, strict=True))
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def transition_agreement(row: Mapping[str, Any]) -> str:
    """One line on how a measured transition compares with the prediction."""
    p, m = as_float(row.get("predicted_hz")), as_float(row.get("measured_hz"))
    lo, hi = as_float(row.get("bracket_low_hz")), as_float(row.get("bracket_high_hz"))
    if not math.isfinite(m):
        return "not observed"
    if not math.isfinite(p):
        return "no prediction"
    within = row.get("within_bracket")
    if within is None or (isinstance(within, float) and math.isnan(within)):
        return f"measured {m - p:+.2f} Hz from the prediction"
    if within:
        return "agrees to the speed step"
    span = f"{lo:.2f}-{hi:.2f} Hz" if math.isfinite(lo) and math.isfinite(hi) else "bracket"
    side = "below" if (math.isfinite(lo) and p < lo) else "above"
    return f"predicted {p:.2f} Hz lies {side} the bracket {span}: measured {m - p:+.2f} Hz off"


def model_agreement(row: Mapping[str, Any]) -> str:
    """One line on how a measured transition compares with the model's own."""
    mv, me = as_float(row.get("model_hz")), as_float(row.get("model_error_hz"))
    m = as_float(row.get("measured_hz"))
    lo = as_float(row.get("bracket_low_hz"))
    if not math.isfinite(m):
        return "not observed"
    if not math.isfinite(mv):
        return "the model has none"
    agree = row.get("model_within_bracket")
    if agree is None or (isinstance(agree, float) and math.isnan(agree)):
        return f"measured {m - mv:+.2f} Hz from the model"
    if agree:
        return "agrees with the model"
    hi = as_float(row.get("bracket_high_hz"))
    below = math.isfinite(lo) and mv + me < lo
    side = "below" if below else "above"
    gap = (lo - (mv + me)) if below else ((mv - me) - hi)
    width = hi - lo if math.isfinite(lo) and math.isfinite(hi) else math.nan
    if math.isfinite(width) and gap <= width:
        return (f"the model's {mv:.2f} +- {me:.2f} Hz lies {gap:.2f} Hz {side} the bracket, "
                "within one speed step: a sweep faster than quasi-static can leave a branch "
                "a step early")
    return (f"the model's {mv:.2f} +- {me:.2f} Hz lies {side} the bracket: the rig differs "
            "from its model here")


def model_verdict(table: pd.DataFrame) -> str | None:
    """The sentence on how many bracketed transitions agree with the model (None without the
    model's columns or a bracketed transition)."""
    if "model_within_bracket" not in table.columns:
        return None
    judged = [v for v in table["model_within_bracket"] if isinstance(v, bool)]
    if not judged:
        return "No bracketed transition to compare with the model."
    n_ok = sum(judged)
    rows = table[table["model_within_bracket"].map(lambda v: v is False)]
    text = (f"The model's own transitions: {n_ok} of {len(judged)} bracketed transitions "
            "agree with the measurement (the model's value, give or take its numerical "
            "error, lies within the measured bracket)")
    if n_ok == len(judged):
        return text + "."
    return text + "; they disagree for " + ", ".join(str(k) for k in rows["key"]) + "."


#: What the model's columns mean, shown under the table.
MODEL_NOTE = (
    "<b>model</b>: the full model's own transitions (rotor, flexible stator, contact, "
    "Coulomb friction, unbalance), found by following the simulator's steady states along "
    "the speed and bisecting each edge (<code>rubexp theory RIG --model</code>), with their "
    "numerical error. The paper's criteria approximate that model; <b>paper - model</b> is "
    "how far the approximation is off. A measurement that disagrees with the model, not with "
    "the paper, is what points at the rig.")


def _transitions_html(table: pd.DataFrame) -> str:
    df = table.drop(columns=["key"]).copy()
    df["agreement"] = [transition_agreement(r) for r in table.to_dict("records")]
    note = f"<p>{WITHIN_BRACKET_NOTE}</p>"
    verdict = model_verdict(table)
    if "model_hz" in df.columns:
        df["agreement with the model"] = [model_agreement(r)
                                          for r in table.to_dict("records")]
        df = df.rename(columns={"model_within_bracket": "model within the bracket",
                                "paper_minus_model_hz": "paper - model (Hz)",
                                "model_error_hz": "model error (Hz)"})
        note += f"<p>{MODEL_NOTE}</p>"
    df = df.rename(columns={"within_bracket": "prediction within the bracket"})
    head = f"<p id='model-agreement'><b>{html.escape(verdict)}</b></p>" if verdict else ""
    return head + _html_table(df) + note


def friction_text(friction: Mapping[str, Any] | None, rig_value: float | None) -> str:
    """The run's friction coefficient and how it compares with ``rig.toml``'s (plain text)."""
    if not isinstance(friction, Mapping):
        return "Not measured (the results were made without the forces output)."
    est = friction.get("estimate")
    if est is None:
        text = ("No sliding window (backward slipping or forward whirl in full contact): the "
                "friction coefficient cannot be measured from this run.")
        return text + (f" rig.toml gives {rig_value:g}." if rig_value is not None else "")
    n = int(friction.get("n_windows") or 0)
    lo, hi = friction.get("low"), friction.get("high")
    text = (f"Measured kinetic friction coefficient {est:.3f}, 95 % interval "
            f"[{lo:.3f}, {hi:.3f}], from {n} sliding window{'s' if n != 1 else ''}"
            if lo is not None and hi is not None else
            f"Measured kinetic friction coefficient {est:.3f} from {n} sliding window "
            "(no interval)")
    sys_std = friction.get("systematic_std")
    if isinstance(sys_std, (int, float)) and sys_std > 0:
        text += f" (of which {sys_std:.3f} standard uncertainty from the probes' runout)"
    elif "systematic_std" in friction and sys_std is None:
        text += (" (without a baseline fit the probes' runout is unknown and left out of the "
                 "interval)")
    text += "."
    if rig_value is None:
        return text + " rig.toml gives none: the whirl figure uses this value."
    rel = (est - rig_value) / rig_value if rig_value else math.nan
    if lo is not None and hi is not None:
        verdict = ("within the interval" if lo <= rig_value <= hi
                   else "outside the interval")
    else:
        verdict = "not tested (no interval)"
    return text + (f" rig.toml gives {rig_value:g}: the measurement is {rel:+.1%} from it, "
                   f"{verdict}.")


def _slipping_whirl_text(rig: Rig, results: RunResults) -> str | None:
    """The measured slipping whirl against w_rs+ and the friction-limited whirl."""
    from rubexp import theory

    measured = (results.transitions or {}).get("w_rs_plus_hz")
    if not isinstance(measured, (int, float)) or not math.isfinite(measured):
        return None
    plus = theory.crossing_frequencies(rig)[0]
    text = (f"Slipping whirl measured at -{measured:.2f} Hz; the paper's w_rs+ is "
            f"-{plus:.2f} Hz")
    friction = results.run_level.get("friction_coefficient")
    est = friction.get("estimate") if isinstance(friction, Mapping) else None
    for mu, what in ((rig.friction_coefficient, "rig.toml's"), (est, "the measured")):
        if mu is None:
            continue
        w = theory.slipping_whirl_friction_hz(rig, mu)
        if w is not None:
            text += (f"; the friction-limited whirl (T/N = mu) at {what} {mu:.3g} is "
                     f"{w:.2f} Hz")
    return text + "."


def _slipping_runout_text(rig: Rig, results: RunResults,
                          eccentricity_m: float | None) -> str | None:
    """The measured slipping runouts against the friction-limited branch (rig.toml's
    coefficient, else the run's measured one, as the runout figure draws it)."""
    from rubexp.report.fig_slipping import friction_for_theory, slipping_runout_text

    friction = results.run_level.get("friction_coefficient")
    est = friction.get("estimate") if isinstance(friction, Mapping) else None
    mu, source = friction_for_theory(rig, est if isinstance(est, (int, float)) else None)
    return slipping_runout_text(results.table, rig, mu, source, eccentricity_m)


def _noise_text(noise: Any) -> str | None:
    if not isinstance(noise, Mapping) or noise.get("acc_noise_rms_g") is None:
        return None
    return (f"Accelerometer noise {noise['acc_noise_rms_g'] * 1e3:.2f} mg rms per axis "
            f"(density {noise.get('acc_noise_density_m2_s4_hz', math.nan):.3g} "
            "(m/s<sup>2</sup>)<sup>2</sup>/Hz, the lower decile of the windows). Integrated "
            "twice it gives the stator runout floor drawn in the runout and orbit figures "
            "(the runout that this noise alone stays below in 95 % of windows): stator "
            "motion below it is not resolved.")


def _rig_rows(rig: Rig) -> pd.DataFrame:
    rows = [("rotor mass", rig.rotor_mass_kg, "kg"),
            ("rotor natural frequency", rig.rotor_natural_frequency_hz, "Hz"),
            ("rotor loss factor", rig.rotor_loss_factor, ""),
            ("contact radius a", rig.contact_radius_m * 1e3, "mm"),
            ("stator mass", rig.stator_mass_kg, "kg"),
            ("stator natural frequency", rig.stator_natural_frequency_hz, "Hz"),
            ("stator loss factor", rig.stator_loss_factor, ""),
            ("clearance C", rig.clearance_m * 1e3, "mm"),
            ("eccentricity (rig.toml)",
             None if rig.eccentricity_m is None else rig.eccentricity_m * 1e3, "mm"),
            ("friction coefficient", rig.friction_coefficient, ""),
            ("gear teeth", rig.gear_teeth, ""), ("low-pass", rig.lowpass_hz, "Hz"),
            ("spin", rig.spin, "")]
    return pd.DataFrame(rows, columns=["parameter", "value", "unit"])


_CSS = ("body{font-family:sans-serif;max-width:1100px;margin:1em auto;font-size:13px}"
        "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #999;"
        "padding:2px 6px;text-align:right}th{background:#eee}img{max-width:100%}"
        "figure{margin:1em 0}.warn{background:#fff3cd;border:1px solid #d39e00;"
        "padding:.4em .8em}.fail{background:#f8d7da;border:1px solid #b02a37;"
        "padding:.4em .8em}tr.low td{background:#fde2e2;color:#6b0000}")


def _pairs(items: Sequence[Sequence[Any]]) -> str:
    return "<ul>" + "".join(
        f"<li><code>{html.escape(str(a))}</code>: {html.escape(str(b))}</li>"
        for a, b in items) + "</ul>"


def verdict_table(results: RunResults) -> pd.DataFrame | None:
    """Per check of the windows' decision logs (:attr:`RunResults.decision_log`): the windows
    it judged, flagged, and whose confidence it is (the entry whose bound the confidence
    equals, first in the log: what decided how sure the window is). None without logs."""
    log = results.decision_log
    if log.empty:
        return None
    log = log.assign(test=log["test"].where(log["test"] != "", log["check"]))
    final = log.groupby(["record", "window"])["bound"].transform("min")
    binding = log[log["bound"] == final].groupby(["record", "window"]).head(1)
    rows = []
    for name, g in log.groupby("test", sort=False):
        rows.append({"check": name, "windows": int(g.groupby(["record", "window"]).ngroups),
                     "flagged": int((g["outcome"] == "flag").sum()),
                     "sets the confidence": int((binding["test"] == name).sum())})
    return pd.DataFrame(rows)


def render_summary_html(rig: Rig, results: RunResults, transitions: pd.DataFrame | None,
                        figures: Mapping[str, str], eccentricity_m: float | None,
                        eccentricity_source: str, notes: Sequence[str] = (), *,
                        pdfs: Collection[str] = ()) -> str:
    """The summary page; ``figures`` maps each figure shown to its PNG's content hash (the
    PNG ``<name>.png`` beside the page, see the module notes); each figure of ``pdfs`` links
    to its PDF beside the page too."""
    prov = results.provenance
    name = html.escape(rig.name)
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>rubexp report - "
             f"{name}</title><style>{_CSS}</style></head><body>",
             f"<h1>Rotor/stator rub: theory against experiment - {name}</h1>"]
    ecc = ("unknown" if eccentricity_m is None
           else f"{eccentricity_m * 1e3:.4g} mm ({html.escape(eccentricity_source)})")
    parts.append(f"<p>rubexp {_fmt(prov.get('rubexp_version'))}, settings hash "
                 f"<code>{_fmt(prov.get('settings_hash'))}</code>, fingerprint "
                 f"<code>{_fmt(prov.get('fingerprint'))}</code>, processed "
                 f"{_fmt(prov.get('created_utc'))}. Eccentricity used for theory: "
                 f"{ecc}.</p>")
    scales = results.run_level.get("sensor_scale") or []
    if scales:  # every length or acceleration of the page is off by these factors
        parts.append("<div class='fail' id='sensor-scale'><b>Sensor scale wrong</b>: "
                     + "; ".join(f"{html.escape(', '.join(map(str, e.get('channels', []))))} "
                                 f"read {as_float(e.get('factor')):.3g} x the motion the rig "
                                 "allows" for e in scales)
                     + ". The regimes and runouts below are not to be trusted: the first "
                     "warning names the key to add to rig.toml.</div>")
    if results.failures:
        parts.append(f"<div class='fail'><b>{len(results.failures)} input(s) failed</b> "
                     "and are not in the results:" + _pairs(results.failures) + "</div>")
    if results.warnings:
        parts.append(f"<div class='warn'><b>{len(results.warnings)} warning(s)</b>:"
                     + _pairs(results.warnings) + "</div>")
    parts.append("<h2>Regime transitions: measured against predicted</h2>")
    if transitions is None:
        parts.append("<p>No classified windows: no measured transitions.</p>")
    else:
        parts.append(_transitions_html(transitions))
        parts.append("<p>Measured: first/last speed at which the regime was seen. Predicted: "
                     "<code>rubexp.theory.transitions</code> (the paper's receptance "
                     "criterion). Model: <code>rubexp.sim.model_transitions</code>.</p>")
    parts.append("<h2>Friction coefficient</h2>")
    friction = friction_text(results.run_level.get("friction_coefficient"),
                             rig.friction_coefficient)
    parts.append(f"<p id='friction'>{html.escape(friction)}</p>"
                 "<p>From the contact force the stator's own equation of motion gives "
                 "(mass, natural frequency and loss factor of rig.toml applied to its measured "
                 "acceleration and integrated displacement), split into normal and tangential "
                 "parts along the relative position; in sliding contact the tangential over "
                 "the normal force is the kinetic coefficient (stick phases are left out by "
                 "the slip speed).</p>")
    slip = _slipping_whirl_text(rig, results)
    if slip:
        parts.append(f"<p id='slipping-whirl'>{html.escape(slip)}</p>")
    runout = _slipping_runout_text(rig, results, eccentricity_m)
    if runout:
        parts.append(f"<p id='slipping-runout'>{html.escape(runout)}</p>")
    noise = _noise_text(results.run_level.get("stator_noise"))
    if noise:
        parts.append(f"<p>{noise}</p>")
    for fig_name, digest in figures.items():
        src = html.escape(f"{fig_name}.png?v={digest[:16]}", quote=True)
        link = f" (<a href='{fig_name}.pdf'>PDF</a>)" if fig_name in pdfs else ""
        parts.append(f"<figure><a href='{src}'><img alt='{fig_name}' src='{src}' "
                     f"loading='lazy'></a><figcaption><a href='{src}'>{fig_name}.png</a>"
                     f"{link}</figcaption></figure>")
    if notes:
        parts.append("<ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in notes) + "</ul>")
    verdicts = verdict_table(results)
    if verdicts is not None:
        parts.append("<h2>How the regimes were decided</h2>" + _html_table(verdicts)
                     + "<p>Each window's decision log (<code>run.json</code> "
                     "<code>decision_log</code>): the kinematic tests, then the checks; a "
                     "window's confidence is the smallest bound of its entries.</p>")
    parts.append("<h2>Rig</h2>" + _html_table(_rig_rows(rig)))
    parts.append("<h2>Results</h2>")
    table = results.table
    if table.empty:
        parts.append("<p>No results.</p>")
    else:
        cols = [c for c in TABLE_COLUMNS if c in table.columns]
        low = (table["flag_low_confidence"].fillna(False).astype(bool)
               if "flag_low_confidence" in table.columns
               else pd.Series(False, index=table.index))
        if low.any():
            parts.append(f"<p>{int(low.sum())} window(s) of low confidence (&lt; 0.7), shaded: "
                         "their reasons are in results.csv.</p>")
        shown = table_rows(low.to_numpy())
        if len(shown) < len(table):
            parts.append(f"<p>{len(shown)} of {len(table)} windows shown (every one of low "
                         "confidence, then the first of the others, in the table's order): "
                         "all are in results.csv.</p>")
        parts.append(_html_table(table[cols].iloc[shown], low.iloc[shown].tolist()))
    parts.append("</body></html>")
    return "\n".join(parts)

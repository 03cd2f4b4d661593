"""``rubexp theory RIG``: the predicted transition table (or JSON), and the theory figures."""

from __future__ import annotations

import json
import math
from typing import Any

import click

from rubexp.cli._common import call_api, rig_argument

__all__ = ["command", "PAPER_VALUES"]

#: Values quoted by Choi (1994) for the bundled cases (Hz; None = "none" in the paper).
PAPER_VALUES: dict[str, dict[str, Any]] = {
    "choi1994-case1": {
        "w_rs_plus_hz": 19.5, "w_rs_minus_hz": 34.1, "backward_rolling_from_hz": 3.86,
        "backward_slipping_from_hz": 6.4, "rolling_down_to_hz": 11.2, "omega_slip_hz": 10.6,
        "free_contact_band_hz": "9.7-16.3 (partial rub, measured)",
    },
    "choi1994-case2": {
        "w_rs_plus_hz": 14.3, "w_rs_minus_hz": None, "backward_rolling_from_hz": 4.3,
        "backward_slipping_from_hz": None, "forward_whirl_bands_hz": "11.9-14.3",
    },
}

_ROWS: tuple[tuple[str, str], ...] = (
    ("w_rs_plus_hz", "coupled natural frequency w_rs+ (whirl, Hz)"),
    ("w_rs_minus_hz", "second receptance crossing w_rs- (whirl, Hz)"),
    ("positive_normal_force_whirl_bands_hz", "N > 0 whirl bands |w| (Hz)"),
    ("rolling_whirl_bands_hz", "backward rolling holds, |w| (Hz)"),
    ("backward_rolling_from_hz", "run-up: backward rolling from (rotor Hz)"),
    ("backward_rolling_to_hz", "run-up: backward rolling to (rotor Hz)"),
    ("backward_slipping_from_hz", "run-up: backward slipping from (rotor Hz)"),
    ("backward_slipping_whirl_hz", "slipping whirl (Hz)"),
    ("slipping_whirl_friction_hz", "friction-limited slipping whirl, T/N = mu (Hz)"),
    ("slipping_runout_friction_mm", "slipping runouts there, Eq. 7 (0-peak mm)"),
    ("slipping_runout_w_rs_plus_mm", "slipping runouts at -w_rs+, Eq. 7 (0-peak mm)"),
    ("omega_slip_hz", "Omega_slip: eccentricity breaks slip (rotor Hz)"),
    ("backward_slipping_to_hz", "run-up: backward slipping to (rotor Hz)"),
    ("rolling_down_to_hz", "coast-down: rolling holds down to (rotor Hz)"),
    ("forward_whirl_bands_hz", "forward synchronous full rub (rotor Hz)"),
    ("free_contact_band_hz", "free rotor reaches clearance (rotor Hz)"),
    ("friction_backward_slipping_from_hz", "friction limit: slipping from (rotor Hz)"),
    ("friction_rolling_down_to_hz", "friction limit: coast-down rolling to (rotor Hz)"),
)


#: Rows the model's transitions fill (:mod:`rubexp.sim.model_transitions`).
_MODEL_ROWS = frozenset({
    "rolling_whirl_bands_hz", "backward_rolling_from_hz", "backward_rolling_to_hz",
    "backward_slipping_from_hz", "backward_slipping_whirl_hz", "omega_slip_hz",
    "backward_slipping_to_hz", "rolling_down_to_hz", "forward_whirl_bands_hz",
    "free_contact_band_hz"})


def _fmt(v: Any) -> str:
    if v is None:
        return "none"
    if isinstance(v, str):
        return v
    if isinstance(v, dict):
        return ", ".join(f"{k} {_fmt(x)}" for k, x in v.items())
    if isinstance(v, float):
        return "inf" if math.isinf(v) else f"{v:.2f}"
    if isinstance(v, (list, tuple)):
        if len(v) == 2 and all(x is None or isinstance(x, float) for x in v):
            return f"{_fmt(v[0])}-{'inf' if v[1] is None else _fmt(v[1])}"
        return ", ".join(_fmt(x) for x in v) if v else "none"
    return str(v)


def _fmt_model(model: dict[str, Any], key: str) -> str:
    """A model value with its numerical error (``9.10 +- 0.15``; bands per edge)."""
    v, e = model.get(key), (model.get("error_hz") or {}).get(key)
    if v is None or (isinstance(v, list) and not v):
        return "none"
    if isinstance(v, float) and isinstance(e, float):
        return f"{v:.2f} +- {e:.2f}"
    if isinstance(v, list) and len(v) == 1 and isinstance(v[0], list):
        v = v[0]
    if (isinstance(v, list) and len(v) == 2 and isinstance(e, list) and len(e) == 2
            and not isinstance(v[0], list)):
        parts = [("beyond top" if x is None else f"{x:.2f}"
                  + ("" if ex is None else f" +- {ex:.2f}")) for x, ex in zip(v, e, strict=True)]
        return " to ".join(parts)
    return _fmt(v)


def format_table(d: dict[str, Any], paper: dict[str, Any],
                 model: dict[str, Any] | None = None) -> str:
    """The transition table as aligned text: quantity, value (the paper's criteria), the
    model's own value with its error (when given), the paper's quoted value."""
    head: tuple[str, ...] = (("quantity", "paper's criteria", "model (simulated)", "paper")
                             if model else ("quantity", "rubexp", "paper"))
    rows: list[tuple[str, ...]] = [head]
    for key, label in _ROWS:
        row = [label, _fmt(d.get(key))]
        if model is not None:
            row.append(_fmt_model(model, key) if key in _MODEL_ROWS else "")
        row.append(_fmt(paper[key]) if key in paper else "")
        rows.append(tuple(row))
    n = len(head)
    widths = [max(len(r[i]) for r in rows) for i in range(n)]
    lines = ["  ".join(c.ljust(wd) for c, wd in zip(r, widths, strict=True)).rstrip()
             for r in rows]
    lines.insert(1, "  ".join("-" * wd for wd in widths))
    for note in d.get("criteria_disagree", []):
        lines.append(f"criteria disagree: {note}")
    if model is not None:
        step, top = model["settings"]["step_hz"], model["top_hz"]
        settle = model["settle_s"]
        lines.append(f"model: the simulator's steady branches followed in {step:g} Hz steps "
                     f"up to {top:.2f} Hz, each edge bisected with {settle:.2f} s of settling "
                     "and twice that; +- is the numerical error")
    return "\n".join(lines)


@click.command("theory")
@click.argument("rig")
@click.option("--json", "as_json", is_flag=True, help="Print the predictions as one JSON object.")
@click.option("--criterion", type=click.Choice(["receptance", "friction"]),
              default="receptance", show_default=True,
              help="Slip criterion: the paper's receptance comparison or Black's |T/N| <= mu.")
@click.option("--friction", "friction_coefficient", type=float, default=None,
              help="Coulomb friction coefficient (default: the rig's).")
@click.option("--model", "with_model", is_flag=True,
              help="Also compute the model's own transitions (the simulator's steady branches "
                   "followed along the speed; cached per rig) and print them beside the "
                   "paper's criteria; --json adds them as \"model\".")
@click.option("--save-figures", "figures_dir", type=click.Path(file_okay=False), default=None,
              help="Write the theory figures (PNG and PDF) into this directory.")
def command(rig: str, as_json: bool, criterion: str, friction_coefficient: float | None,
            with_model: bool, figures_dir: str | None) -> None:
    """Predicted whirl frequencies and transition speeds of RIG (a rig.toml, a run directory or
    a bundled case: choi1994-case1, choi1994-case2)."""
    from rubexp._validate import RubexpError, check_number
    from rubexp.rig import RIG_LIMITS
    from rubexp.theory import transitions

    r = rig_argument(rig)  # a bad rig file is a failed input (exit 1)
    if friction_coefficient is not None:
        lim = RIG_LIMITS["friction_coefficient"]
        try:
            check_number(friction_coefficient, "--friction", minimum=lim.low, maximum=lim.high)
        except RubexpError as exc:
            raise click.UsageError(str(exc)) from None
        r = r.replace(friction_coefficient=friction_coefficient)
    t = call_api(transitions, r, criterion)
    d = t.to_dict()
    model = None
    if with_model:
        from rubexp.report.model_cache import cached_model_transitions

        if r.friction_coefficient is None:
            raise click.UsageError("--model needs a friction coefficient: --friction or the "
                                   "rig's [contact] friction_coefficient")
        model = call_api(cached_model_transitions, r, jobs=2)
        d["model"] = model
    if as_json:
        click.echo(json.dumps(d, indent=2, allow_nan=False))
    else:
        mu = "none" if r.friction_coefficient is None else f"{r.friction_coefficient:g}"
        click.echo(f"rig: {r.name}   criterion: {criterion}   friction coefficient: {mu}")
        click.echo(format_table(d, PAPER_VALUES.get(r.name, {}), model))
    if figures_dir is not None:
        from rubexp.report.theory_figures import save_theory_figures

        paths = save_theory_figures(r, figures_dir)
        click.echo(f"wrote {len(paths)} figure files to {figures_dir}", err=as_json)

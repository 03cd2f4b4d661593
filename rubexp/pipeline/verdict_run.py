"""The run's part of the verdict (:mod:`rubexp.pipeline.verdict`), in the order of its checks.

:func:`decide_run` is the one step of the run's assembly that decides regimes and
confidences: every window's log starts from what its record showed, then

1. the contact judged again with the run's accelerometer floor, and the kinematic decision
   taken again (:func:`rubexp.pipeline.regime_pass.reassess_regimes`);
2. the run's rolling against its own rolling windows and against rig.toml's contact radius
   (``slip_vs_run``, ``contact_radius``: :func:`~rubexp.pipeline.regime_pass.calibrate_rolling`);
3. the sense checks (``spin``, ``stator_sense``: :mod:`rubexp.analysis.spin`), which fail the
   run when they find it mirrored;
4. the window checks (``free_whirl``, ``driven_stator``, ``rolling_off_clearance``,
   ``free_orbit``: :mod:`rubexp.pipeline.window_checks`);
5. the sensors' scales (``sensor_scale``: :mod:`rubexp.analysis.sensor_scale`), which put
   every window of a run whose sensor pair reads a multiple of its motion at confidence 0.

The ledger of the run's logs (:class:`RunVerdict`) goes from step to step, each returning
what it tells the user (warnings, failures); the rows are updated in place (their regime,
confidence, reasons and flags rendered from the logs).
"""

from __future__ import annotations

from collections.abc import Mapping, MutableMapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rubexp.analysis.kinematics import K_SIGMA
from rubexp.pipeline.settings import ProcessSettings
from rubexp.pipeline.verdict import Ledger
from rubexp.rig import Rig

if TYPE_CHECKING:
    from rubexp.analysis.eccentricity import JeffcottFit

__all__ = ["RunVerdict", "decide_run", "sense_checks", "window_verdicts",
           "sensor_scale_check"]


@dataclass
class RunVerdict:
    """The run's ledger of decision logs."""

    ledger: Ledger = field(default_factory=Ledger)


def decide_run(rows: Sequence[MutableMapping[str, Any]],
               contacts: Mapping[str, Mapping[str, np.ndarray]], rig: Rig,
               settings: ProcessSettings, outputs: Sequence[str], run_dir: str,
               run_level: dict[str, Any]) -> tuple[RunVerdict, list[tuple[str, str]]]:
    """Steps 1-2 of the module (:func:`sense_checks` and :func:`window_verdicts` follow once
    the run's eccentricity and noise are in ``run_level``), and their warnings; ``run_level``
    gets what the checks measured."""
    from rubexp.pipeline.regime_pass import calibrate_rolling, reassess_regimes

    out = RunVerdict()
    for row in rows:  # every window's log from what its record showed, with the run's floors
        out.ledger.log(row)
        out.ledger.render(row)
    warnings: list[tuple[str, str]] = []
    if "regime" in outputs:
        floor = reassess_regimes(rows, contacts, rig, settings, out.ledger)
        run_level["accelerometer_noise_floor_m_s2"] = floor
        ref, warnings = calibrate_rolling(rows, settings, run_dir, out.ledger)
        run_level["rolling_reference"] = None if ref is None else ref.to_dict()
    return out, warnings


def sense_checks(verdict: RunVerdict, rows: Sequence[MutableMapping[str, Any]], rig: Rig,
                 run_dir: str, run_level: dict[str, Any]) -> list[tuple[str, str]]:
    """The run's sense checks (:mod:`rubexp.analysis.spin`) into ``run_level``: every row's
    ``spin`` and ``stator_sense`` entries (where the outputs asked for give the columns a
    check reads); where the rotor's 1X whirls backward (a failure of ``rig.toml``) or the
    stator whirls against the rotor (a failure of the records' accelerometers), confidence 0
    and a failure of the run (returned)."""
    from rubexp.analysis.spin import spin_check, stator_sense_check

    sane = [r for r in rows if not r.get("flag_implausible_runout")]
    failures: list[tuple[str, str]] = []
    run = Path(run_dir)
    for key, name, check, where in (
            ("spin_check", "spin", spin_check(sane), run / "rig.toml"),
            ("stator_sense_check", "stator_sense", stator_sense_check(sane), run / "records")):
        if check is None:  # not asked for (no flag: nothing was checked)
            continue
        for r in rows:
            verdict.ledger.flag(r, name, check.reversed, "", check.z, K_SIGMA)
        run_level[key] = check.to_dict()
        if check.reversed:
            failures.append((str(where), check.message(rig.spin)))
    return failures


def window_verdicts(verdict: RunVerdict, rows: Sequence[MutableMapping[str, Any]], rig: Rig,
                    settings: ProcessSettings, run_dir: str, run_level: dict[str, Any],
                    fit: JeffcottFit | None) -> list[tuple[str, str]]:
    """The window checks (:mod:`rubexp.pipeline.window_checks`), last of the verdict, and
    their warnings."""
    from rubexp.pipeline.window_checks import apply_window_checks, window_checks

    return [(run_dir, w) for w in apply_window_checks(
        rows, window_checks(rig, settings, run_level, fit), run_level, verdict.ledger)]


def sensor_scale_check(verdict: RunVerdict, rows: Sequence[MutableMapping[str, Any]],
                       findings: Sequence[Mapping[str, Any]]) -> None:
    """Every window with a regime: ``sensor_scale`` found (``findings``, the entries of
    ``run.json["sensor_scale"]``: a pair read ``factor`` times its motion) or passed."""
    from rubexp.analysis.sensor_scale import SCALE_LIMIT

    worst = max(findings, key=lambda f: abs(np.log(float(f["factor"]))), default=None)
    why = "" if worst is None else (
        f"the {worst['pair']} read {float(worst['factor']):.3g} x their motion")
    stat = None if worst is None else float(worst["factor"])
    for r in rows:
        if "regime" in r:
            verdict.ledger.flag(r, "sensor_scale", worst is not None, why, stat, SCALE_LIMIT)

"""``rubexp simulate RIG OUT_DIR``: write a simulated run directory (parses, then calls
:func:`rubexp.sim.sweeps.simulate_run`)."""

from __future__ import annotations

from typing import Any

import click

from rubexp.cli._common import Progress, call_api, rig_argument

_SPEEDS_HELP = "Rotor speeds in Hz as START:STOP:STEP (STOP included), e.g. 2:20:0.5."


def _parse_speeds(text: str) -> tuple[float, float, float]:
    parts = text.split(":")
    if len(parts) != 3:
        raise click.BadParameter(f"{text!r} is not START:STOP:STEP", param_hint="--speeds")
    try:
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise click.BadParameter(f"{text!r}: START, STOP and STEP must be numbers",
                                 param_hint="--speeds") from None
    return start, stop, step


@click.command("simulate")
@click.argument("rig")
@click.argument("out_dir", type=click.Path(file_okay=False))
@click.option("--speeds", default="2:20:0.5", show_default=True, help=_SPEEDS_HELP)
@click.option("--sweep", type=click.Choice(["up", "down", "both"]), default="both",
              show_default=True, help="Run-up, coast-down, or run-up then coast-down.")
@click.option("--ramp", is_flag=True,
              help="One continuous record per direction (START to STOP) instead of steps.")
@click.option("--duration", "duration_s", type=float, default=2.0, show_default=True,
              help="Seconds per record (of the ramp with --ramp).")
@click.option("--min-revs", "min_revolutions", type=float, default=9.0, show_default=True,
              help="Lengthen steady records to at least this many revolutions (0: never).")
@click.option("--settle", "settle_s", type=float, default=1.0, show_default=True,
              help="Seconds of settling before each step (not recorded).")
@click.option("--sample-rate", "sample_rate_hz", type=float, default=5000.0,
              show_default=True, help="Record sample rate in Hz (>= 3 per gear tooth).")
@click.option("--noise", type=float, default=1.0, show_default=True,
              help="Sensor noise level (0 = no random noise).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Seed of every random part of the run.")
@click.option("--no-baseline", is_flag=True, help="Do not write stator-free baseline records.")
@click.option("--format", "fmt", type=click.Choice(["h5", "csv", "mat"]), default="h5",
              show_default=True, help="Record layout.")
@click.option("--trigger-hz", type=float, default=None,
              help="Tap into backward whirl at the first run-up step at or above this speed.")
@click.option("--down-from", type=click.Choice(["continue", "backward_whirl"]),
              default=None, help="Start the coast-down from the run-up's state (default) or "
                                 "tap into backward whirl at the top speed.")
@click.option("--paper-triggers", is_flag=True,
              help="Trigger backward whirl where Choi (1994) saw it (bundled cases).")
@click.option("--eccentricity-phase", "ecc_phase", type=float, default=0.0,
              show_default=True, help="Phase of the unbalance on the shaft, rad.")
@click.option("--overwrite", is_flag=True, help="Replace a non-empty OUT_DIR.")
@click.option("-q", "--quiet", is_flag=True, help="Print only the run directory.")
def command(rig: str, out_dir: str, speeds: str, sweep: str, ramp: bool, duration_s: float,
            min_revolutions: float, settle_s: float, sample_rate_hz: float, noise: float, seed: int,
            no_baseline: bool, fmt: str, trigger_hz: float | None, down_from: str | None,
            paper_triggers: bool, ecc_phase: float, overwrite: bool, quiet: bool) -> None:
    """Simulate a rub experiment on RIG and write the run directory OUT_DIR.

    RIG is a rig.toml, a run directory holding one, or a bundled case
    (choi1994-case1, choi1994-case2). OUT_DIR gets rig.toml, records/ (the sweep, stator in
    place) and baseline/ (stator-free records around the rotor's natural frequency).
    """
    from rubexp._validate import RubexpError
    from rubexp.sim import sweeps

    start, stop, step = _parse_speeds(speeds)
    try:
        speeds_hz = sweeps.speed_range(start, stop, step) if not ramp else (start, stop)
    except RubexpError as exc:
        raise click.BadParameter(str(exc), param_hint="--speeds") from None
    the_rig = rig_argument(rig)
    trig: dict[str, Any] = sweeps.paper_triggers(the_rig) if paper_triggers else {
        "backward_trigger_hz": None, "coast_down_from": "continue"}
    if trigger_hz is not None:
        trig["backward_trigger_hz"] = trigger_hz
    if down_from is not None:
        trig["coast_down_from"] = down_from

    with Progress("simulate", enabled=None if not quiet else False) as progress:
        path = call_api(
            sweeps.simulate_run, the_rig, out_dir, speeds_hz=speeds_hz, sweep=sweep,
            ramp=ramp, duration_s=duration_s, min_revolutions=min_revolutions,
            settle_s=settle_s, sample_rate_hz=sample_rate_hz, noise=noise, seed=seed,
            baseline=not no_baseline, format=fmt, eccentricity_phase_rad=ecc_phase,
            overwrite=overwrite, progress=progress, **trig)
    click.echo(str(path))

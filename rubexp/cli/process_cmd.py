"""``rubexp process RUN_DIR``: one run directory to results (thin layer over process_run)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from rubexp.cli._common import call_api, exit_if_failed


def _parse_set(values: tuple[str, ...]) -> dict[str, Any]:
    import tomllib

    out: dict[str, Any] = {}
    for item in values:
        if "=" not in item:
            raise click.UsageError(f"--set {item!r}: expected KEY=VALUE")
        k, v = item.split("=", 1)
        try:
            out[k.strip()] = tomllib.loads(f"x = {v.strip()}")["x"]
        except tomllib.TOMLDecodeError:
            out[k.strip()] = v.strip()
    return out


@click.command("process")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=None, help="Output folder (default RUN_DIR/results).")
@click.option("--only", multiple=True,
              help="Outputs to compute: speed, whirl, runout, regime, eccentricity, spectra "
                   "(comma-separated or repeated). Nothing else is computed.")
@click.option("--force", is_flag=True, help="Redo even when inputs and settings are unchanged.")
@click.option("--no-report", is_flag=True, help="Do not write the report figures.")
@click.option("--set", "set_", multiple=True, metavar="KEY=VALUE",
              help="A processing setting, e.g. --set window_s=4.")
@click.option("--quiet", "-q", is_flag=True, help="Print nothing but errors.")
def command(run_dir: Path, out_dir: Path | None, only: tuple[str, ...], force: bool,
            no_report: bool, set_: tuple[str, ...], quiet: bool) -> None:
    """Process RUN_DIR: speed, whirl, runout and rub regime of every record.

    Exit code 0 when every record was processed, 1 when some failed, 2 on a usage error.
    """
    from rubexp.pipeline.process import process_run
    from rubexp.pipeline.settings import ProcessSettings

    if not run_dir.is_dir():
        raise click.UsageError(f"{run_dir}: not a run directory")
    settings = call_api(ProcessSettings.from_dict, _parse_set(set_), source="--set")
    # the report needs every output: with --only it is left out (use `rubexp report`)
    result = call_api(process_run, run_dir, out_dir=out_dir, settings=settings,
                      only=only or None, force=force, report=not no_report and not only)
    exit_if_failed(result)
    if not quiet:
        _print_summary(result)
    for src, msg in result.failures:
        click.echo(f"failed: {msg}" if src in msg else f"failed: {src}: {msg}", err=True)
    sys.exit(0 if result.n_failed == 0 else 1)


def _print_summary(result: Any) -> None:
    import pandas as pd

    click.echo(f"{result.run_dir}: {result.status} ({result.message}) -> {result.out_dir}")
    if result.results_csv is None:
        return
    df = pd.read_csv(result.results_csv)
    cols = [c for c in ("record", "window", "speed_hz", "whirl_hz", "regime", "confidence",
                        "rotor_runout_mm", "stator_runout_mm", "relative_runout_mm")
            if c in df.columns and df[c].notna().any()]
    if len(df):
        click.echo(df[cols].to_string(index=False, float_format=lambda v: f"{v:.3f}"))

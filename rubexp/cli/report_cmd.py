"""``rubexp report RUN_DIR``: theory-vs-experiment figures and summary (over make_report)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from rubexp.cli._common import call_api, exit_if_failed

_FIGURES = ("whirl", "runout", "cascade", "orbits", "theory")


@click.command("report")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=None, help="Results folder (default RUN_DIR/results); the report goes "
                                 "to its report/ subfolder.")
@click.option("--figure", "figures", multiple=True,
              help="Figure(s) to draw: " + ", ".join(_FIGURES) + " (repeat or comma-separate; "
                   "default all). Only the products they need are computed.")
@click.option("--records", "records", multiple=True,
              help="Record(s) for the orbit figure (default: one per regime found).")
@click.option("--dpi", type=float, default=150.0, show_default=True, help="PNG resolution.")
@click.option("--quiet", "-q", is_flag=True, help="Print nothing but errors.")
def command(run_dir: Path, out_dir: Path | None, figures: tuple[str, ...],
            records: tuple[str, ...], dpi: float, quiet: bool) -> None:
    """Write the report of RUN_DIR: whirl, runout, cascade, orbits, theory and summary.html.

    Exit code 0 when everything was processed, 1 when some records (or the run) failed,
    2 on a usage error.
    """
    from rubexp.report.summary import make_report

    if not run_dir.is_dir():
        raise click.UsageError(f"{run_dir}: not a run directory")
    if dpi <= 0:
        raise click.UsageError(f"--dpi {dpi}: must be > 0")
    result = call_api(make_report, run_dir, out_dir=out_dir, figures=figures or None,
                      records=records or None, dpi=dpi)
    exit_if_failed(result)
    if not quiet:
        click.echo(f"{result.run_dir}: report in {result.report_dir} ({result.message})")
        for name, (png, _pdf) in result.figures.items():
            click.echo(f"  {name}: {Path(png).name} + pdf")
        if result.transitions_csv:
            import pandas as pd

            t = pd.read_csv(result.transitions_csv)
            click.echo(t[["quantity", "predicted_hz", "measured_hz"]].to_string(
                index=False, float_format=lambda v: f"{v:.2f}"))
        for note in result.notes:
            click.echo(f"  note: {note}")
    if result.n_failed:
        click.echo(f"{result.n_failed} input(s) failed in the processing (see provenance.json)",
                   err=True)
    sys.exit(0 if result.n_failed == 0 else 1)

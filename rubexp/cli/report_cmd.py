"""``rubexp report RUN_DIR``: theory-vs-experiment figures and summary (over report_run)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from rubexp._messages import collapse
from rubexp.cli._common import Progress, call_api, fail, tell
from rubexp.vocabulary import FIGURES

__all__ = ["command"]


def _figure_names() -> str:
    return ", ".join(FIGURES)


@click.command("report")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=None, help="Results folder (default RUN_DIR/results); the report goes "
                                 "to its report/ subfolder.")
@click.option("--figure", "figures", multiple=True,
              help="Figure(s) to draw (repeat or comma-separate; default all): "
                   + ", ".join(FIGURES) + ". Only their outputs are ever computed.")
@click.option("--records", "records", multiple=True,
              help="Record(s) for the orbit figure (default: one per regime found).")
@click.option("--dpi", type=click.FloatRange(min=10, max=1200), default=150.0,
              show_default=True, help="PNG resolution.")
@click.option("--force", is_flag=True, help="Draw every asked figure again, even those "
              "already drawn from the same results.")
@click.option("--pdf", is_flag=True, help="Also write each figure as PDF (default: PNG and "
                                          "summary.html only).")
@click.option("--no-wait", is_flag=True,
              help="Fail at once when another rubexp is writing the same results folder "
                   "(default: wait for it, saying so).")
@click.option("--quiet", "-q", is_flag=True, help="Print nothing but errors.")
def command(run_dir: Path, out_dir: Path | None, figures: tuple[str, ...],
            records: tuple[str, ...], dpi: float, force: bool, pdf: bool, no_wait: bool,
            quiet: bool) -> None:
    """Write the report of RUN_DIR: the figures (whirl, runout, forces, cascade, orbits,
    bode, polar, theory), transitions.csv and summary.html.

    Drawn from the run's results; when they are missing or stale the run is processed
    first, with the settings recorded in its provenance (the defaults when there is none).
    Exit code 0 when everything was processed, 1 when an input failed, 2 on a usage error.
    """
    from rubexp.pipeline.report_run import report_run
    from rubexp.report.figures import resolve_figures

    if not run_dir.is_dir():
        raise click.BadParameter(f"{run_dir}: not a directory", param_hint="RUN_DIR")
    from rubexp._validate import RubexpError

    try:
        names = resolve_figures(figures or None)
    except RubexpError as exc:
        raise click.BadParameter(f"{exc.problem} (expected one of {_figure_names()})",
                                 param_hint="--figure") from None
    with Progress("report", enabled=None if not quiet else False) as bar:
        done = call_api(report_run, run_dir, out_dir=out_dir,
                        figures=names if figures else None, records=records or None,
                        dpi=dpi, progress=bar, formats=("png", "pdf") if pdf else None,
                        wait=not no_wait, on_wait=tell, force=force)
    res, rep = done.results, done.report
    if rep.status == "failed":
        fail(rep.message)
    if done.processed_note and not quiet:
        click.echo(f"note: {done.processed_note}", err=True)
    if not quiet:
        click.echo(f"{res.run_dir}: report in {rep.report_dir} ({rep.message})")
        for name, files in rep.figures.items():
            click.echo(f"  {name}: " + " + ".join(Path(f).name for f in files))
        if rep.transitions_csv:
            import pandas as pd

            t = pd.read_csv(rep.transitions_csv)
            click.echo(t[["quantity", "predicted_hz", "measured_hz"]].to_string(
                index=False, float_format=lambda v: f"{v:.2f}"))
        for note in rep.notes:
            click.echo(f"  note: {note}")
        for line in collapse(res.warnings):
            click.echo(f"warning: {line}", err=True)
    for line in collapse(res.failures):
        click.echo(f"failed: {line}", err=True)
    sys.exit(0 if res.ok else 1)

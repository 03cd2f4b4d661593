"""``rubexp process RUN_DIR``: one run directory to results (thin layer over process_run)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from rubexp._messages import collapse
from rubexp.cli._common import Progress, call_api, capped_jobs, exit_if_failed, tell
from rubexp.cli._settings_file import read_settings_file
from rubexp.vocabulary import OUTPUTS

__all__ = ["command", "parse_set", "print_summary"]


def parse_set(values: tuple[str, ...]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs to settings (values parsed as TOML, else kept as text)."""
    import tomllib

    out: dict[str, Any] = {}
    for item in values:
        if "=" not in item:
            raise click.UsageError(f"--set {item!r}: expected KEY=VALUE "
                                   "(`rubexp settings` lists the keys)")
        k, v = item.split("=", 1)
        try:
            out[k.strip()] = tomllib.loads(f"x = {v.strip()}")["x"]
        except tomllib.TOMLDecodeError:
            out[k.strip()] = v.strip()
    return out


def _list_settings(ctx: click.Context, _param: Any, value: bool) -> None:
    if not value or ctx.resilient_parsing:
        return
    from rubexp.cli.settings_cmd import settings_table

    click.echo(settings_table())
    ctx.exit(0)


@click.command("process")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=None, help="Output folder (default RUN_DIR/results).")
@click.option("--only", multiple=True,
              help="Outputs to compute: " + ", ".join(OUTPUTS)
                   + " (comma-separated or repeated). Nothing else is computed.")
@click.option("--force", is_flag=True, help="Redo even when inputs and settings are unchanged.")
@click.option("--no-report", is_flag=True, help="Do not write the report figures.")
@click.option("--pdf", is_flag=True, help="Also write the report's figures as PDF (default: "
                                          "PNG and summary.html only).")
@click.option("--set", "set_", multiple=True, metavar="KEY=VALUE",
              help="A processing setting, e.g. --set window_s=4 (repeatable; "
                   "`rubexp settings` or --list-settings lists them all).")
@click.option("--settings", "settings_file", type=click.Path(exists=True, dir_okay=False),
              default=None, help="TOML file of processing settings (keys as `rubexp "
              "settings` lists them; --set overrides it).")
@click.option("--list-settings", is_flag=True, expose_value=False, is_eager=True,
              callback=_list_settings, help="List every setting with its default and exit.")
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=None,
              help="Worker processes for the records (default: one per CPU; 1: all in this "
                   "process). The results do not depend on it.")
@click.option("--no-wait", is_flag=True,
              help="Fail at once when another rubexp is writing the same results folder "
                   "(default: wait for it, saying so).")
@click.option("--verbose", "-v", is_flag=True, help="Also print the full results table.")
@click.option("--quiet", "-q", is_flag=True, help="Print nothing but errors.")
def command(run_dir: Path, out_dir: Path | None, only: tuple[str, ...], force: bool,
            no_report: bool, pdf: bool, set_: tuple[str, ...], settings_file: str | None,
            jobs: int | None, no_wait: bool, verbose: bool, quiet: bool) -> None:
    """Process RUN_DIR: speed, whirl, runout and rub regime of every record.

    Exit code 0 when every record was processed, 1 when an input failed, 2 on a usage error.
    """
    if not run_dir.is_dir():
        raise click.BadParameter(f"{run_dir}: not a directory", param_hint="RUN_DIR")
    # the report needs every output: with --only it is left out (use `rubexp report`)
    report = not no_report and not only
    if force:  # work to do (unless the run is refused below): the workers' server starts now
        _prestart_pool(jobs, report)
    from rubexp._validate import SettingsError
    from rubexp.io.preflight import check_run
    from rubexp.pipeline.freshness import resolve_outputs, up_to_date

    # every mistake of rig.toml and the sidecars at once, before anything starts
    call_api(check_run, run_dir)
    values: dict[str, Any] = {}
    if settings_file is not None:
        from rubexp.pipeline.settings import ProcessSettings

        values = call_api(read_settings_file, settings_file)
        call_api(ProcessSettings.from_dict, values, source=settings_file)  # named as its file
    values.update(parse_set(set_))

    if jobs is not None:
        jobs = capped_jobs(jobs)
    from rubexp.pipeline.settings import ProcessSettings

    settings = call_api(ProcessSettings.from_dict, values, source="--set")
    try:
        outputs = resolve_outputs(only) if only else None
    except SettingsError as exc:
        raise click.BadParameter(f"{exc.problem}"
                                 + (f" (expected {exc.expected})" if exc.expected else ""),
                                 param_hint="--only") from None
    formats = ("png", "pdf") if pdf else ("png",)
    # nothing to do is found out without the processing stack (no scipy, pandas, matplotlib)
    fresh = None if force or verbose else up_to_date(
        run_dir, out_dir=out_dir, settings=settings, only=outputs,
        report_formats=formats if report else None)
    if fresh is not None:
        _finish(fresh, quiet=quiet)
    _prestart_pool(jobs, report)
    from rubexp.pipeline.freshness import summarize
    from rubexp.pipeline.process import process_run

    with Progress("records", enabled=None if not quiet else False) as bar:
        result = call_api(process_run, run_dir, out_dir=out_dir, settings=settings,
                          only=outputs, force=force, report=formats if report else False,
                          progress=bar, jobs=jobs, wait=not no_wait, on_wait=tell)
    exit_if_failed(result)
    _finish(summarize(result), quiet=quiet, table=result.table if verbose else None)


def _prestart_pool(jobs: int | None, report: bool) -> None:
    """Start the workers' server when the records are to be processed on a pool: it imports
    the processing stack (about a second, which the workers wait for) while this process
    opens the run (and matplotlib when the report is to be drawn). A no-op once it runs."""
    from rubexp.pipeline.executors import REPORT_PRELOAD, default_jobs, prestart_pool

    if min(jobs or default_jobs(), default_jobs()) > 1:
        prestart_pool(REPORT_PRELOAD if report else ())


def _finish(summary: Any, *, quiet: bool, table: Any = None) -> None:
    """Print the summary and ``table`` (unless ``quiet``), the warnings and failures, and
    exit."""
    if not quiet:
        print_summary(summary)
        if table is not None:
            print_table(table)
        for line in collapse(summary.warnings):
            click.echo(f"warning: {line}", err=True)
    for line in collapse(summary.failures):
        click.echo(f"failed: {line}", err=True)
    sys.exit(0 if summary.ok else 1)


def print_summary(summary: Any) -> None:
    """The end of ``rubexp process``: what was done, regimes counted, eccentricity (a
    :class:`~rubexp.pipeline.freshness.RunSummary`)."""
    click.echo(f"{summary.run_dir}: {summary.status} ({summary.message}) -> {summary.out_dir}"
               f" in {summary.elapsed_s:.1f} s")
    click.echo(f"  {summary.n_records} record(s), {summary.n_windows} window(s), "
               f"{summary.n_failed} failed, {len(summary.warnings)} warning(s)")
    if summary.regimes:
        click.echo("  regimes: " + ", ".join(f"{k} {v}"
                                             for k, v in sorted(summary.regimes.items())))
        if summary.n_low_confidence:
            click.echo(f"  {summary.n_low_confidence} window(s) of low confidence (< 0.7)")
    ecc = summary.eccentricity
    if ecc and ecc.get("eccentricity_mm") is not None:
        std = ecc.get("eccentricity_std_mm")
        click.echo(f"  eccentricity {ecc['eccentricity_mm']:.4g} mm"
                   + (f" +- {std:.2g}" if std is not None else "") + f" ({ecc.get('source')})")


def print_table(df: Any) -> None:
    """The whole results table, the main columns (``--verbose``)."""
    if len(df):
        cols = [c for c in ("record", "window", "speed_hz", "whirl_hz", "regime", "confidence",
                            "rotor_runout_mm", "stator_runout_mm", "relative_runout_mm")
                if c in df.columns and df[c].notna().any()]
        click.echo(df[cols].to_string(index=False, float_format=lambda v: f"{v:.3f}"))

"""``rubexp process RUN_DIR``: one run directory to results (thin layer over process_run)."""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path
from typing import Any

import click

from rubexp.cli._common import Progress, call_api, exit_if_failed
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
@click.option("--list-settings", is_flag=True, expose_value=False, is_eager=True,
              callback=_list_settings, help="List every setting with its default and exit.")
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=None,
              help="Worker processes for the records (default: one per CPU; 1: all in this "
                   "process). The results do not depend on it.")
@click.option("--verbose", "-v", is_flag=True, help="Also print the full results table.")
@click.option("--quiet", "-q", is_flag=True, help="Print nothing but errors.")
def command(run_dir: Path, out_dir: Path | None, only: tuple[str, ...], force: bool,
            no_report: bool, pdf: bool, set_: tuple[str, ...], jobs: int | None,
            verbose: bool, quiet: bool) -> None:
    """Process RUN_DIR: speed, whirl, runout and rub regime of every record.

    Exit code 0 when every record was processed, 1 when an input failed, 2 on a usage error.
    """
    from rubexp._validate import SettingsError
    from rubexp.pipeline.executors import REPORT_PRELOAD, default_jobs, prestart_pool

    if (jobs or default_jobs()) > 1:
        # the workers' server imports the stack while this process does (and matplotlib
        # when the report is to be drawn)
        prestart_pool(REPORT_PRELOAD if not no_report and not only else ())
    from rubexp.pipeline.process import process_run, resolve_outputs
    from rubexp.pipeline.settings import ProcessSettings

    if not run_dir.is_dir():
        raise click.BadParameter(f"{run_dir}: not a directory", param_hint="RUN_DIR")
    settings = call_api(ProcessSettings.from_dict, parse_set(set_), source="--set")
    try:
        outputs = resolve_outputs(only) if only else None
    except SettingsError as exc:
        raise click.BadParameter(f"{exc.problem}"
                                 + (f" (expected {exc.expected})" if exc.expected else ""),
                                 param_hint="--only") from None
    # the report needs every output: with --only it is left out (use `rubexp report`)
    with Progress("records", enabled=None if not quiet else False) as bar:
        result = call_api(process_run, run_dir, out_dir=out_dir, settings=settings,
                          only=outputs, force=force,
                          report=(not no_report and not only) and (("png", "pdf") if pdf
                                                                   else True),
                          progress=bar, jobs=jobs)
    exit_if_failed(result)
    if not quiet:
        print_summary(result, verbose=verbose)
        for src, msg in result.warnings:
            click.echo(f"warning: {src}: {msg}", err=True)
    for src, msg in result.failures:
        click.echo(f"failed: {msg}" if src in msg else f"failed: {src}: {msg}", err=True)
    sys.exit(0 if result.ok else 1)


def print_summary(result: Any, *, verbose: bool = False) -> None:
    """The end of ``rubexp process``: what was done, regimes counted, warnings; the whole
    table with ``verbose``."""
    df = result.table
    n_rec = df["record"].nunique() if len(df) else 0
    head = (f"{result.run_dir}: {result.status} ({result.message}) -> {result.out_dir}"
            f" in {result.elapsed_s:.1f} s")
    click.echo(head)
    click.echo(f"  {n_rec} record(s), {len(df)} window(s), {result.n_failed} failed, "
               f"{len(result.warnings)} warning(s)")
    if len(df) and "regime" in df.columns and (df["regime"] != "").any():
        counts = Counter(str(r) for r in df["regime"] if r)
        click.echo("  regimes: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
        if "flag_low_confidence" in df.columns:
            low = int(df["flag_low_confidence"].astype(bool).sum())
            if low:
                click.echo(f"  {low} window(s) of low confidence (< 0.7)")
    ecc = result.eccentricity
    if ecc and ecc.get("eccentricity_mm") is not None:
        std = ecc.get("eccentricity_std_mm")
        click.echo(f"  eccentricity {ecc['eccentricity_mm']:.4g} mm"
                   + (f" +- {std:.2g}" if std is not None else "") + f" ({ecc.get('source')})")
    if verbose and len(df):
        cols = [c for c in ("record", "window", "speed_hz", "whirl_hz", "regime", "confidence",
                            "rotor_runout_mm", "stator_runout_mm", "relative_runout_mm")
                if c in df.columns and df[c].notna().any()]
        click.echo(df[cols].to_string(index=False, float_format=lambda v: f"{v:.3f}"))

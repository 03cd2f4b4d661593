"""``rubexp batch ROOT|PIPELINE.toml``: reprocess a whole campaign (thin layer over the API)."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import click

from rubexp.cli._common import Progress, call_api, capped_jobs, option_name, tell

__all__ = ["command"]


def _read_settings_file(path: str) -> dict[str, Any]:
    from rubexp._validate import SettingsError

    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SettingsError(f"cannot read settings: {exc}", source=path) from exc
    if set(data) == {"settings"} and isinstance(data["settings"], dict):
        data = data["settings"]  # a file with a [settings] table, like a pipeline's
    return data


class _Progress(Progress):
    """Progress of the runs of a batch (done/total, the last run's status)."""

    def __call__(self, n_done: int, n_total: int, outcome: Any = None) -> None:
        item = None if outcome is None else f"{outcome.run} {outcome.status}"
        super().__call__(n_done, n_total, item if item is not None else "")


@click.command("batch")
@click.argument("root", type=click.Path(exists=True, path_type=Path))
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=None,
              help="Worker processes (default: one per CPU).")
@click.option("--serial", is_flag=True, help="Process in this process, one run after another.")
@click.option("--scheduler", metavar="ADDRESS", default=None,
              help="Run on an existing Dask cluster (needs rubexp[dask]).")
@click.option("--dask-local", is_flag=True,
              help="Start a Dask LocalCluster for the batch (needs rubexp[dask]).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=None, help="Write results to OUT/<run>/ and campaign.csv to OUT.")
@click.option("--force", is_flag=True, help="Redo runs whose results are up to date.")
@click.option("--only", multiple=True, metavar="OUTPUT",
              help="Output to make (repeat or comma-separate; default: all).")
@click.option("--settings", "settings_file", type=click.Path(exists=True, dir_okay=False),
              default=None, help="TOML file of processing settings.")
@click.option("--set", "set_", multiple=True, metavar="KEY=VALUE",
              help="A processing setting, e.g. --set window_s=4 (repeatable; over "
                   "--settings; `rubexp settings` lists them).")
@click.option("--report/--no-report", default=None,
              help="Also write each run's report (a pipeline file may ask for it).")
@click.option("--pdf", is_flag=True, help="The reports' figures as PDF too (default: PNG and "
                                          "summary.html only); implies --report.")
@click.option("--no-wait", is_flag=True,
              help="A run whose results folder another rubexp is writing fails at once "
                   "(default: wait for it, saying so).")
@click.option("-q", "--quiet", is_flag=True, help="No progress and no closing table.")
@click.pass_context
def command(ctx: click.Context, root: Path, jobs: int | None, serial: bool,
            scheduler: str | None, dask_local: bool, out_dir: Path | None, force: bool,
            only: tuple[str, ...], settings_file: str | None, set_: tuple[str, ...],
            report: bool | None, pdf: bool, no_wait: bool, quiet: bool) -> None:
    """Reprocess every run directory under ROOT, or the runs of a pipeline file.

    ROOT is a campaign folder (every folder under it holding rig.toml and records/ is a run)
    or a pipeline file such as pipelines/choi1994.toml. Runs whose inputs and settings are
    unchanged since their results were written are skipped. Writes campaign.csv (all runs'
    results joined) in ROOT or OUT (a new or empty folder, or one a batch made). Ctrl-C or
    SIGTERM stops the workers and prints what finished; a rerun resumes. Exit code 0: all
    done; 1: some runs or records failed; 2: usage error; 130/143: interrupted.
    """
    from rubexp.pipeline.executors import BATCH_PRELOAD, REPORT_PRELOAD, prestart_pool

    if not serial and scheduler is None:
        # the workers' server (a LocalCluster's too) imports the stack while this process
        # does, as for `rubexp process`
        prestart_pool(BATCH_PRELOAD + (("distributed",) if dask_local else ())
                      + (REPORT_PRELOAD if report or pdf else ()))
    from rubexp._validate import RubexpError
    from rubexp.pipeline.batch import run_batch
    from rubexp.pipeline.executors import as_spec, check_dask_available
    from rubexp.pipeline.pipeline_file import load_pipeline, run_pipeline

    if jobs is not None and not serial:
        jobs = capped_jobs(jobs)
    try:
        spec = as_spec(serial=serial, jobs=jobs, scheduler=scheduler, dask_local=dask_local)
    except RubexpError as exc:  # checked here, before anything is tried: a usage error
        opt = option_name(exc.field)
        detail = exc.problem + (f" (expected {exc.expected})" if exc.expected else "")
        raise click.UsageError(f"{opt}: {detail}" if opt else str(exc)) from None
    if spec.kind == "dask":
        call_api(check_dask_available)
    settings = None if settings_file is None else call_api(_read_settings_file, settings_file)
    if set_:
        from rubexp.cli.process_cmd import parse_set
        from rubexp.pipeline.settings import ProcessSettings

        settings = {**(settings or {}), **parse_set(set_)}
        call_api(ProcessSettings.from_dict, settings, source="--set")  # bad keys: exit 2
    only_t = tuple(only) if only else None
    if pdf and report is False:
        raise click.UsageError("--pdf: the PDFs are the report's; it cannot go with "
                               "--no-report")
    report_arg: bool | tuple[str, ...] | None = ("png", "pdf") if pdf else report
    with _Progress("batch", enabled=None if not quiet else False) as progress:
        if root.is_file():
            pipeline = call_api(load_pipeline, root)
            result = call_api(run_pipeline, pipeline, executor=spec, force=force,
                              out_dir=out_dir, settings=settings, only=only_t,
                              report=report_arg, progress=progress, wait=not no_wait,
                              on_wait=tell)
        else:
            result = call_api(run_batch, root, out_dir=out_dir, settings=settings, only=only_t,
                              force=force, report=report_arg or False, executor=spec,
                              progress=progress, wait=not no_wait, on_wait=tell)
    if not result.outcomes and not result.interrupted:
        raise click.BadParameter(f"{root}: no run directories (rig.toml + records/) under it",
                                 param_hint="ROOT")
    if not quiet or result.interrupted:
        click.echo(result.table() if not quiet else result.summary_line(),
                   err=result.interrupted and quiet)
    ctx.exit(result.exit_code)

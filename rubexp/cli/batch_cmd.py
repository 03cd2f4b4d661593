"""``rubexp batch ROOT|PIPELINE.toml``: reprocess a whole campaign (thin layer over the API)."""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path
from typing import Any

import click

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


class _Progress:
    """A progress bar on a terminal (stderr); nothing at all in pipes and logs."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.bar: Any = None

    def __call__(self, n_done: int, n_total: int, outcome: Any) -> None:
        if not self.enabled or n_total == 0:
            return
        if self.bar is None:
            self.bar = click.progressbar(length=n_total, label="batch", file=sys.stderr,
                                         show_pos=True, item_show_func=lambda s: s)
            self.bar.__enter__()
        if outcome is not None:
            self.bar.update(1, f"{outcome.run} {outcome.status}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None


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
@click.option("--report/--no-report", default=None,
              help="Also write each run's report (a pipeline file may ask for it).")
@click.option("-q", "--quiet", is_flag=True, help="No progress and no closing table.")
@click.pass_context
def command(ctx: click.Context, root: Path, jobs: int | None, serial: bool,
            scheduler: str | None, dask_local: bool, out_dir: Path | None, force: bool,
            only: tuple[str, ...], settings_file: str | None, report: bool | None,
            quiet: bool) -> None:
    """Reprocess every run directory under ROOT, or the runs of a pipeline file.

    ROOT is a campaign folder (every folder under it holding rig.toml and records/ is a run)
    or a pipeline file such as pipelines/choi1994.toml. Runs whose inputs and settings are
    unchanged since their results were written are skipped. Writes campaign.csv (all runs'
    results joined) in ROOT or OUT. Exit code 0: all done; 1: some runs or records failed;
    2: usage error.
    """
    from rubexp._validate import RubexpError
    from rubexp.pipeline.batch import run_batch
    from rubexp.pipeline.executors import as_spec, check_dask_available
    from rubexp.pipeline.pipeline_file import load_pipeline, run_pipeline

    progress = _Progress(enabled=not quiet and sys.stderr.isatty())
    try:
        spec = as_spec(serial=serial, jobs=jobs, scheduler=scheduler, dask_local=dask_local)
        if spec.kind == "dask":
            check_dask_available()
        settings = None if settings_file is None else _read_settings_file(settings_file)
        only_t = tuple(only) if only else None
        if root.is_file():
            pipeline = load_pipeline(root)
            result = run_pipeline(pipeline, executor=spec, force=force, out_dir=out_dir,
                                  settings=settings, only=only_t, report=report,
                                  progress=progress)
        else:
            result = run_batch(root, out_dir=out_dir, settings=settings, only=only_t,
                               force=force, report=bool(report), executor=spec,
                               progress=progress)
    except RubexpError as exc:
        progress.close()
        click.echo(f"Error: {exc}", err=True)
        ctx.exit(2)
    progress.close()
    if not result.outcomes:
        click.echo(f"Error: no run directories (rig.toml + records/) under {root}", err=True)
        ctx.exit(2)
    if not quiet:
        click.echo(result.table())
    ctx.exit(result.exit_code)

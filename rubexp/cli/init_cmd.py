"""``rubexp init RUN_DIR``: a new run directory with a commented rig.toml to fill in."""

from __future__ import annotations

from pathlib import Path

import click

from rubexp.cli._common import call_api, fail, rig_argument

__all__ = ["command", "init_run"]


def init_run(run_dir: Path, rig: str | None = None, *, force: bool = False) -> list[Path]:
    """Write ``rig.toml`` (commented, every key; with ``rig``'s values when given),
    ``records/sidecar.toml`` (commented) and ``baseline/``; the paths written.

    An existing ``rig.toml`` or sidecar is kept unless ``force``: nothing a user wrote is
    replaced without being asked.
    """
    from rubexp.atomic import atomic_path
    from rubexp.io.guide import SIDECAR_TEMPLATE, rig_template

    template = rig_template(rig_argument(rig) if rig is not None else None)
    files = {run_dir / "rig.toml": template,
             run_dir / "records" / "sidecar.toml": SIDECAR_TEMPLATE}
    there = [p for p in files if p.exists()]
    if there and not force:
        fail(f"{there[0]}: already there (--force replaces it)")
    (run_dir / "baseline").mkdir(parents=True, exist_ok=True)
    for path, text in files.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            tmp.write_text(text, encoding="utf-8")
    return list(files)


@click.command("init")
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option("--rig", default=None, metavar="RIG",
              help="Start from this rig's values (a rig.toml, a run directory or a bundled "
                   "rig such as choi1994-case1) instead of commented examples.")
@click.option("--force", is_flag=True, help="Replace an existing rig.toml and sidecar.toml.")
def command(run_dir: Path, rig: str | None, force: bool) -> None:
    """Start RUN_DIR: a commented rig.toml (every key, its unit, range and meaning),
    records/sidecar.toml for CSV records, and baseline/.

    Fill in rig.toml, put the records in records/ (stator-free ones in baseline/) and run
    `rubexp process RUN_DIR`: it lists every key still missing at once. docs/formats.md
    describes every layout.
    """
    written = call_api(init_run, run_dir, rig, force=force)
    for p in written:
        click.echo(f"wrote {p}")
    click.echo(f"next: edit {run_dir / 'rig.toml'}, put the records in "
               f"{run_dir / 'records'}/, then `rubexp process {run_dir}`")

"""``rubexp show RECORD``: a quick look at one raw record (levels, traces, orbit, spectrum)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from rubexp.cli._common import call_api

__all__ = ["command", "open_record"]


def open_record(path: Path, rig: str | None = None) -> tuple[Any, str]:
    """The record at ``path`` read as its run reads it: with the sensor tables and spin of
    ``rig`` (a rig.toml, a run directory or a bundled rig), by default the ``rig.toml`` of
    the run directory the record lies in (``RUN/records/x.csv``), when there is one."""
    from rubexp.io.registry import read
    from rubexp.rig import load_rig

    if rig is None:
        candidate = path.resolve().parent.parent / "rig.toml"
        rig_obj = load_rig(candidate) if candidate.is_file() else None
    else:
        rig_obj = load_rig(rig)
    if rig_obj is None:
        return read(path), "x_to_y"
    return read(path, sensors=rig_obj.sensors, rig_source=rig_obj.source or "rig.toml"), \
        rig_obj.spin


@click.command("show")
@click.argument("record", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--channels", "-c", multiple=True, metavar="NAME",
              help="Channels to show (repeat or comma-separate; default all): prox_x, prox_y, "
                   "acc_x, acc_y, gear.")
@click.option("--rig", default=None, metavar="RIG",
              help="The rig whose sensor tables and spin apply (default: the rig.toml of the "
                   "run the record lies in).")
@click.option("--out", "out_path", type=click.Path(dir_okay=False, path_type=Path),
              default=None, help="Figure file (default RECORD's name with .png, in the "
                                 "current folder).")
@click.option("--no-figure", is_flag=True, help="Print the levels only.")
def command(record: Path, channels: tuple[str, ...], rig: str | None, out_path: Path | None,
            no_figure: bool) -> None:
    """A quick look at one raw record: each channel's units, levels and strongest line, and
    a figure of the time traces, the rotor orbit and its full spectrum.

    Nothing is processed; the samples are shown as the record's units and scales make them,
    so a wrong unit or scale shows here as a wrong level.
    """
    from rubexp.record import CHANNELS
    from rubexp.report.quicklook import draw_quicklook, quicklook

    names = tuple(c.strip() for item in channels for c in item.split(",") if c.strip())
    bad = [c for c in names if c not in CHANNELS]
    if bad:
        raise click.BadParameter(f"{bad[0]!r} is not a channel (expected one of "
                                 f"{', '.join(CHANNELS)})", param_hint="--channels")
    rec, spin = call_api(open_record, record, rig)
    look = call_api(quicklook, rec, names or None)
    click.echo(look.text())
    if not no_figure:
        out = out_path or Path(record.stem + ".png")
        click.echo(f"figure: {call_api(draw_quicklook, rec, out, names or None, spin)}")

"""``rubexp settings``: every processing setting with its default, unit and meaning."""

from __future__ import annotations

import json
import textwrap

import click

__all__ = ["command", "settings_table"]


def settings_table(width: int = 100) -> str:
    """The processing settings as aligned text (name, default, unit, meaning)."""
    from rubexp.pipeline.settings import describe_settings

    rows = describe_settings()
    name_w = max(len(r["name"]) for r in rows)
    def_w = max(len(repr(r["default"])) for r in rows)
    unit_w = max(4, max(len(r["unit"]) for r in rows))
    lead = name_w + def_w + unit_w + 6
    lines = [f"{'setting'.ljust(name_w)}  {'default'.ljust(def_w)}  {'unit'.ljust(unit_w)}  "
             "meaning"]
    for r in rows:
        wrapped = textwrap.wrap(r["meaning"], max(30, width - lead)) or [""]
        lines.append(f"{r['name'].ljust(name_w)}  {repr(r['default']).ljust(def_w)}  "
                     f"{(r['unit'] or '-').ljust(unit_w)}  {wrapped[0]}")
        lines.extend(" " * lead + w for w in wrapped[1:])
    lines.append("")
    lines.append("Set with `rubexp process RUN --set NAME=VALUE` (repeatable), or a "
                 "[settings] table in a pipeline or settings file.")
    return "\n".join(lines)


@click.command("settings")
@click.option("--json", "as_json", is_flag=True, help="Print the settings as JSON.")
def command(as_json: bool) -> None:
    """List every processing setting with its default, unit and meaning."""
    from rubexp.pipeline.settings import describe_settings

    if as_json:
        click.echo(json.dumps(describe_settings(), indent=2))
    else:
        click.echo(settings_table())

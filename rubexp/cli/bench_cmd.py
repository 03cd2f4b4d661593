"""``rubexp bench [NAME ...]``: run the benchmarks (time against error) and print their tables."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import click


def _available() -> list[str]:
    import rubexp.bench

    return sorted(m.name for m in pkgutil.iter_modules(rubexp.bench.__path__)
                  if not m.name.startswith("_"))


def _help() -> str:
    return ("Run benchmarks NAMES (default: all) and print time-against-error tables: "
            + ", ".join(_available()) + ".\n\nBenchmarks time things on purpose (tests "
            "never do); run them on a quiet machine and compare ratios measured in one run.")


@click.command("bench", help=_help())
@click.argument("names", nargs=-1)
@click.option("--list", "list_", is_flag=True, help="List the benchmarks and exit.")
@click.option("--seed", type=click.IntRange(min=0), default=None,
              help="Seed of the benchmarks that draw at random (generalize).")
def command(names: tuple[str, ...], list_: bool, seed: int | None) -> None:
    """Run the benchmarks (the help text, generated, names them)."""
    avail = _available()
    if list_:
        click.echo("\n".join(avail))
        return
    for n in names:
        if n not in avail:
            raise click.UsageError(f"unknown benchmark {n!r} (expected one of "
                                   f"{', '.join(avail)})")
    for n in names or tuple(avail):
        mod = importlib.import_module(f"rubexp.bench.{n}")
        click.echo(f"== {n} ==")
        takes_seed = "seed" in inspect.signature(mod.run).parameters
        click.echo(mod.run(seed=seed) if seed is not None and takes_seed else mod.run())
        click.echo("")

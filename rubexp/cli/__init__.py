"""The ``rubexp`` command line: a thin layer over the Python API.

Each command lives in its own module and only parses arguments, calls the API and prints.
Exit codes (every command): 0 all done, 1 an input or the environment failed, 2 a bad
command-line option or value (see :mod:`rubexp.cli._common`).
"""

from __future__ import annotations

import click

from rubexp import __version__
from rubexp.cli._common import RubexpGroup


@click.group(cls=RubexpGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="rubexp")
def main() -> None:
    """rubexp: rotor/stator rub experiments: theory, simulation, processing and reports."""


def _register() -> None:
    # Commands are registered here, one module each; modules import only click at load time
    # and the API inside the command, so `rubexp --help` stays fast.
    import importlib

    for mod in ("theory", "simulate", "process", "batch", "report", "settings", "bench",
                "init", "show"):
        try:
            m = importlib.import_module(f"rubexp.cli.{mod}_cmd")
        except ModuleNotFoundError as exc:
            if exc.name != f"rubexp.cli.{mod}_cmd":
                raise
            continue
        main.add_command(m.command)


_register()

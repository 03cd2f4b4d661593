"""What every command does the same way: usage errors and the exit code of a failed run."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any, TypeVar

import click

T = TypeVar("T")


def call_api(fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """Call the Python API; a RubexpError (bad argument, setting or rig) is a usage error (2)."""
    from rubexp._validate import RubexpError

    try:
        return fn(*args, **kwargs)
    except RubexpError as exc:
        raise click.UsageError(str(exc)) from None


def exit_if_failed(result: Any) -> None:
    """A run that could not be processed at all: its message on stderr and exit code 1."""
    if result.status == "failed":
        click.echo(f"error: {result.message}", err=True)
        sys.exit(1)

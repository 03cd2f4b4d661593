"""One vocabulary of errors and argument checks for all of rubexp.

Every error a user can trigger with bad input is a :class:`RubexpError` (or a subclass), and
its message names the file (when there is one), the field and what was expected, in the form::

    <file>: <field>: <problem> (expected <expectation>)

Modelled on MNE-Python's ``_validate_type`` / ``_check_option``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any


class RubexpError(ValueError):
    """A problem with user input: a file, a setting, a record or an argument.

    Parameters
    ----------
    problem : str
        What is wrong.
    source : str or Path, optional
        The file (or other source) the problem was found in.
    field : str, optional
        The key, channel or attribute at fault.
    expected : str, optional
        What would have been valid.
    """

    def __init__(
        self,
        problem: str,
        *,
        source: str | Path | None = None,
        field: str | None = None,
        expected: str | None = None,
    ) -> None:
        self.problem = problem
        self.source = None if source is None else str(source)
        self.field = field
        self.expected = expected
        parts = []
        if self.source is not None:
            parts.append(self.source)
        if field is not None:
            parts.append(field)
        msg = problem if not parts else ": ".join(parts) + ": " + problem
        if expected is not None:
            msg += f" (expected {expected})"
        #: every problem found together when this error stands for several (see
        #: :func:`combine_errors`); empty for a single problem
        self.errors: tuple[RubexpError, ...] = ()
        super().__init__(msg)


def combine_errors(errors: list[RubexpError], *, one_line: bool = False) -> RubexpError:
    """One error standing for every problem of ``errors`` (at least one), found together.

    A single error is returned as it is. Several give an error of the first's class, with the
    first's source and field (so that callers that look at them still can), whose message
    holds one line per problem (``one_line``: all on one line, joined by ``; ``, the file
    named once, as a record's failure is reported) and whose ``errors`` holds them all.
    """
    if len(errors) == 1:
        return errors[0]
    first = errors[0]
    exc = type(first)(first.problem, source=first.source, field=first.field,
                      expected=first.expected)
    exc.errors = tuple(errors)
    if one_line:
        rest = [str(e).removeprefix(f"{first.source}: ") if e.source == first.source
                else str(e) for e in errors[1:]]
        exc.args = ("; ".join([str(first), *rest]),)
    else:
        exc.args = ("\n".join(str(e) for e in errors),)
    return exc


def did_you_mean(word: str, candidates: Iterable[str]) -> str:
    """``"; did you mean 'natural_frequency_hz'?"`` for the closest candidate, or ``""``.

    >>> did_you_mean("natual_frequency_hz", ["mass_kg", "natural_frequency_hz"])
    "; did you mean 'natural_frequency_hz'?"
    """
    import difflib

    close = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


class RigError(RubexpError):
    """A bad rig description (rig.toml)."""


class RecordError(RubexpError):
    """A bad, truncated or unreadable record file."""


class SettingsError(RubexpError):
    """A bad processing, simulation or pipeline setting."""


def as_float(value: Any) -> float:
    """``float(value)``, or NaN for a value that is no number (None, a word, an array).

    >>> as_float(2), as_float("0.5"), as_float(None)
    (2.0, 0.5, nan)
    """
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def validate_type(
    value: Any,
    types: type | tuple[type, ...],
    name: str,
    *,
    source: str | Path | None = None,
    error: type[RubexpError] = RubexpError,
) -> Any:
    """Check that ``value`` is an instance of ``types`` (bool is never accepted as a number)."""
    tt = types if isinstance(types, tuple) else (types,)
    numeric = any(t in (int, float) for t in tt)
    if (isinstance(value, bool) and bool not in tt and numeric) or not isinstance(value, tt):
        names = " or ".join(t.__name__ for t in tt)
        raise error(f"got {type(value).__name__} {value!r}", source=source, field=name,
                    expected=names)
    return value


def check_option(
    value: Any,
    allowed: Iterable[Any],
    name: str,
    *,
    source: str | Path | None = None,
    error: type[RubexpError] = RubexpError,
) -> Any:
    """Check that ``value`` is one of ``allowed``."""
    allowed = list(allowed)
    if value not in allowed:
        raise error(f"invalid value {value!r}", source=source, field=name,
                    expected="one of " + ", ".join(repr(a) for a in allowed))
    return value


def check_number(
    value: Any,
    name: str,
    *,
    source: str | Path | None = None,
    error: type[RubexpError] = RubexpError,
    positive: bool = False,
    nonnegative: bool = False,
    integer: bool = False,
    minimum: float | None = None,
    maximum: float | None = None,
) -> float:
    """Check a finite real number (optionally positive, non-negative, whole, within bounds)."""
    validate_type(value, (int,) if integer else (int, float), name, source=source, error=error)
    v = float(value)
    if not math.isfinite(v):
        raise error(f"not finite: {value!r}", source=source, field=name,
                    expected="a finite number")
    if positive and not v > 0:
        raise error(f"must be > 0, got {value!r}", source=source, field=name)
    if nonnegative and v < 0:
        raise error(f"must be >= 0, got {value!r}", source=source, field=name)
    if minimum is not None and v < minimum:
        raise error(f"must be >= {minimum}, got {value!r}", source=source, field=name)
    if maximum is not None and v > maximum:
        raise error(f"must be <= {maximum}, got {value!r}", source=source, field=name)
    return v

"""Messages that say the same thing of many files, said once with a count (every command).

A run of 33 CSV files with the same mistake gives 33 failures that differ only in the file
name; :func:`collapse` prints them as one line naming the count and the first files.
"""

from __future__ import annotations

import os
from collections.abc import Iterable

__all__ = ["collapse"]

#: Files named in a collapsed line before "and N more".
SHOWN_FILES = 3
#: Fewest files saying the same thing that are said in one line (two lines read as well).
COLLAPSE_FROM = 3


def _split(source: str, line: str) -> tuple[str, str]:
    """``(file, the rest)`` of one message line: the file is its leading ``source: ``, or the
    leading path of a combined error's line."""
    if source and line.startswith(source + ": "):
        return source, line[len(source) + 2:]
    head, sep, rest = line.partition(": ")
    if sep and ("/" in head or os.sep in head or "." in head) and " " not in head.strip():
        return head, rest
    return source, line


def collapse(items: Iterable[tuple[str, str]]) -> list[str]:
    """``(source, message)`` pairs as lines, one per distinct problem, in first-seen order.

    A message of several lines (every problem of one file) counts each line on its own. A
    problem of one file reads ``file: problem``; of several, ``N files: problem (a, b, c and
    N-3 more in folder)`` from :data:`COLLAPSE_FROM` files on; the same line repeated for the
    same file, ``problem (xN)``.
    """
    groups: dict[str, list[str]] = {}
    for source, message in items:
        for line in str(message).splitlines() or [""]:
            if not line.strip():
                continue
            f, rest = _split(str(source), line.strip())
            groups.setdefault(rest, []).append(f)
    out = []
    for rest, files in groups.items():
        distinct = list(dict.fromkeys(files))
        if len(distinct) < COLLAPSE_FROM:
            for f in distinct:
                n = files.count(f)
                times = f" (x{n})" if n > 1 else ""
                out.append(f"{f}: {rest}{times}" if f else rest + times)
            continue
        parents = {os.path.dirname(f) for f in distinct}
        names = [os.path.basename(f) if len(parents) == 1 else f for f in distinct]
        shown = ", ".join(names[:SHOWN_FILES])
        more = f" and {len(names) - SHOWN_FILES} more" if len(names) > SHOWN_FILES else ""
        where = f" in {parents.pop()}" if len(parents) == 1 and next(iter(parents)) else ""
        out.append(f"{len(distinct)} files: {rest} ({shown}{more}{where})")
    return out

"""A TOML file of processing settings, as `process --settings` and `batch --settings` read it."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

__all__ = ["read_settings_file"]


def read_settings_file(path: str | Path) -> dict[str, Any]:
    """The settings of a TOML file: its keys, or those of its ``[settings]`` table (a
    pipeline file's form). Raises SettingsError naming the file when it cannot be read."""
    from rubexp._validate import SettingsError

    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8-sig"))
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SettingsError(f"cannot read settings: {exc}", source=str(path)) from exc
    if set(data) == {"settings"} and isinstance(data["settings"], dict):
        data = data["settings"]  # a file with a [settings] table, like a pipeline's
    return data

"""The record format's names every reader shares (a leaf: it imports nothing)."""

from __future__ import annotations

__all__ = ["ROOT_KEYS", "FOLDER_SIDECAR", "FORMAT_VERSIONS"]

#: Root attributes with a meaning in the record format (everything else goes to ``extra``).
ROOT_KEYS: tuple[str, ...] = (
    "rubexp_format", "format_version", "sample_rate_hz", "stator_present", "nominal_speed_hz",
    "start_time", "description",
)
#: One sidecar for every CSV record of its folder: the keys and tables of a record's own
#: ``.toml``, which, when there, overrides it key by key.
FOLDER_SIDECAR = "sidecar.toml"
#: Format versions this package reads.
FORMAT_VERSIONS: tuple[int, ...] = (1,)

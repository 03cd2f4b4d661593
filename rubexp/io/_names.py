"""The record format's names every reader shares (a leaf: it imports nothing)."""

from __future__ import annotations

__all__ = ["ROOT_KEYS", "ROOT_KEY_MEANING", "FOLDER_SIDECAR", "FORMAT_VERSIONS"]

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
#: What each root attribute means (the format guide's table).
ROOT_KEY_MEANING: dict[str, str] = {
    "rubexp_format": 'optional; "record" when given',
    "format_version": "optional; 1 when given",
    "sample_rate_hz": "required: samples per second of every channel (> 0)",
    "stator_present": "required: false for a stator-free (baseline) record; in a CSV "
                      "sidecar it defaults to true in records/ and false in baseline/",
    "nominal_speed_hz": "optional: the set speed (records are sorted by it; it checks the "
                        "gear and stands in when gear and orbit give none)",
    "start_time": "optional: ISO 8601 time of the first sample",
    "description": "optional: free text",
}

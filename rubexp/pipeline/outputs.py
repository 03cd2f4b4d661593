"""Writing a run's results atomically: results.csv, results.h5, provenance.json."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rubexp.io._common import atomic_path

__all__ = ["RESULT_COLUMNS", "write_results", "write_json", "read_json"]

#: The contract columns of results.csv, in order (more columns follow them).
RESULT_COLUMNS: tuple[str, ...] = (
    "record", "window", "t_start_s", "t_end_s", "speed_hz", "whirl_hz", "regime",
    "confidence", "rotor_runout_mm", "stator_runout_mm", "relative_runout_mm",
)


def results_frame(rows: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """Rows to a table with the contract columns first (missing ones as NaN/empty)."""
    df = pd.DataFrame(list(rows))
    for c in RESULT_COLUMNS:
        if c not in df.columns:
            df[c] = "" if c == "regime" else np.nan
    rest = [c for c in df.columns if c not in RESULT_COLUMNS]
    return df[list(RESULT_COLUMNS) + rest]


def write_json(path: Path, data: Mapping[str, Any]) -> None:
    """Write JSON atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, sort_keys=True, default=_jsonable) + "\n")


def read_json(path: Path) -> dict[str, Any] | None:
    """Read JSON, or None when missing or unreadable."""
    try:
        out = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return out if isinstance(out, dict) else None


def _jsonable(v: Any) -> Any:
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, complex):
        return [v.real, v.imag]
    return str(v)


def write_results(
    out_dir: Path,
    df: pd.DataFrame,
    arrays: Mapping[str, Mapping[str, np.ndarray]],
    run_attrs: Mapping[str, Any],
) -> None:
    """Write ``results.csv`` and ``results.h5`` (the table, spectra and orbits) atomically.

    ``arrays`` maps a group name (``<record>/window_<k>``) to named arrays.
    """
    import h5py

    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(out_dir / "results.csv") as tmp:
        df.to_csv(tmp, index=False, float_format="%.9g")
    with atomic_path(out_dir / "results.h5") as tmp, h5py.File(tmp, "w") as f:
        f.attrs["rubexp_format"] = "results"
        for k, v in run_attrs.items():
            f.attrs[k] = json.dumps(v, default=_jsonable) if isinstance(v, (dict, list)) else v
        table = f.create_group("table")
        for col in df.columns:
            values = df[col].to_numpy()
            if values.dtype == object or values.dtype.kind in "US":
                table.create_dataset(col, data=np.asarray([str(x) for x in values],
                                                          dtype=h5py.string_dtype()))
            else:
                table.create_dataset(col, data=values)
        grp = f.create_group("records")
        for name, named in arrays.items():
            g = grp.require_group(name)
            for key, arr in named.items():
                a = np.asarray(arr)
                if a.ndim == 0:
                    g.attrs[key] = a.item()
                    continue
                # single precision is plenty for plots (7 digits); light gzip keeps it fast
                a = a.astype(np.complex64 if np.iscomplexobj(a) else np.float32)
                g.create_dataset(key, data=a, compression="gzip", compression_opts=1,
                                 shuffle=True)

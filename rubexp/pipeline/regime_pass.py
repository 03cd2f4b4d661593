"""The run's pass over its windows: the contact judged again with the run's accelerometer floor.

An accelerometer's noise is a property of the sensor and its gain: the same in every record
of a run. A record's own estimate of it (the white floor of its acceleration above the
motion) is raised by impacts, which is exactly when it matters: an inflated noise lowers the
contact threshold until a partial rub's separations pass for noise. The run's floor is the
25th percentile of its windows' floors (a sweep spends most of its records in steady states:
at least a quarter of them are free of impacts); each window's noise uses the smaller of its
own floor and the run's. Then the contact is judged again from the window's stored radius
statistics and the regime decided again; everything else of the window is as computed.
Windows without a measured stator, or from runs of fewer than 4 stator windows, keep their
own judgement.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, MutableMapping, Sequence
from typing import Any

import numpy as np

from rubexp.analysis.classify import classify_regime
from rubexp.analysis.contact import judge_contact
from rubexp.analysis.features import RubFeatures
from rubexp.pipeline.caps import cap_confidence
from rubexp.pipeline.products.regime import WindowContact
from rubexp.pipeline.settings import ProcessSettings
from rubexp.rig import Rig

__all__ = ["MIN_WINDOWS", "run_accelerometer_floor", "reassess_regimes"]

#: Fewest stator windows for a run-level accelerometer floor.
MIN_WINDOWS = 4
_FLOOR_PERCENTILE = 25.0


def run_accelerometer_floor(contacts: Mapping[str, Mapping[str, np.ndarray]]) -> float | None:
    """The run's accelerometer white floor (m/s^2 per sample), or None with too few windows."""
    floors = [float(np.asarray(a["contact_noise"])[2]) for a in contacts.values()
              if "contact_noise" in a and float(np.asarray(a["contact_noise"])[4]) > 0
              and float(np.asarray(a["contact_noise"])[2]) > 0]
    if len(floors) < MIN_WINDOWS:
        return None
    return float(np.percentile(floors, _FLOOR_PERCENTILE))


def _features(row: Mapping[str, Any]) -> RubFeatures:
    names = [f.name for f in dataclasses.fields(RubFeatures)]
    vals = {n: row.get(f"feature_{n}") for n in names if n not in ("speed_hz", "whirl_hz")}
    return RubFeatures(speed_hz=float(row["speed_hz"]), whirl_hz=float(row["whirl_hz"]),
                       **vals)  # type: ignore[arg-type]


def reassess_regimes(rows: Sequence[MutableMapping[str, Any]],
                     contacts: Mapping[str, Mapping[str, np.ndarray]], rig: Rig,
                     settings: ProcessSettings) -> float | None:
    """Judge every window's contact and regime again with the run's accelerometer floor.

    ``rows`` are updated in place (``regime``, ``confidence``, ``reasons``, the contact
    features, ``flag_low_confidence``); ``contacts`` maps ``<record>/window_<k>`` to the
    arrays of :meth:`WindowContact.arrays`. Returns the run's floor (None when not used).
    """
    floor = run_accelerometer_floor(contacts)
    if floor is None:
        return None
    C = rig.clearance_m
    for row in rows:
        key = f"{row['record']}/window_{row['window']}"
        if "regime" not in row or key not in contacts or "contact_noise" not in contacts[key]:
            continue
        stats, noise = WindowContact.from_arrays(contacts[key])
        white, lowband, own, path, use = (float(v) for v in noise)
        sig = white if not use else math.hypot(white, min(lowband, path * min(own, floor)))
        c = judge_contact(stats, C, sig, clearance_tolerance=settings.clearance_tolerance)
        f = dataclasses.replace(
            _features(row), contact_fraction=c.fraction, contact_threshold_ratio=c.threshold_m / C,
            contact_low_ratio=c.low_m / C, contact_high_ratio=c.high_m / C,
            noise_ratio=c.sigma_rho_m / C, contact_state=c.state, contact_confidence=c.confidence)
        d = classify_regime(f)
        row.update({"regime": d.regime, "confidence": d.confidence,
                    "reasons": "; ".join(d.reasons)})
        cap_confidence(row)
        row.update({f"feature_{k}": v for k, v in f.to_dict().items()
                    if k not in ("speed_hz", "whirl_hz")})
    return floor

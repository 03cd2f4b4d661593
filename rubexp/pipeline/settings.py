"""Processing settings: validated, hashable, written into the provenance."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rubexp._validate import (
    SettingsError,
    check_number,
    check_option,
    did_you_mean,
    validate_type,
)
from rubexp.vocabulary import OUTPUTS

__all__ = ["ProcessSettings", "OUTPUTS", "describe_settings"]


def _setting(default: Any, unit: str, doc: str) -> Any:
    return dataclasses.field(default=default, metadata={"unit": unit, "doc": doc})


@dataclass(frozen=True)
class ProcessSettings:
    """Settings of :func:`rubexp.pipeline.process.process_run` (``rubexp settings`` lists
    them with their defaults, units and meaning: :func:`describe_settings`).

    Every field carries its unit and meaning in its metadata; see :func:`describe_settings`.
    """

    spectrum_window: str = _setting(
        "hann", "", "window of the full spectra (hann, blackmanharris, flattop, boxcar); "
        "amplitude-corrected")
    settle_s: float = _setting(0.0, "s", "start of each steady record skipped as a transient")
    window_s: float = _setting(2.0, "s", "window length for records whose speed changes "
                               "(ramps)")
    window_step_s: float = _setting(1.0, "s", "window step for ramps")
    segment_s: float = _setting(
        60.0, "s", "longest stretch analysed as one window: a longer record (after settle_s) "
        "is analysed in consecutive segments of at most this length, each read as a slice "
        "of the file with the padding its filters need to settle (memory follows the "
        "segment, not the record); at least window_s")
    ramp_threshold: float = _setting(
        0.05, "", "relative speed change across a record above which it is analysed in "
        "windows")
    highpass_fraction: float = _setting(
        0.4, "", "integration high-pass as a fraction of the lowest shaft speed in the record")
    min_whirl_hz: float = _setting(0.5, "Hz", "lowest |frequency| searched for the whirl line")
    clearance_tolerance: float = _setting(
        0.02, "", "relative tolerance of the rig's radial clearance C: the contact threshold "
        "lies this far below C (and the measurement noise below that)")
    contact_radius_tolerance: float = _setting(
        0.005, "", "relative standard uncertainty of the rig's contact radius a, in the "
        "rolling test |whirl| r = a Omega")
    residual_highpass_fraction: float = _setting(
        0.4, "", "high-pass of the stator integration's residual path (impacts, non-steady "
        "motion, noise) as a fraction of the lowest shaft speed")
    edge_trim_fraction: float = _setting(
        0.1, "", "share of the record at each end left out of the stator-based quantities "
        "(stator and relative runout, contact), at least: the residual path's settling time "
        "(3 periods of its high-pass) is left out too")
    whirl_min_clearance_fraction: float = _setting(
        0.2, "", "beside a dominant 1X, a non-synchronous line of at least this fraction of C "
        "is the whirl (a whirl across the clearance)")
    use_baseline_eccentricity: bool = _setting(
        True, "", "fit the eccentricity from baseline/ records when present")
    quasi_static_stator: bool = _setting(
        True, "", "estimate the stator's motion below the integration high-pass from the "
        "rotor's force balance, z_s = -(D_r / D_s) z_r, in the stator's stiffness-controlled "
        "band (below f_s / sqrt 2); off where something else moves the rotor slowly (a "
        "drifting proximeter, a foundation) or the rig's masses and frequencies are not known")
    gear_repair_tolerance: float = _setting(
        0.25, "", "relative tolerance on tooth-interval ratios when missing or extra gear "
        "pulses are repaired")
    gear_max_scatter: float = _setting(
        0.05, "", "largest robust scatter of the tooth intervals (beyond what the sampling "
        "itself gives) for the gear to be trusted")
    gear_max_repair_fraction: float = _setting(
        0.02, "", "largest share of gear pulses filled or removed for the gear to be trusted")
    gear_speed_tolerance: float = _setting(
        0.1, "", "relative agreement of the gear speed with the record's nominal speed")
    speed_false_alarm: float = _setting(
        1e-3, "", "probability that noise alone passes for the orbit's 1X line when the "
        "gear is unusable (sets the detection threshold)")
    speed_nominal_tolerance: float = _setting(
        0.05, "", "how far the orbit's 1X may lie from the nominal speed to be taken as it")

    def __post_init__(self) -> None:
        check_option(self.spectrum_window, ("hann", "blackmanharris", "flattop", "boxcar"),
                     "spectrum_window", error=SettingsError)
        check_number(self.settle_s, "settle_s", error=SettingsError, nonnegative=True)
        check_number(self.window_s, "window_s", error=SettingsError, positive=True)
        check_number(self.window_step_s, "window_step_s", error=SettingsError, positive=True)
        check_number(self.segment_s, "segment_s", error=SettingsError, positive=True)
        if self.segment_s < self.window_s:
            raise SettingsError(f"{self.segment_s:g} s is shorter than window_s = "
                                f"{self.window_s:g} s", field="segment_s",
                                expected="a segment at least one window long")
        check_number(self.ramp_threshold, "ramp_threshold", error=SettingsError, positive=True)
        check_number(self.highpass_fraction, "highpass_fraction", error=SettingsError,
                     positive=True, maximum=0.9)
        check_number(self.min_whirl_hz, "min_whirl_hz", error=SettingsError, positive=True)
        check_number(self.clearance_tolerance, "clearance_tolerance", error=SettingsError,
                     nonnegative=True, maximum=0.5)
        check_number(self.contact_radius_tolerance, "contact_radius_tolerance",
                     error=SettingsError, nonnegative=True, maximum=0.5)
        check_number(self.residual_highpass_fraction, "residual_highpass_fraction",
                     error=SettingsError, positive=True, maximum=2.0)
        check_number(self.edge_trim_fraction, "edge_trim_fraction", error=SettingsError,
                     nonnegative=True, maximum=0.3)
        check_number(self.whirl_min_clearance_fraction, "whirl_min_clearance_fraction",
                     error=SettingsError, positive=True)
        validate_type(self.quasi_static_stator, bool, "quasi_static_stator",
                      error=SettingsError)
        validate_type(self.use_baseline_eccentricity, bool, "use_baseline_eccentricity",
                      error=SettingsError)
        check_number(self.gear_repair_tolerance, "gear_repair_tolerance", error=SettingsError,
                     positive=True, maximum=0.45)
        check_number(self.gear_max_scatter, "gear_max_scatter", error=SettingsError,
                     positive=True, maximum=1.0)
        check_number(self.gear_max_repair_fraction, "gear_max_repair_fraction",
                     error=SettingsError, nonnegative=True, maximum=1.0)
        check_number(self.gear_speed_tolerance, "gear_speed_tolerance", error=SettingsError,
                     positive=True, maximum=1.0)
        check_number(self.speed_false_alarm, "speed_false_alarm", error=SettingsError,
                     positive=True, maximum=0.5)
        check_number(self.speed_nominal_tolerance, "speed_nominal_tolerance",
                     error=SettingsError, positive=True, maximum=0.5)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str | Path | None = None
                  ) -> ProcessSettings:
        """Settings from a mapping (a pipeline file's ``[settings]``); unknown keys are errors."""
        names = [f.name for f in dataclasses.fields(cls)]
        for key in data:
            if key not in names:
                raise SettingsError("unknown key" + did_you_mean(str(key), names),
                                    source=source, field=str(key),
                                    expected="one of " + ", ".join(names))
        try:
            return cls(**dict(data))
        except SettingsError as exc:
            raise SettingsError(exc.problem, source=source, field=exc.field,
                                expected=exc.expected) from None
        except TypeError as exc:  # pragma: no cover - guarded by the key check
            raise SettingsError(str(exc), source=source) from None

    def to_dict(self) -> dict[str, Any]:
        """The settings as a JSON-able dict."""
        return dataclasses.asdict(self)

    def settings_hash(self) -> str:
        """A stable sha256 of the settings."""
        blob = json.dumps(self.to_dict(), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()

    def replace(self, **changes: Any) -> ProcessSettings:
        """A copy with ``changes`` (validated)."""
        return dataclasses.replace(self, **changes)


def describe_settings() -> list[dict[str, Any]]:
    """Every processing setting: ``name``, ``default``, ``unit``, ``type`` and ``meaning``."""
    out = []
    for f in dataclasses.fields(ProcessSettings):
        out.append({"name": f.name, "default": f.default, "unit": f.metadata.get("unit", ""),
                    "type": type(f.default).__name__, "meaning": f.metadata.get("doc", "")})
    return out

"""Processing settings: validated, hashable, written into the provenance."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rubexp._validate import SettingsError, check_number, check_option, validate_type

__all__ = ["ProcessSettings", "OUTPUTS"]

#: Outputs that ``--only`` may name; each asks the product graph for what it needs.
OUTPUTS: tuple[str, ...] = ("speed", "whirl", "runout", "regime", "eccentricity", "spectra")


@dataclass(frozen=True)
class ProcessSettings:
    """Settings of :func:`rubexp.pipeline.process.process_run`.

    Parameters
    ----------
    spectrum_window : {"hann", "blackmanharris", "flattop", "boxcar"}
        Window of the full spectra (amplitude-corrected).
    settle_s : float
        Start of each steady record skipped as a transient.
    window_s, window_step_s : float
        Window length and step for records whose speed changes (ramps).
    ramp_threshold : float
        Relative speed change across a record above which it is analysed in windows.
    highpass_fraction : float
        Integration high-pass as a fraction of the lowest shaft speed in the record.
    min_whirl_hz : float
        Lowest |frequency| searched for the dominant whirl line.
    contact_margin : float
        Relative orbit radius above ``(1 - contact_margin) C`` counts as contact (the margin
        covers the measurement scatter of the relative radius: noise, slow-roll runout and
        integration error, about +-3 % of C in steady rub and +-8 % while slipping).
    edge_trim_fraction : float
        Share of the record at each end left out of the stator-based quantities (stator and
        relative runout, contact), where double integration settles.
    whirl_min_clearance_fraction : float
        The whirl is the strongest line of the rotor's full spectrum, except that when that is
        the 1X, a non-synchronous line of at least this fraction of C is the whirl (a whirl
        across the clearance: near the coupled resonance the unbalance response can dwarf a
        rolling whirl, while a free rotor's decaying transients stay well below C).
    use_baseline_eccentricity : bool
        Fit the eccentricity from ``baseline/`` records when present.
    """

    spectrum_window: str = "hann"
    settle_s: float = 0.0
    window_s: float = 2.0
    window_step_s: float = 1.0
    ramp_threshold: float = 0.05
    highpass_fraction: float = 0.4
    min_whirl_hz: float = 0.5
    contact_margin: float = 0.15
    edge_trim_fraction: float = 0.1
    whirl_min_clearance_fraction: float = 0.2
    use_baseline_eccentricity: bool = True

    def __post_init__(self) -> None:
        check_option(self.spectrum_window, ("hann", "blackmanharris", "flattop", "boxcar"),
                     "spectrum_window", error=SettingsError)
        check_number(self.settle_s, "settle_s", error=SettingsError, nonnegative=True)
        check_number(self.window_s, "window_s", error=SettingsError, positive=True)
        check_number(self.window_step_s, "window_step_s", error=SettingsError, positive=True)
        check_number(self.ramp_threshold, "ramp_threshold", error=SettingsError, positive=True)
        check_number(self.highpass_fraction, "highpass_fraction", error=SettingsError,
                     positive=True, maximum=0.9)
        check_number(self.min_whirl_hz, "min_whirl_hz", error=SettingsError, positive=True)
        check_number(self.contact_margin, "contact_margin", error=SettingsError, positive=True,
                     maximum=0.5)
        check_number(self.edge_trim_fraction, "edge_trim_fraction", error=SettingsError,
                     nonnegative=True, maximum=0.3)
        check_number(self.whirl_min_clearance_fraction, "whirl_min_clearance_fraction",
                     error=SettingsError, positive=True)
        validate_type(self.use_baseline_eccentricity, bool, "use_baseline_eccentricity",
                      error=SettingsError)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str | Path | None = None
                  ) -> ProcessSettings:
        """Settings from a mapping (a pipeline file's ``[settings]``); unknown keys are errors."""
        names = [f.name for f in dataclasses.fields(cls)]
        for key in data:
            if key not in names:
                raise SettingsError("unknown key", source=source, field=str(key),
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

"""Pure array functions: filters, gear speed, integration, full spectrum and cascade.

``rubexp.signal`` knows arrays and sample rates only, not files, rigs or products. The names
below are re-exported lazily: importing one submodule (the filters' constants, when a record
is opened) imports no other, nor scipy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names' types, for the checkers
    from rubexp.signal.cascade import Cascade, full_spectrum_cascade
    from rubexp.signal.filters import (
        bandpass_zero_phase,
        highpass_zero_phase,
        lowpass_zero_phase,
    )
    from rubexp.signal.integrate import double_integrate, double_integrate_td, settling_samples
    from rubexp.signal.spectrum import (
        FullSpectrum,
        WhirlPeak,
        full_spectrum,
        harmonic_lines,
        order_vectors,
        synchronous_vector,
    )
    from rubexp.signal.speed import (
        GearSpeed,
        gear_speed,
        shaft_angle_from_speed,
        speed_from_orbit,
    )

# public name -> submodule that defines it
_API: dict[str, str] = {
    "Cascade": "cascade", "full_spectrum_cascade": "cascade",
    "bandpass_zero_phase": "filters", "highpass_zero_phase": "filters",
    "lowpass_zero_phase": "filters",
    "double_integrate": "integrate", "double_integrate_td": "integrate",
    "settling_samples": "integrate",
    "FullSpectrum": "spectrum", "WhirlPeak": "spectrum", "full_spectrum": "spectrum",
    "harmonic_lines": "spectrum", "order_vectors": "spectrum", "synchronous_vector": "spectrum",
    "GearSpeed": "speed", "gear_speed": "speed", "shaft_angle_from_speed": "speed",
    "speed_from_orbit": "speed",
}

__all__ = ["lowpass_zero_phase", "highpass_zero_phase", "bandpass_zero_phase", "GearSpeed",
           "gear_speed", "speed_from_orbit", "shaft_angle_from_speed", "double_integrate",
           "double_integrate_td", "settling_samples", "FullSpectrum", "WhirlPeak",
           "full_spectrum", "harmonic_lines", "order_vectors", "synchronous_vector", "Cascade",
           "full_spectrum_cascade"]


def __getattr__(name: str) -> Any:
    if name in _API:
        return getattr(importlib.import_module(f"rubexp.signal.{_API[name]}"), name)
    raise AttributeError(f"module 'rubexp.signal' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)

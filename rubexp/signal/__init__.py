"""Pure array functions: filters, gear speed, integration, full spectrum and cascade.

``rubexp.signal`` knows arrays and sample rates only, not files, rigs or products.
"""

from rubexp.signal.cascade import Cascade, full_spectrum_cascade
from rubexp.signal.filters import bandpass_zero_phase, highpass_zero_phase, lowpass_zero_phase
from rubexp.signal.integrate import double_integrate, double_integrate_td, settling_samples
from rubexp.signal.spectrum import (
    FullSpectrum,
    WhirlPeak,
    full_spectrum,
    harmonic_lines,
    order_vectors,
    synchronous_vector,
)
from rubexp.signal.speed import GearSpeed, gear_speed, shaft_angle_from_speed, speed_from_orbit

__all__ = ["lowpass_zero_phase", "highpass_zero_phase", "bandpass_zero_phase", "GearSpeed",
           "gear_speed", "speed_from_orbit", "shaft_angle_from_speed", "double_integrate",
           "double_integrate_td", "settling_samples", "FullSpectrum", "WhirlPeak",
           "full_spectrum", "harmonic_lines", "order_vectors", "synchronous_vector", "Cascade",
           "full_spectrum_cascade"]

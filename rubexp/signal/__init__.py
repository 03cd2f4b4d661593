"""Pure array functions: filters, gear speed, integration, full spectrum and cascade.

``rubexp.signal`` knows arrays and sample rates only, not files, rigs or products.
"""

from rubexp.signal.filters import bandpass_zero_phase, highpass_zero_phase, lowpass_zero_phase

__all__ = ["lowpass_zero_phase", "highpass_zero_phase", "bandpass_zero_phase"]

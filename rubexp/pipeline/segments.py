"""Long records in segments: consecutive cores of at most ``segment_s``, read as padded slices.

A record whose analysed part (after ``settle_s``) is longer than ``segment_s`` is split into
``k = ceil(N / segment_s)`` consecutive cores of equal length. Each core is read as a slice of
the record (:meth:`rubexp.record.Record.slice`: only those samples, where the layout allows)
padded on either side, where the record allows, so that everything the analysis of the slice
lets settle at the slice's ends lies in the padding and every sample of the core is analysed
as in the middle of a long record:

* the stator integration's residual path: three periods of its high-pass, which is
  ``max(residual_highpass_fraction * lowest speed, 0.2 Hz, 13 / slice length)``
  (:mod:`rubexp.pipeline.products.stator`);
* the share ``edge_trim_fraction`` of the slice that stator quantities leave out at each end
  (:mod:`rubexp.pipeline.products.window`);
* the gear's speed, measured over whole revolutions: two revolutions;
* a ramp's integration blocks, padded by half a window; the matching digital low-pass (its
  response has died out within 0.1 s at any ``lowpass_hz`` a rig may have).

A steady core is one window; a ramp's windows (``window_s`` every ``window_step_s`` on the
record's own grid) belong to the core they start in, so a slice reaches one window further at
its end. Peak memory is that of one slice, whatever the record's length.

The padding depends on the speed, which is known only once the slice is read: it is guessed
(the previous segment's lowest speed; for the first, the nominal speed less its tolerance, else
the widest padding the high-pass's 0.2 Hz floor can need), checked against what the slice's
analysis needed, and when it was short the segment is analysed again with that (at most
:data:`MAX_ATTEMPTS` times in all; then it is kept as it is, and a window whose stator
stretch could not settle says so, ``flag_stator_unsettled``).
"""

from __future__ import annotations

import math

from rubexp.pipeline.settings import ProcessSettings

__all__ = ["segment_cores", "pad_samples", "needed_pad", "MAX_ATTEMPTS", "HIGHPASS_FLOOR_HZ",
           "LOWPASS_SETTLE_S"]

#: Analyses of one segment at most (the first with the guessed padding).
MAX_ATTEMPTS = 3
#: The residual path's high-pass never goes below this (:mod:`~.products.stator`).
HIGHPASS_FLOOR_HZ = 0.2
#: What the matching digital low-pass needs at each end of a slice to settle (s).
LOWPASS_SETTLE_S = 0.1
#: Revolutions of padding for the gear's speed at the slice's ends.
_SPEED_REVOLUTIONS = 2.0


def segment_cores(n_samples: int, sample_rate_hz: float, settings: ProcessSettings
                  ) -> tuple[tuple[int, int], ...] | None:
    """The cores ``(start, stop)`` (record samples) of a long record, or None when the
    record (after ``settle_s``) is no longer than ``segment_s`` and is analysed whole."""
    i0 = min(int(round(settings.settle_s * sample_rate_hz)), n_samples - 1)
    longest = max(int(round(settings.segment_s * sample_rate_hz)), 1)
    span = n_samples - i0
    if span <= longest:
        return None
    k = math.ceil(span / longest)
    edges = [i0 + (j * span) // k for j in range(k + 1)]  # lengths differ by one at most
    return tuple(zip(edges[:-1], edges[1:], strict=True))


def _speed_floor_hz(settings: ProcessSettings) -> float:
    # below this speed the residual high-pass sits at its floor: the widest padding
    return HIGHPASS_FLOOR_HZ / settings.residual_highpass_fraction


def needed_pad(sample_rate_hz: float, slice_samples: int, settings: ProcessSettings,
               lowest_speed_hz: float | None, settling_samples: int = 0) -> int:
    """Samples of padding one end of a slice of ``slice_samples`` needs (see the module).

    ``settling_samples`` is the residual path's settling at that end, as the slice's stator
    integration found it (0 when no stator was integrated: then it is estimated from the
    speed).
    """
    fs = sample_rate_hz
    speed = max(lowest_speed_hz or 0.0, 1e-9)
    if lowest_speed_hz is None:
        speed = _speed_floor_hz(settings)
    hp = max(settings.residual_highpass_fraction * speed, HIGHPASS_FLOOR_HZ,
             13.0 * fs / max(slice_samples, 1))
    settling = max(int(math.ceil(3.0 * fs / hp)), int(settling_samples))
    return max(settling, int(settings.edge_trim_fraction * slice_samples) + 1,
               int(math.ceil(_SPEED_REVOLUTIONS * fs / speed)),
               int(round(0.5 * settings.window_s * fs)), int(math.ceil(LOWPASS_SETTLE_S * fs)))


def pad_samples(sample_rate_hz: float, core_samples: int, settings: ProcessSettings,
                lowest_speed_hz: float | None) -> int:
    """The padding to read at each end of a core of ``core_samples`` for a speed no lower
    than ``lowest_speed_hz`` (None: unknown, the widest the high-pass floor can need).

    The slice's length enters its own high-pass (and its edge trim), so the padding is the
    fixed point of :func:`needed_pad` over the slice it makes (a few steps: each changes the
    slice by less than half of the step before).
    """
    tail = int(round(settings.window_s * sample_rate_hz))  # a ramp's last window
    pad = 0
    for _ in range(16):
        need = needed_pad(sample_rate_hz, core_samples + 2 * pad + tail, settings,
                          lowest_speed_hz)
        if need <= pad:
            break
        pad = need
    return pad

"""Truth labels from the simulated contact state: local whirl frequency and rub regime.

Labelling rule (per sample, over a centred window of ``window_s``, truncated at the ends):

- ``whirl_hz``: slope of the unwrapped angle of the relative orbit ``d = z_r - z_s`` across
  the window, ``(theta(t + W/2) - theta(t - W/2)) / (2 pi W)``; signed, negative backward.
- contact fraction ``c``: share of samples in contact (``N > 0``) in the window.
- ``c == 0`` -> ``no_rub``; ``0 < c < CONTINUOUS_FRACTION`` -> ``partial_rub``;
  otherwise continuous contact: ``whirl_hz >= 0`` -> ``forward_whirl``; backward with the mean
  ``|v_slip|`` below ``ROLLING_SLIP_RATIO * a Omega`` -> ``backward_rolling``, else
  ``backward_slipping``.

The default window, 0.25 s, holds 2.5 periods of a 10 Hz whirl and more of the faster whirls
met in rub (rolling at -aOmega/C is 3x the spin speed on the paper's rigs).
"""

from __future__ import annotations

import numpy as np

from rubexp.record import REGIMES

__all__ = ["CONTINUOUS_FRACTION", "ROLLING_SLIP_RATIO", "DEFAULT_WINDOW_S", "whirl_frequency_hz",
           "label_regimes"]

#: Contact fraction in the window from which contact counts as continuous (full rub).
CONTINUOUS_FRACTION = 0.99
#: Mean |slip velocity| / (a Omega) below which backward full rub counts as rolling.
ROLLING_SLIP_RATIO = 0.01
#: Default labelling window (s).
DEFAULT_WINDOW_S = 0.25

_CODE = {name: i for i, name in enumerate(REGIMES)}


def _half_window(n: int, sample_rate_hz: float, window_s: float) -> int:
    return max(1, min(int(round(0.5 * window_s * sample_rate_hz)), max(n - 1, 1)))


def _window_mean(x: np.ndarray, half: int) -> np.ndarray:
    """Mean of ``x`` over ``[k - half, k + half]``, truncated at the ends."""
    n = x.shape[0]
    c = np.concatenate(([0.0], np.cumsum(x, dtype=float)))
    k = np.arange(n)
    lo = np.clip(k - half, 0, n)
    hi = np.clip(k + half + 1, 0, n)
    return (c[hi] - c[lo]) / (hi - lo)


def whirl_frequency_hz(relative_m: np.ndarray, sample_rate_hz: float,
                       window_s: float = DEFAULT_WINDOW_S) -> np.ndarray:
    """Local whirl frequency (Hz, signed) of the orbit ``relative_m`` over a centred window."""
    n = relative_m.shape[0]
    if n < 2:
        return np.zeros(n)
    theta = np.unwrap(np.angle(relative_m))
    half = _half_window(n, sample_rate_hz, window_s)
    k = np.arange(n)
    lo = np.clip(k - half, 0, n - 1)
    hi = np.clip(k + half, 0, n - 1)
    return (theta[hi] - theta[lo]) * sample_rate_hz / (2 * np.pi * (hi - lo))


def label_regimes(relative_m: np.ndarray, in_contact: np.ndarray, slip_velocity_m_s: np.ndarray,
                  surface_speed_m_s: np.ndarray, sample_rate_hz: float,
                  window_s: float = DEFAULT_WINDOW_S) -> tuple[np.ndarray, np.ndarray]:
    """Regime codes (int8 into :data:`rubexp.record.REGIMES`) and ``whirl_hz`` per sample.

    Parameters
    ----------
    relative_m : complex ndarray
        Relative orbit ``z_r - z_s`` (m).
    in_contact : bool ndarray
    slip_velocity_m_s : ndarray
        ``a Omega + Im(conj(n) d')`` (m/s).
    surface_speed_m_s : ndarray
        ``a Omega`` (m/s).
    sample_rate_hz, window_s : float
        Sample rate and labelling window (see the module notes for the rule).
    """
    n = relative_m.shape[0]
    whirl = whirl_frequency_hz(relative_m, sample_rate_hz, window_s)
    half = _half_window(n, sample_rate_hz, window_s)
    frac = _window_mean(in_contact.astype(float), half)
    slip = _window_mean(np.abs(slip_velocity_m_s), half)
    surface = _window_mean(np.abs(surface_speed_m_s), half)
    regime = np.full(n, _CODE["partial_rub"], dtype=np.int8)
    regime[frac <= 0.0] = _CODE["no_rub"]
    full = frac >= CONTINUOUS_FRACTION
    regime[full & (whirl >= 0)] = _CODE["forward_whirl"]
    backward = full & (whirl < 0)
    rolling = slip < ROLLING_SLIP_RATIO * surface
    regime[backward & rolling] = _CODE["backward_rolling"]
    regime[backward & ~rolling] = _CODE["backward_slipping"]
    return regime, whirl

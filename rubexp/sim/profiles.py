"""Rotor-speed profiles: steady, linear ramp (run-up or coast-down) and piecewise-linear.

A profile is a list of knots ``(t_k, f_k)``: the speed is linear between knots and constant
outside them. The shaft angle is ``2 pi`` times the integral of the speed from ``t = 0``, which
is exact (quadratic in time) on each piecewise-linear segment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rubexp._validate import SettingsError, check_number

__all__ = ["SpeedProfile"]


@dataclass(frozen=True)
class SpeedProfile:
    """Rotor spin speed against time, piecewise linear between knots, constant outside.

    Build with :meth:`steady`, :meth:`ramp` or :meth:`piecewise` rather than directly.

    Parameters
    ----------
    times_s : tuple of float
        Knot times, strictly increasing.
    speeds_hz : tuple of float
        Non-negative spin speeds at the knots, in Hz (revolutions per second).
    """

    times_s: tuple[float, ...]
    speeds_hz: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.times_s) != len(self.speeds_hz) or len(self.times_s) == 0:
            raise SettingsError(
                f"{len(self.times_s)} times and {len(self.speeds_hz)} speeds",
                field="speed profile", expected="equally many, at least one knot")
        for k, (t, f) in enumerate(zip(self.times_s, self.speeds_hz, strict=True)):
            check_number(t, f"speed profile times_s[{k}]", error=SettingsError)
            check_number(f, f"speed profile speeds_hz[{k}]", error=SettingsError,
                         nonnegative=True)
        if any(b <= a for a, b in zip(self.times_s[:-1], self.times_s[1:], strict=True)):
            raise SettingsError("knot times not strictly increasing",
                                field="speed profile times_s")
        object.__setattr__(self, "times_s", tuple(float(t) for t in self.times_s))
        object.__setattr__(self, "speeds_hz", tuple(float(f) for f in self.speeds_hz))

    # --- constructors ----------------------------------------------------------------
    @classmethod
    def steady(cls, speed_hz: float) -> SpeedProfile:
        """A constant speed ``speed_hz``."""
        return cls((0.0,), (check_number(speed_hz, "speed_hz", error=SettingsError,
                                          nonnegative=True),))

    @classmethod
    def ramp(cls, start_hz: float, stop_hz: float, duration_s: float,
             t0_s: float = 0.0) -> SpeedProfile:
        """A linear run-up (``stop_hz > start_hz``) or coast-down from ``t0_s``.

        The speed is ``start_hz`` before ``t0_s`` and ``stop_hz`` after ``t0_s + duration_s``.
        """
        d = check_number(duration_s, "duration_s", error=SettingsError, positive=True)
        t0 = check_number(t0_s, "t0_s", error=SettingsError)
        return cls((t0, t0 + d), (start_hz, stop_hz))

    @classmethod
    def piecewise(cls, times_s: Any, speeds_hz: Any) -> SpeedProfile:
        """Linear between the knots ``(times_s[k], speeds_hz[k])``, constant outside."""
        t = np.atleast_1d(np.asarray(times_s, dtype=float))
        f = np.atleast_1d(np.asarray(speeds_hz, dtype=float))
        if t.ndim != 1 or f.ndim != 1:
            raise SettingsError("knots must be 1-D sequences", field="speed profile")
        return cls(tuple(t.tolist()), tuple(f.tolist()))

    # --- evaluation ------------------------------------------------------------------
    @property
    def knots(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Knot arrays ``(times_s, speeds_hz, revolutions)``; ``revolutions`` is the integral
        of the speed from the first knot to each knot (for the integrator kernel)."""
        t = np.asarray(self.times_s)
        f = np.asarray(self.speeds_hz)
        rev = np.concatenate(([0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))))
        return t, f, rev

    def speed_hz(self, t_s: Any) -> np.ndarray:
        """Spin speed in Hz at times ``t_s`` (vectorised)."""
        t, f, _ = self.knots
        return np.interp(np.asarray(t_s, dtype=float), t, f)

    def _revolutions_from_first_knot(self, t_s: np.ndarray) -> np.ndarray:
        t, f, rev = self.knots
        tt = np.asarray(t_s, dtype=float)
        j = np.clip(np.searchsorted(t, tt, side="right") - 1, 0, len(t) - 1)
        dt = tt - t[j]
        slope = np.zeros_like(f)
        if len(t) > 1:
            slope[:-1] = np.diff(f) / np.diff(t)
        # before the first knot and after the last the speed is constant (slope 0)
        s = np.where((tt < t[0]) | (j == len(t) - 1), 0.0, slope[j])
        return rev[j] + f[j] * dt + 0.5 * s * dt**2

    def angle_rad(self, t_s: Any) -> np.ndarray:
        """Shaft angle ``2 pi * integral_0^t speed`` in rad at times ``t_s`` (vectorised)."""
        tt = np.asarray(t_s, dtype=float)
        r = self._revolutions_from_first_knot(tt) - self._revolutions_from_first_knot(
            np.asarray(0.0))
        return 2 * math.pi * r

    @property
    def max_speed_hz(self) -> float:
        """Highest speed of the profile."""
        return max(self.speeds_hz)

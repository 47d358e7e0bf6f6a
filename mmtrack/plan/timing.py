"""Time laws ``t ↦ (s, ṡ, s̈)`` along the geometric path: TOPP-RA's, and its jerk-limited
smoothing.

TOPP-RA's time-optimal law (:class:`Timing`) has piecewise-constant ``s̈``: the path
acceleration switches between its bounds from one gridpoint to the next, so the base
acceleration swings by 2 m/s² within a control period. :class:`SmoothedTiming` averages the
path position over a sliding window ``T`` (a causal box filter),

    s_T(t) = (1/T) ∫_{t−T}^{t} s(τ) dτ,   ṡ_T(t) = (s(t) − s(t−T)) / T,
    s̈_T(t) = (ṡ(t) − ṡ(t−T)) / T,         s⃛_T(t) = (s̈(t) − s̈(t−T)) / T,

with ``s`` held at 0 before the start and at the path's end after it. It keeps the path
(only the time law changes), starts and ends at rest with zero acceleration, never moves
faster or accelerates harder than the average of the law it filters, bounds the jerk by
``(s̈_max − s̈_min) / T`` and costs exactly ``T`` of duration, whatever the plan's length.
"""

from __future__ import annotations

import functools
from typing import Protocol

import numpy as np


class TimeLaw(Protocol):
    """A monotone time law along the path, at rest at both ends."""

    @property
    def duration(self) -> float:
        """Time [s] from the start to the end of the path (at rest from then on)."""
        ...

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(s, ṡ, s̈)`` at times ``t`` [s]; before 0 at the start, after the end at the
        path's end, at rest."""
        ...

    def time_at(self, s: np.ndarray | float) -> np.ndarray:
        """The first time [s] the law reaches path position ``s``."""
        ...


class Timing:
    """Piecewise-constant s̈ between gridpoints ``s`` with path speeds ``sd`` there."""

    def __init__(self, s: np.ndarray, sd: np.ndarray) -> None:
        ds = np.diff(s)
        self.s, self.sd = s, sd
        self.sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2 * ds)
        dt = 2 * ds / np.maximum(sd[1:] + sd[:-1], 1e-12)
        self.t = np.concatenate(([0.0], np.cumsum(dt)))
        # ∫ s dt at the gridpoints (for the smoothing's sliding mean)
        segment = s[:-1] * dt + sd[:-1] * dt**2 / 2 + self.sdd * dt**3 / 6
        self.integral = np.concatenate(([0.0], np.cumsum(segment)))

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def _segment(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.sdd.size - 1)
        return k, np.clip(t, 0.0, self.duration) - self.t[k]

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k, tau = self._segment(t)
        moving = (t >= 0.0) & (t < self.duration)
        sdd = np.where(moving, self.sdd[k], 0.0)
        s = self.s[k] + self.sd[k] * tau + 0.5 * self.sdd[k] * tau**2
        return s, np.where(moving, self.sd[k] + sdd * tau, 0.0), sdd

    def integral_at(self, t: np.ndarray) -> np.ndarray:
        """``∫_0^t s dτ`` [s·(path unit)], with ``s`` held at the end after the duration."""
        k, tau = self._segment(t)
        inside = self.integral[k] + (
            self.s[k] * tau + self.sd[k] * tau**2 / 2 + self.sdd[k] * tau**3 / 6
        )
        after = self.s[-1] * np.maximum(t - self.duration, 0.0)
        return np.where(t <= 0.0, 0.0, inside + after)

    def time_at(self, s: np.ndarray | float) -> np.ndarray:
        return np.asarray(np.interp(s, self.s, self.t))


class SmoothedTiming:
    """``law`` averaged over a sliding window of ``window`` [s] (see the module docstring)."""

    def __init__(self, law: Timing, window: float) -> None:
        if window <= 0.0:
            raise ValueError("the smoothing window must be positive")
        self.law, self.window = law, window

    @property
    def duration(self) -> float:
        return self.law.duration + self.window

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T = self.window
        s, sd, _ = self.law.at(t)
        s_past, sd_past, _ = self.law.at(t - T)
        mean = (self.law.integral_at(t) - self.law.integral_at(t - T)) / T
        return mean, (s - s_past) / T, (sd - sd_past) / T

    @functools.cached_property
    def _table(self) -> tuple[np.ndarray, np.ndarray]:
        return inverse_table(self)

    def time_at(self, s: np.ndarray | float) -> np.ndarray:
        return np.asarray(np.interp(s, *self._table))


def inverse_table(law: TimeLaw) -> tuple[np.ndarray, np.ndarray]:
    """``(s, t)`` of ``law`` at 1 kHz: a monotone law inverts by interpolation
    (``time_at``)."""
    t = np.linspace(0.0, law.duration, max(int(np.ceil(law.duration * 1e3)) + 1, 2))
    return law.at(t)[0], t

"""Retiming the detour from the moving state: the plan's own time law, slowed down smoothly
where the detour bends.

On the replanned span the reference keeps its time law as a function of the *old* time
``w``: the new path position is ``S(w(t))``, with ``S`` the path positions of the old
samples over their times (a C² spline). The old time runs slower where the detour needs
it, ``dw/dt = 1 − α g(w)``, with ``g`` a sum of smooth bumps in old time (0 → 1 → 0,
:func:`mmtrack.replan.detour.smoothstep`): one over the ramp-in, one over the ramp-out. At
the splice ``g = g' = 0``, so the moving state (speed, acceleration, jerk) is kept; after
the last bump the motion is the old one shifted by the time lost,
``∫ (1 / (1 − α g) − 1) dw``. The replanner picks the least ``α`` for which every limit
holds on the dense check (:mod:`.splice`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from mmtrack.replan.detour import smoothstep

GRID = 2000.0  # Hz, the old-time grid the warp is integrated on


@dataclass(frozen=True)
class Bump:
    """A bump in old time [s]: rises over ``start … full``, 1 until ``until``, gone at ``end``."""

    start: float
    full: float
    until: float
    end: float

    def __call__(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``g, dg/dw`` at old times ``w``."""
        rise, fall = self.full - self.start, self.end - self.until
        up, up1, _ = smoothstep((w - self.start) / rise)
        down, down1, _ = smoothstep((w - self.until) / fall)
        return up - down, up1 / rise - down1 / fall


class Slowdown:
    """``w(t)`` on a span starting at ``t = w = 0``: ``alpha`` the fraction of speed lost
    at the bumps' tops, over the old times ``0 … horizon`` [s] (the bumps end before)."""

    def __init__(self, alpha: float, bumps: tuple[Bump, ...], horizon: float) -> None:
        self.alpha, self.bumps, self.horizon = alpha, bumps, horizon
        self._w = np.linspace(0.0, horizon, max(int(horizon * GRID), 2) + 1)
        rate = 1.0 / (1.0 - alpha * self.g(self._w)[0])  # dt/dw
        steps = 0.5 * (rate[1:] + rate[:-1]) * np.diff(self._w)
        self._t = np.concatenate(([0.0], np.cumsum(steps)))
        self._T = CubicHermiteSpline(self._w, self._t, rate)  # t(w), its slope exact

    def g(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The bumps' sum, at most 1 (``1 − ∏(1 − g_i)``), and its derivative in ``w``."""
        rest, slope = np.ones_like(w), np.zeros_like(w)
        for bump in self.bumps:
            g, g1 = bump(w)
            slope = slope * (1.0 - g) + rest * g1
            rest = rest * (1.0 - g)
        return 1.0 - rest, slope

    @property
    def lost(self) -> float:
        """Time lost against the old law once the slowdown is over [s]."""
        return float(self._t[-1] - self._w[-1])

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``w, ẇ, ẅ`` at new times ``t`` [s] (past the grid, the old law shifted)."""
        inside = t <= self._t[-1]
        w = np.where(inside, np.interp(t, self._t, self._w), t - self.lost)
        for _ in range(2):  # Newton on t(w) = t: w consistent with its rates below
            w = np.where(inside, w - (self._T(w) - t) * (1.0 - self.alpha * self.g(w)[0]), w)
        g, g1 = self.g(w)
        wd = 1.0 - self.alpha * g
        return w, wd, -self.alpha * g1 * wd

    def inverse(self, w: np.ndarray) -> np.ndarray:
        """New times [s] of old times ``w``."""
        return np.where(w <= self._w[-1], np.interp(w, self._w, self._t), w + self.lost)


class WarpedLaw:
    """The span's time law (:class:`mmtrack.plan.timing.TimeLaw`): path position
    ``S(w(t))`` from the old samples' times ``old_t`` [s, from 0] and path positions ``s``."""

    def __init__(self, old_t: np.ndarray, s: np.ndarray, slowdown: Slowdown) -> None:
        self.S = CubicSpline(old_t, s)
        self.slowdown = slowdown
        self._duration = float(old_t[-1]) + slowdown.lost

    @property
    def duration(self) -> float:
        return self._duration

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w, wd, wdd = self.slowdown(t)
        S1 = self.S(w, 1)
        return self.S(w), S1 * wd, self.S(w, 2) * wd**2 + S1 * wdd

    @functools.cached_property
    def _table(self) -> tuple[np.ndarray, np.ndarray]:
        t = np.linspace(0.0, self.duration, max(int(np.ceil(self.duration * 1e3)) + 1, 2))
        return self.at(t)[0], t

    def time_at(self, s: np.ndarray | float) -> np.ndarray:
        return np.asarray(np.interp(s, *self._table))

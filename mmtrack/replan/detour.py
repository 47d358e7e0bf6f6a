"""The detour's geometry: the base path offset sideways, ramped in and out smoothly.

The offset ``d(σ)`` along the arc length ``σ`` [m] of the base path rises from 0 to
``side · offset`` over the ramp-in, holds, and falls back over the ramp-out. Each ramp is
the C³ smoothstep ``p(x) = 35x⁴ − 84x⁵ + 70x⁶ − 20x⁷``, so the base heading, the curvature
and its rate along the path are continuous (the base's ω, ω̇ and ω̈ then are, for a smooth
time law). A point of the base path moves by ``d n`` (``n`` the path's left normal); the
heading turns by ``atan2(d', 1 − κ d)`` (``κ`` the old path's curvature).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# peaks of |p'|, |p''| and |p'''| on [0, 1]: ramp slope, curvature and its rate per offset
SLOPE_PEAK, CURVATURE_PEAK, CURVATURE_RATE_PEAK = 35.0 / 16.0, 7.5132, 52.5


def smoothstep(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``p, p', p''`` of the C³ smoothstep at ``x`` (clipped to [0, 1])."""
    x = np.clip(x, 0.0, 1.0)
    x2, x3 = x * x, x * x * x
    p = x3 * x * (35.0 - 84.0 * x + 70.0 * x2 - 20.0 * x3)
    d1 = x3 * (140.0 - 420.0 * x + 420.0 * x2 - 140.0 * x3)
    d2 = x2 * (420.0 - 1680.0 * x + 2100.0 * x2 - 840.0 * x3)
    return p, d1, d2


@dataclass(frozen=True)
class Offset:
    """A lateral offset of ``side`` (+1 left, −1 right) × ``size`` [m], ramped in over
    ``ramp_in`` and out over ``ramp_out`` (arc lengths [m] from the splice)."""

    side: int
    size: float
    ramp_in: tuple[float, float]
    ramp_out: tuple[float, float]

    def __call__(self, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The signed offset ``d`` [m] and its slope ``d'`` along ``sigma``."""
        (a0, a1), (b0, b1) = self.ramp_in, self.ramp_out
        up, up1, _ = smoothstep((sigma - a0) / (a1 - a0))
        down, down1, _ = smoothstep((sigma - b0) / (b1 - b0))
        scale = self.side * self.size
        return scale * (up - down), scale * (up1 / (a1 - a0) - down1 / (b1 - b0))

    @property
    def end(self) -> float:
        return self.ramp_out[1]


def ramp_length(size: float, speed: float, omega_max: float, omega_dot_max: float) -> float:
    """The shortest ramp [m] for an offset of ``size`` [m] driven at ``speed`` [m/s] whose
    turn rate and its rate stay within 80 % of ``omega_max`` [rad/s] and ``omega_dot_max``
    [rad/s²] (the slowdown of :mod:`.warp` takes care of the rest)."""
    by_rate = math.sqrt(CURVATURE_PEAK * size * speed / (0.8 * omega_max))
    by_acceleration = (CURVATURE_RATE_PEAK * size * speed**2 / (0.8 * omega_dot_max)) ** (1 / 3)
    return max(by_rate, by_acceleration, 3.0 * SLOPE_PEAK * size)  # heading ≤ ~18°


def deform(base: np.ndarray, kappa: np.ndarray, sigma: np.ndarray, offset: Offset) -> np.ndarray:
    """The base poses (K, 3) moved by ``offset`` at arc lengths ``sigma`` (K,), on a path of
    curvature ``kappa`` (K,) [1/m]."""
    d, slope = offset(sigma)
    theta = base[:, 2]
    moved = base.copy()
    moved[:, 0] -= d * np.sin(theta)
    moved[:, 1] += d * np.cos(theta)
    moved[:, 2] += np.arctan2(slope, 1.0 - kappa * d)
    return moved

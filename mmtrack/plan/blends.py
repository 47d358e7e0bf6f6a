"""Quintic Hermite blends on ``u ∈ [0, 1]``: each basis function carries one end value,
slope or curvature and is zero in the others, so a joint-space move can join a Cartesian
phase with its position, velocity and curvature (C2)."""

from __future__ import annotations

import numpy as np


def smoothstep(u: np.ndarray | float) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (10 - 15 * u + 6 * u * u)  # quintic: zero velocity and acceleration at ends


def starts_curved(u: np.ndarray) -> np.ndarray:
    """Quintic Hermite basis of a unit start curvature (value and slope zero at both ends,
    curvature zero at the end)."""
    u = np.clip(u, 0.0, 1.0)
    return (u**2 - 3 * u**3 + 3 * u**4 - u**5) / 2


def ends_curved(u: np.ndarray) -> np.ndarray:
    """Quintic Hermite basis of a unit end curvature."""
    u = np.clip(u, 0.0, 1.0)
    return (u**3 - 2 * u**4 + u**5) / 2


def starts_with(u: np.ndarray) -> np.ndarray:
    """Quintic Hermite basis of a unit start velocity (zero at both ends, as is its slope at
    the end and its curvature at both ends)."""
    u = np.clip(u, 0.0, 1.0)
    return u - 6 * u**3 + 8 * u**4 - 3 * u**5


def ends_with(u: np.ndarray) -> np.ndarray:
    """Quintic Hermite basis of a unit end velocity."""
    u = np.clip(u, 0.0, 1.0)
    return -4 * u**3 + 7 * u**4 - 3 * u**5

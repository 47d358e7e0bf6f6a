"""The smooth geometric path through a plan, parametrized by chord length.

The path interpolates the stacked coordinates ``(x, y, θ, q)`` with a C²
cubic spline over the chord length ``s`` of the plan rows, measured in the
weighted space ``(x, y, w θ, w q)`` with ``w = angle_weight`` [m/rad]. A small
weight makes ``s`` close to the base arc length when the base drives (so
``v ≈ ṡ`` and the base rates stay smooth along the path), while the parameter
still advances where only the arm or the heading moves. The base twist along the path follows from the unicycle model:
for a path speed ``ṡ``, ``v = p(s) ṡ`` with ``p = x' cos θ + y' sin θ`` and
``ω = θ'(s) ṡ``; the sideways component ``-x' sin θ + y' cos θ`` must vanish
(checked by :func:`lateral_ratio`) and is dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from mmtrack.model.trajectory import Plan


def chord_length(points: np.ndarray) -> np.ndarray:
    """Cumulative chord length of the rows of ``points`` (starts at 0)."""
    return np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))))


class PlanPath:
    """C² spline ``s ↦ (x, y, θ, q)`` through the rows of a plan.

    Parameters
    ----------
    plan
        The validated plan; ``s`` at its rows is :attr:`row_s`.
    angle_weight
        Length [m] that one radian of heading or joint motion counts for.
    """

    def __init__(self, plan: Plan, angle_weight: float = 0.05) -> None:
        points = np.column_stack((plan.base, plan.q))
        weights = np.concatenate(([1.0, 1.0], np.full(points.shape[1] - 2, angle_weight)))
        self.row_s = chord_length(points * weights)
        self.spline = CubicSpline(self.row_s, points, bc_type="not-a-knot", axis=0)
        self.length = float(self.row_s[-1])
        self.n_arm = plan.q.shape[1]

    def __call__(self, s: np.ndarray, order: int = 0) -> np.ndarray:
        return self.spline(np.clip(s, 0.0, self.length), order)

    def row_at(self, s: np.ndarray) -> np.ndarray:
        """Index of the plan row whose segment contains ``s``."""
        return np.clip(np.searchsorted(self.row_s, s, side="right") - 1, 0, len(self.row_s) - 1)


@dataclass(frozen=True)
class PathRates:
    """Path derivatives of the generalized (pinocchio tangent) coordinates at ``s``.

    ``u`` (K, 3 + n): generalized velocity per unit ``ṡ``, base part ``(p, 0, θ')``;
    ``du`` (K, 3 + n): its derivative along ``s``, so the generalized acceleration
    is ``u s̈ + du ṡ²``. ``pose`` (K, 3) and ``q`` (K, n) are the positions.
    """

    pose: np.ndarray
    q: np.ndarray
    u: np.ndarray
    du: np.ndarray
    lateral: np.ndarray


def path_rates(path: PlanPath, s: np.ndarray) -> PathRates:
    """Evaluate :class:`PathRates` at path positions ``s`` (K,)."""
    c0, c1, c2 = path(s, 0), path(s, 1), path(s, 2)
    theta = c0[:, 2]
    c, sn = np.cos(theta), np.sin(theta)
    dx, dy, dth = c1[:, 0], c1[:, 1], c1[:, 2]
    ddx, ddy, ddth = c2[:, 0], c2[:, 1], c2[:, 2]
    p = c * dx + sn * dy
    lateral = -sn * dx + c * dy
    dp = c * ddx + sn * ddy + dth * lateral
    zeros = np.zeros_like(p)
    u = np.column_stack((p, zeros, dth, c1[:, 3:]))
    du = np.column_stack((dp, zeros, ddth, c2[:, 3:]))
    return PathRates(c0[:, :3], c0[:, 3:], u, du, lateral)


def lateral_ratio(rates: PathRates) -> np.ndarray:
    """Sideways over total base speed along the path (0 for an exact unicycle path).

    Where the base hardly moves along the path (below 1 mm per unit ``s``) the
    ratio is reported as 0: heading changes there are in-place turns.
    """
    speed = np.hypot(rates.u[:, 0], rates.lateral)
    return np.where(speed > 1e-3, np.abs(rates.lateral) / np.maximum(speed, 1e-3), 0.0)

"""The tool-speed limit as soft linear rows on the predicted joint speeds.

The flange speed relative to the arm base is ``‖w‖`` with ``w = J(q) q̇`` (``J`` the
linear rows of the arm's flange Jacobian, world-aligned). About a state ``(q̂, q̂̇)`` with
``ŵ = J(q̂) q̂̇`` and direction ``n = ŵ / ‖ŵ‖`` the limit is, to first order in ``q̇``
(``J`` frozen at ``q̂``),

    nᵀ J(q̂) (q̄̇ + δq̇) ≤ s_max (1 − margin)   ⇔   −nᵀ J(q̂) δq̇ ≥ nᵀ J(q̂) q̄̇ − s_max (1 − margin),

the supporting half-space of the speed ball in the direction the tool moves (``q̄̇`` the
reference, ``δq̇`` the deviation the QP decides). Near the reference the rows are taken
about the reference and built once; while an obstacle is near the horizon the motion
leaves the reference, and they are taken about the last prediction. Rows exist only where the tool
uses at least ``screen`` of its limit.
"""

from __future__ import annotations

import numpy as np

from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout


class ToolSpeedRows:
    """Tool-speed rows along a reference ``X`` (K, nx): coefficients on ``δx``, lower bounds."""

    def __init__(self, robot: RobotModel, X: np.ndarray, margin: float, screen: float) -> None:
        self.robot, self.X, self.layout = robot, X, StateLayout(robot.n_arm)
        self.limit = robot.limits.tool_speed * (1.0 - margin)
        self.screen = screen * robot.limits.tool_speed
        self.coeff, self.lower = self._rows(X, X[:, self.layout.qd])
        self._samples = np.flatnonzero(np.isfinite(self.lower))  # those with a row

    def _rows(self, about: np.ndarray, qd_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows about the states ``about`` (m, nx) for reference joint speeds ``qd_ref``;
        lower bound −inf where the tool is slow (no row)."""
        L = self.layout
        coeff, lower = np.zeros((len(about), L.nx)), np.full(len(about), -np.inf)
        J = self.robot.arm.jacobians(about[:, L.q])  # in the mount frame: the rows are
        w = (J * about[:, None, L.qd]).sum(axis=2)  # invariant to the base's heading
        speed = np.sqrt((w * w).sum(axis=1))
        rows = np.flatnonzero((speed > 0.0) & (speed >= self.screen))  # at rest: no direction
        qd_coeff = coeff[:, L.qd]  # a view: −(w/|w|)ᵀ J on the joint speeds
        qd_coeff[rows] = -((w[rows] / speed[rows, None])[:, :, None] * J[rows]).sum(axis=1)
        lower[rows] = -(qd_coeff[rows] * qd_ref[rows]).sum(axis=1) - self.limit
        return coeff, lower

    def rows(
        self, stages: np.ndarray, dX_guess: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(stage i, coefficient, lower)`` on ``δx_{i+1}`` at the consecutive reference
        samples ``stages``, about the reference, or about ``X[stages] + dX_guess`` (N, nx)
        when given."""
        if dX_guess is None:  # consecutive stages: the samples with a row between them
            first, last = np.searchsorted(self._samples, (stages[0], stages[-1] + 1))
            samples = self._samples[first:last]
            return samples - stages[0], self.coeff[samples], self.lower[samples]
        about = self.X[stages] + dX_guess
        coeff, lower = self._rows(about, self.X[stages][:, self.layout.qd])
        i = np.flatnonzero(np.isfinite(lower))
        return i, coeff[i], lower[i]

"""Limit usage at the plant's own rate: a limit crossed between two control samples counts.

The plant integrates each control period in ``P`` RK4 substeps (1 kHz by default). Each
substep starts at a state ``x`` with a rate ``ẋ = f(x, u)`` the integrator computes anyway;
from those the usage of every limit (:func:`mmtrack.model.limits.usage_series`) is
evaluated and the peak of each control period kept: joint positions, speeds and
accelerations (``q̈`` from the dynamics), torques and base accelerations (the held input),
base twist and wheel speeds (the measured twist, not the commanded one) and the tool speed
(flange speed relative to the arm base). Memory is bounded: substeps are reduced to
per-period peaks every ``chunk`` periods, so a 660 s plan keeps ``K × limits`` numbers.
"""

from __future__ import annotations

import numpy as np

from mmtrack.model.limits import MotionSamples, WindowLimits, usage_series
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout


class PlantRateUsage:
    """Per-control-period peak usage of every limit, from the plant's substep states."""

    def __init__(self, robot: RobotModel, periods: int, chunk: int = 50) -> None:
        self.robot, self.layout = robot, StateLayout(robot.n_arm)
        self.names: list[str] = []
        self.peaks = np.zeros((periods, 0))
        self._periods, self._chunk = periods, chunk
        self._pending: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []

    def grow(self, periods: int) -> None:
        """Room for ``periods`` control periods."""
        if periods > self._periods:
            if self.names:
                self.peaks = np.vstack(
                    (self.peaks, np.zeros((periods - self._periods, len(self.names))))
                )
            self._periods = periods

    def record(self, k: int, states: np.ndarray, rates: np.ndarray, u: np.ndarray) -> None:
        """Period ``k``: substep start ``states`` (P, nx), their ``rates`` ẋ and the held ``u``
        (the last sample, which starts no period, is recorded as one state)."""
        self._pending.append((k, states, rates, u))
        if len(self._pending) >= self._chunk:
            self._flush()

    def finish(self) -> tuple[list[str], np.ndarray]:
        """Limit names and the (K, limits) peak usage per period (0 where not recorded)."""
        self._flush()
        return self.names, self.peaks

    def _flush(self) -> None:
        if not self._pending:
            return
        L, robot = self.layout, self.robot
        rows = [k for k, _, _, _ in self._pending]
        counts = [len(s) for _, s, _, _ in self._pending]
        starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
        X = np.concatenate([s for _, s, _, _ in self._pending])
        Xdot = np.concatenate([r for _, _, r, _ in self._pending])
        U = np.repeat(np.array([u for _, _, _, u in self._pending]), counts, axis=0)
        self._pending = []
        v, omega = X[:, L.twist.start], X[:, L.twist.start + 1]
        right, left = robot.wheel_speeds(v, omega)
        samples = MotionSamples(
            v=v,
            omega=omega,
            v_dot=U[:, L.base_input.start],
            omega_dot=U[:, L.base_input.start + 1],
            qd=X[:, L.qd],
            tau=U[:, L.tau],
            wheel_speed=np.column_stack((right, left)),
            qdd=Xdot[:, L.qd],
            tool_speed=robot.arm.tool_speeds(X[:, L.q], X[:, L.qd]),
            q=X[:, L.q],
        )
        series = usage_series(robot.limits, robot.joint_names, samples, WindowLimits())
        if not self.names:
            self.names = list(series)
            self.peaks = np.zeros((self._periods, len(self.names)))
        for j, name in enumerate(self.names):
            self.peaks[rows, j] = np.maximum.reduceat(series[name], starts)

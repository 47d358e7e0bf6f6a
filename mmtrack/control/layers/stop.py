"""The controlled stop: what the MPCs do when a collision can no longer be avoided."""

from __future__ import annotations

import numpy as np

from mmtrack.control.clearance import collision_unavoidable
from mmtrack.control.solvers.base import Solution
from mmtrack.model.robot import RobotModel
from mmtrack.sim.controller import ControlOutput
from mmtrack.sim.plant import Plant

HOLD_OMEGA_N = 5.0  # rad/s, natural frequency of the posture hold (critically damped)


def controlled_stop(
    model: Plant, robot: RobotModel, x: np.ndarray, hold: np.ndarray, dt: float
) -> ControlOutput:
    """One period of the stop: the base decelerates to rest within its acceleration limits;
    the arm brakes and holds the posture ``hold`` [rad] (critically damped PD on the joint
    accelerations, clipped at their limits, turned into torques by ``model``'s inverse
    dynamics, so a payload the controller knows of is held too)."""
    L, lim = model.layout, robot.limits
    v, omega, q, qd = x[3], x[4], x[L.q], x[L.qd]
    a_v = float(np.clip(-v / dt, -lim.base_v_dot, lim.base_v_dot))
    a_w = float(np.clip(-omega / dt, -lim.base_omega_dot, lim.base_omega_dot))
    qdd = -2.0 * HOLD_OMEGA_N * qd - HOLD_OMEGA_N**2 * (q - hold)
    qdd = np.clip(qdd, -robot.qdd_max, robot.qdd_max)
    x_next = x.copy()
    x_next[3], x_next[4] = v + a_v * dt, omega + a_w * dt
    x_next[L.qd] = qd + qdd * dt
    u = np.concatenate(([a_v, a_w], model.arm_torque(x, np.array([a_v, a_w]), qdd)))
    return ControlOutput(u, x_next, 0.0, 0, "controlled_stop", True)


class ControlledStop:
    """The stop decision and the stop itself: when the solution still violates a clearance
    row within ``horizon`` [s] (no input keeps the robot clear within its limits), the robot
    stops in place from then on, holding the posture the arm brakes to."""

    def __init__(self, model: Plant, robot: RobotModel, horizon: float, margin: float) -> None:
        self.model, self.robot = model, robot
        self.horizon, self.margin = horizon, margin
        self.stopped_at: float | None = None
        self._hold: np.ndarray | None = None

    def reset(self) -> None:
        self.stopped_at, self._hold = None, None

    def unavoidable(self, solution: Solution, dt: float) -> bool:
        """Whether ``solution`` cannot keep the robot clear within the stop horizon."""
        if not solution.ok or solution.clearance is None or solution.dX is None:
            return False
        soon = max(1, round(self.horizon / dt))
        return collision_unavoidable(*solution.clearance, solution.dX, self.margin, soon)

    def begin(self, t: float) -> None:
        self.stopped_at = t

    def command(self, x: np.ndarray, dt: float) -> ControlOutput:
        """One period of the stop from state ``x``."""
        if self._hold is None:
            self._hold = braking_posture(
                self.robot, x[self.model.layout.q], x[self.model.layout.qd]
            )
        return controlled_stop(self.model, self.robot, x, self._hold, dt)


def braking_posture(robot: RobotModel, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Where each joint comes to rest braking at its acceleration limit from ``q, q̇``
    [rad, rad/s]: the posture to hold. (Holding the posture the stop began in pulled a joint
    caught at 2.2 rad/s back through it: it overshot and still moved 1.5 s later.)"""
    return q + qd * np.abs(qd) / (2.0 * robot.qdd_max)

"""Joint-speed governor: the last line between the MPC's torques and the arm's speed limits.

The LTV-MPC keeps the joint speeds inside their limits through soft constraints on
its *linear* prediction. Far from the reference (a large swerve around an
obstacle) that prediction can be wrong enough for a torque command to whip a
joint past its limit, which a real drive answers with a protective stop. The
governor checks every command with one step of the nonlinear model and, where a
joint would end the period beyond its limit, changes the arm torques by
``M_qq Δq̈`` with ``Δq̈`` landing that joint on its limit and leaving the other
joints' accelerations as they were (a Newton step on the end-of-period speeds,
repeated up to three times: over one period the speeds are not linear in the
torque). It is inactive on a command that respects the limits, and not even evaluated
where the linear prediction can be trusted (:func:`trusted`): near the reference, with
every predicted joint speed well inside its limit.
"""

from __future__ import annotations

import numpy as np

from mmtrack.control.solvers.base import Solution
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout
from mmtrack.sim.plant import Plant

# the governor aims 1 % under the limits: it lands the joint at the end of the period,
# and within the period the nonlinear motion overshoots that by a fraction of a percent
GOVERNOR_MARGIN = 0.01
# where the linearization about the reference is trusted: deviations up to these
NEAR_JOINT, NEAR_JOINT_SPEED, NEAR_TWIST = 0.05, 0.5, 0.1  # rad, rad/s, m/s and rad/s
NEAR_LIMIT = 0.7  # and predicted joint speeds below this fraction of their limits


def trusted(layout: StateLayout, dx: np.ndarray, x_next: np.ndarray, robot: RobotModel) -> bool:
    """Whether the MPC's linear prediction ``x_next`` can stand without the nonlinear check:
    the state deviation ``dx`` from the reference is small (the arm's dynamics depend on the
    twist, the joints and their speeds, not on where the base stands) and no predicted joint
    speed is near its limit."""
    return bool(
        np.abs(dx[layout.q]).max() <= NEAR_JOINT
        and np.abs(dx[layout.qd]).max() <= NEAR_JOINT_SPEED
        and np.abs(dx[layout.twist]).max() <= NEAR_TWIST
        and np.all(np.abs(x_next[layout.qd]) <= NEAR_LIMIT * robot.qd_max)
    )


def govern_joint_speeds(
    model: Plant, x: np.ndarray, u: np.ndarray, dt: float, qd_max: np.ndarray
) -> tuple[np.ndarray, bool]:
    """``u`` with its arm torques changed so that no joint ends the period ``dt`` [s]
    faster than ``qd_max`` [rad/s] (as far as the torque limits allow); also whether it
    had to change anything."""
    L = model.layout
    tau_max = model.u_max[L.tau]
    governed = u
    for _ in range(3):
        qd_next = model.rk4(x, governed, dt)[L.qd]
        over = np.abs(qd_next) > qd_max
        if not over.any():
            break
        dqdd = np.zeros(L.n)
        dqdd[over] = (np.clip(qd_next[over], -qd_max[over], qd_max[over]) - qd_next[over]) / dt
        # inverse dynamics is affine in q̈: the difference is M_qq Δq̈
        dtau = model.arm_torque(x, u[:2], dqdd) - model.arm_torque(x, u[:2], np.zeros(L.n))
        governed = governed.copy()
        governed[L.tau] = np.clip(governed[L.tau] + dtau, -tau_max, tau_max)
    return governed, governed is not u


class SpeedGovernor:
    """The governor as a layer: checks the solution's first input where the linear
    prediction cannot be trusted and lands an overspeeding joint on its limit."""

    def __init__(self, model: Plant, robot: RobotModel) -> None:
        self.model, self.robot = model, robot
        self.qd_limit = (1.0 - GOVERNOR_MARGIN) * robot.qd_max

    def govern(
        self, x: np.ndarray, solution: Solution, dt: float
    ) -> tuple[np.ndarray, np.ndarray, bool]:
        """``(u, x_next, changed)``: the input to send from state ``x``, the prediction that
        follows it, and whether the input differs from the solution's."""
        first = solution.first
        if first is None or trusted(self.model.layout, first.dx0, solution.x_next, self.robot):
            return solution.u, solution.x_next, False
        governed, changed = govern_joint_speeds(self.model, x, solution.u, dt, self.qd_limit)
        if not changed:
            return solution.u, solution.x_next, False
        return governed, first.x_next(governed - solution.u), True

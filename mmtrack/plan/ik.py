"""Inverse kinematics of the arm for a given base pose (damped least squares on SE(3))."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from mmtrack.errors import InputError
from mmtrack.model.robot import RobotModel


def solve_ik(
    robot: RobotModel,
    base: np.ndarray,
    target: pin.SE3,
    q0: np.ndarray,
    *,
    tol: float = 1e-6,
    max_iter: int = 200,
    damping: float = 1e-4,
    max_step: float = 0.3,
) -> np.ndarray:
    """Arm joints placing the end effector at ``target`` (world frame) with the base at ``base``.

    Gauss-Newton with Levenberg damping on the SE(3) log error, started at ``q0``
    (so consecutive calls along a path stay on one branch); steps are capped at
    ``max_step`` [rad] per joint. Joint limits are enforced by clipping.

    Raises
    ------
    InputError
        If the pose is not reached to ``tol`` (unreachable, or outside the limits).
    """
    q = np.array(q0, dtype=float)
    for _ in range(max_iter):
        current = robot.ee_pose(base, q)
        error_pose = current.actInv(target)
        err = pin.log6(error_pose).vector  # twist from current to target, EE frame
        if np.linalg.norm(err) < tol:
            return q
        J = pin.computeFrameJacobian(
            robot.model, robot.data, robot.configuration(base, q), robot.ee_frame_id, pin.LOCAL
        )[:, 3:]
        Je = -pin.Jlog6(error_pose.inverse()) @ J
        step = -Je.T @ np.linalg.solve(Je @ Je.T + damping * np.eye(6), err)
        step *= min(1.0, max_step / np.abs(step).max())
        q = np.clip(q + step, robot.q_lower, robot.q_upper)
    position_error = np.linalg.norm(robot.ee_pose(base, q).translation - target.translation)
    raise InputError(
        f"end-effector pose at {np.round(target.translation, 3).tolist()} m not reachable from "
        f"base pose {np.round(base, 3).tolist()} within the joint limits "
        f"(residual {position_error * 1000:.1f} mm)"
    )


def first_solution(
    robot: RobotModel, base: np.ndarray, target: pin.SE3, q_transport: np.ndarray, tol: float
) -> np.ndarray:
    """IK (to ``tol``) from seeds around the shoulder; keep the solution closest to the
    transport pose."""
    best, best_cost, last_error = None, math.inf, None
    for pan in np.linspace(-math.pi, math.pi, 12, endpoint=False):
        seed = q_transport.copy()
        seed[0] = pan
        try:
            q = solve_ik(robot, base, target, seed, tol=tol)
        except InputError as exc:
            last_error = exc
            continue
        cost = float(
            np.sum((q[1:] - q_transport[1:]) ** 2)
            + 0.1 * math.remainder(q[0] - q_transport[0], 2 * math.pi) ** 2
        )
        if cost < best_cost:
            best, best_cost = q, cost
    if best is None:
        assert last_error is not None
        raise InputError(f"generate: {last_error}")
    return best

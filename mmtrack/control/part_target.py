"""The end-effector target shift when the part is not where the plan said."""

from __future__ import annotations

import numpy as np

from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout


def part_target(
    robot: RobotModel,
    X: np.ndarray,
    t: np.ndarray,
    offset: np.ndarray,
    yaw: float,
    t_perceived: float,
    window: tuple[float, float],
    ramp_in: float = 0.5,
    ramp_out: float = 1.0,
) -> np.ndarray:
    """State-deviation targets (K, nx) along the reference ``X`` sampled at ``t`` [s] that
    move the end effector by ``offset`` [m] (world) and ``yaw`` [rad] from ``t_perceived``
    on: ramped in over ``ramp_in`` [s] (smoothstep: no step in the target's rate), held
    through the grasp ``window``, ramped out over ``ramp_out`` [s] after it. The arm takes
    the shift (least-norm joint change through the EE Jacobian at the reference)."""
    L = StateLayout(robot.n_arm)
    rise = np.clip((t - t_perceived) / ramp_in, 0.0, 1.0)
    fall = np.clip(1.0 - (t - window[1]) / ramp_out, 0.0, 1.0)
    alpha = np.minimum(rise, fall)
    alpha = alpha * alpha * (3 - 2 * alpha)
    d6 = np.concatenate((offset, [0.0, 0.0, yaw]))
    target = np.zeros((len(X), L.nx))
    for j in np.flatnonzero(alpha > 0):
        J = robot.ee_jacobian(X[j, :3], X[j, L.q])[:, 3:]
        target[j, L.q] = alpha[j] * np.linalg.lstsq(J, d6, rcond=None)[0]
    return target

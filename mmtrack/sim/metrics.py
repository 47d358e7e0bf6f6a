"""Tracking errors of a run against its reference, per sample (their statistics:
:mod:`mmtrack.report.statistics`)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout
from mmtrack.model.trajectory import Reference

ERROR_NAMES = ("ee_position", "ee_orientation", "base_position", "base_heading", "joint_max")
ERROR_UNITS = ("m", "rad", "m", "rad", "rad")


def tracking_errors(
    robot: RobotModel, reference: Reference, X: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample errors (K, 5) of states ``X`` (plant layout) against the reference, and the
    end-effector positions (K, 3) [m] they were computed from.

    Columns: end-effector position [m], orientation angle [rad], base position [m],
    |heading error| [rad], largest |joint error| [rad].
    """
    L = StateLayout(robot.n_arm)
    out = np.empty((len(X), len(ERROR_NAMES)))
    ee = np.empty((len(X), 3))
    for k, x in enumerate(X):
        m = robot.ee_pose(x[L.pose], x[L.q])
        ee[k] = m.translation
        target = pin.SE3(
            pin.Quaternion(reference.ee[k, 6], *reference.ee[k, 3:6]).matrix(), reference.ee[k, :3]
        )
        out[k, 0] = np.linalg.norm(m.translation - target.translation)
        out[k, 1] = np.linalg.norm(pin.log3(target.rotation.T @ m.rotation))
    out[:, 2] = np.linalg.norm(X[:, :2] - reference.base[:, :2], axis=1)
    out[:, 3] = np.abs(np.angle(np.exp(1j * (X[:, 2] - reference.base[:, 2]))))
    out[:, 4] = np.abs(X[:, L.q] - reference.q).max(axis=1)
    return out, ee

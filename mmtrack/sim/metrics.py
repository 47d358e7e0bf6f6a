"""Tracking errors of a run against its reference, per sample (their statistics:
:mod:`mmtrack.report.statistics`): magnitudes, and their signed components in the frames an
engineer reads them in."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout
from mmtrack.model.trajectory import Reference

ERROR_NAMES = ("ee_position", "ee_orientation", "base_position", "base_heading", "joint_max")
ERROR_UNITS = ("m", "rad", "m", "rad", "rad")
SIGNED_ERRORS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # dataset: (column names, units)
    "ee_pose": (("x", "y", "z", "qx", "qy", "qz", "qw"), ("m",) * 3 + ("1",) * 4),
    "ee_error_world": (("x", "y", "z"), ("m",) * 3),
    "ee_error_tool": (("x", "y", "z"), ("m",) * 3),
    "ee_rotation_error_tool": (("rx", "ry", "rz"), ("rad",) * 3),
    "base_error_track": (("along", "cross", "heading"), ("m", "m", "rad")),
}
"""The signed error datasets of a run file (and ``ee_pose``, the measured EE pose)."""


@dataclass(frozen=True)
class TrackingErrors:
    """Per-sample errors of a run (K samples), measured minus reference.

    magnitudes : (K, 5) columns :data:`ERROR_NAMES`: EE position [m], EE orientation angle
        [rad], base position [m], |heading error| [rad], largest |joint error| [rad]
    ee_pose : (K, 7) measured EE position [m] and quaternion ``(x, y, z, w)``
    ee_error_world : (K, 3) EE position error in the world frame [m]
    ee_error_tool : (K, 3) the same in the reference's tool frame [m]
    ee_rotation_error_tool : (K, 3) rotation vector ``log(R_refᵀ R)`` in the tool frame [rad]
    base_error_track : (K, 3) base error along the reference heading and across it (left
        positive) [m], and the heading error wrapped to (-π, π] [rad]
    """

    magnitudes: np.ndarray
    ee_pose: np.ndarray
    ee_error_world: np.ndarray
    ee_error_tool: np.ndarray
    ee_rotation_error_tool: np.ndarray
    base_error_track: np.ndarray

    def signed(self) -> dict[str, np.ndarray]:
        """The :data:`SIGNED_ERRORS` datasets by name."""
        return {name: getattr(self, name) for name in SIGNED_ERRORS}


def tracking_errors(robot: RobotModel, reference: Reference, X: np.ndarray) -> TrackingErrors:
    """The errors of states ``X`` (plant layout, one per reference sample)."""
    L = StateLayout(robot.n_arm)
    K = len(X)
    out = np.empty((K, len(ERROR_NAMES)))
    pose, world, tool, rotation = (
        np.empty((K, 7)),
        np.empty((K, 3)),
        np.empty((K, 3)),
        np.empty((K, 3)),
    )
    for k, x in enumerate(X):
        m = robot.ee_pose(x[L.pose], x[L.q])
        target = pin.SE3(
            pin.Quaternion(reference.ee[k, 6], *reference.ee[k, 3:6]).matrix(), reference.ee[k, :3]
        )
        pose[k, :3], pose[k, 3:] = m.translation, pin.Quaternion(m.rotation).coeffs()
        world[k] = m.translation - target.translation
        tool[k] = target.rotation.T @ world[k]
        rotation[k] = pin.log3(target.rotation.T @ m.rotation)
        out[k, 0] = np.linalg.norm(world[k])
        out[k, 1] = np.linalg.norm(rotation[k])
    d = X[:, :2] - reference.base[:, :2]  # base position error in the world [m]
    out[:, 2] = np.linalg.norm(d, axis=1)
    heading = np.angle(np.exp(1j * (X[:, 2] - reference.base[:, 2])))
    out[:, 3] = np.abs(heading)
    out[:, 4] = np.abs(X[:, L.q] - reference.q).max(axis=1)
    c, s = np.cos(reference.base[:, 2]), np.sin(reference.base[:, 2])
    track = np.column_stack((c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], heading))
    return TrackingErrors(out, pose, world, tool, rotation, track)

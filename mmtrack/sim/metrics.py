"""Tracking errors and their statistics (the numbers reports and benchmarks use)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout
from mmtrack.model.trajectory import PHASES, Reference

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


def _stats(values: np.ndarray) -> dict[str, float]:
    if values.size == 0:
        return {"rms": float("nan"), "max": float("nan")}
    return {"rms": float(np.sqrt(np.mean(values**2))), "max": float(np.max(values))}


def error_summary(reference: Reference, errors: np.ndarray) -> dict[str, Any]:
    """RMS and max of every error, overall, in the grasp window, and per phase (SI units)."""
    summary: dict[str, Any] = {"all": {}, "grasp": {}, "phases": {}}
    window = np.zeros(len(errors), dtype=bool)
    if reference.grasp_window is not None:
        lo, hi = reference.grasp_window
        window = (reference.t >= lo) & (reference.t <= hi)
    for j, name in enumerate(ERROR_NAMES):
        summary["all"][name] = _stats(errors[:, j])
        summary["grasp"][name] = _stats(errors[window, j])
    for index, phase in enumerate(PHASES):
        rows = reference.phase == index
        if rows.any():
            summary["phases"][phase] = {
                n: _stats(errors[rows, j]) for j, n in enumerate(ERROR_NAMES)
            }
    return summary

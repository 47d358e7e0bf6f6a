"""MoveIt trajectories as plans: ``moveit_msgs/RobotTrajectory`` (and a ``DisplayTrajectory``'s
list of them) in the YAML or JSON that ROS 2 tools print (``ros2 topic echo``).

The arm comes from ``joint_trajectory`` (joint names as in the robot's URDF; the validation
maps and checks them like any plan's columns), the base from ``multi_dof_joint_trajectory``
(the planar virtual joint: translation x, y and the yaw of its rotation), the time from
``time_from_start``. A RobotTrajectory carries no gripper: say it with ``--set
bag.gripper.joint=NAME`` (or ``bag.gripper.close_at=T``, and ``bag.options=FILE`` for the
rest, as for a bag), or in an ``mmtrack:`` section beside the ROS fields, with the other plan
metadata (``part``, ``stations``,
``allow_reverse``, ``grasp_window``, ``notes``, and ``phase``: one phase name per point):

    mmtrack:
      gripper: {joint: robotiq_finger_joint, closed_above: 0.4}   # a joint of the trajectory
      # or:    {close_at: 5.2, open_at: 14.0}                       # times [s] of the trajectory
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from mmtrack.errors import InputError

MOVEIT_KEYS = ("joint_trajectory", "multi_dof_joint_trajectory", "trajectory")
PLAN_METADATA = ("part", "stations", "allow_reverse", "grasp_window", "notes")


def is_moveit(data: Any) -> bool:
    """Whether ``data`` is a RobotTrajectory or a DisplayTrajectory."""
    return isinstance(data, Mapping) and any(k in data for k in MOVEIT_KEYS)


def _seconds(stamp: Any, where: str) -> float:
    if not isinstance(stamp, Mapping) or "sec" not in stamp:
        raise InputError(f"{where}: time_from_start must be {{sec, nanosec}}, got {stamp!r}")
    try:
        return float(stamp["sec"]) + float(stamp.get("nanosec", 0)) * 1e-9
    except (TypeError, ValueError):
        raise InputError(f"{where}: time_from_start is not a number: {stamp!r}") from None


def _segments(data: Mapping[str, Any], source: str) -> list[tuple[Mapping[str, Any], str]]:
    if "trajectory" in data:  # DisplayTrajectory: its RobotTrajectories one after the other
        trajectories = data["trajectory"]
        if not isinstance(trajectories, list) or not trajectories:
            raise InputError(f"{source}: 'trajectory' must be a non-empty list of RobotTrajectory")
        return [(t, f"{source}: trajectory {i}") for i, t in enumerate(trajectories)]
    return [(data, source)]


def _points(section: Any, key: str, where: str) -> tuple[list[str], list[Any]]:
    if not isinstance(section, Mapping):
        raise InputError(f"{where}: '{key}' missing or not a mapping")
    names, points = section.get("joint_names"), section.get("points")
    if not isinstance(names, list) or not isinstance(points, list) or not points:
        raise InputError(f"{where}: {key} needs joint_names and a non-empty points list")
    return [str(n) for n in names], points


def _base_pose(point: Any, where: str) -> tuple[float, float, float]:
    transforms = point.get("transforms") if isinstance(point, Mapping) else None
    if not isinstance(transforms, list) or len(transforms) != 1:
        raise InputError(f"{where}: transforms must hold one transform (the planar base)")
    try:
        p, r = transforms[0]["translation"], transforms[0]["rotation"]
        x, y, qx, qy, qz, qw = (float(v) for v in (p["x"], p["y"], r["x"], r["y"], r["z"], r["w"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(
            f"{where}: transform needs translation x, y and rotation x, y, z, w ({exc})"
        ) from None
    return x, y, yaw_of(qx, qy, qz, qw)


def yaw_of(qx: float, qy: float, qz: float, qw: float) -> float:
    """The yaw [rad] of the rotation ``(x, y, z, w)`` (its heading in the plane)."""
    return math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))


def moveit_rows(
    data: Mapping[str, Any], source: str
) -> tuple[dict[str, list[Any]], list[str], dict[str, Any]]:
    """Columns, row labels and plan metadata of a MoveIt trajectory."""
    extra = data.get("mmtrack") or {}
    if not isinstance(extra, Mapping):
        raise InputError(f"{source}: 'mmtrack' must be a mapping")
    unknown = sorted(set(map(str, extra)) - {"gripper", "phase", *PLAN_METADATA})
    if unknown:
        raise InputError(f"{source}: mmtrack: unknown key '{unknown[0]}'")
    columns: dict[str, list[Any]] = {}
    labels: list[str] = []
    offset = 0.0
    segments = _segments(data, source)
    for j, (segment, where) in enumerate(segments):
        joints, arm = _points(segment.get("joint_trajectory"), "joint_trajectory", where)
        _, base = _points(
            segment.get("multi_dof_joint_trajectory"), "multi_dof_joint_trajectory", where
        )
        if len(arm) != len(base):
            raise InputError(f"{where}: {len(arm)} joint points but {len(base)} base points")
        for i, (a, b) in enumerate(zip(arm, base)):
            row = _row(a, b, joints, f"{where}: point {i}")
            row["t"] += offset
            for key, value in row.items():
                columns.setdefault(key, []).append(value)
            labels.append(f"trajectory {j}, point {i}" if len(segments) > 1 else f"point {i}")
        offset = columns["t"][-1]
    spec = extra.get("gripper")
    columns["gripper"] = _gripper(spec, columns, source)
    if isinstance(spec, Mapping) and "joint" in spec:  # a gripper, not an arm joint
        columns.pop(str(spec["joint"]))
    if "phase" in extra:  # one phase name per point, as a plan file's phase column
        if not isinstance(extra["phase"], list) or len(extra["phase"]) != len(labels):
            raise InputError(
                f"{source}: mmtrack.phase must list one phase per point ({len(labels)})"
            )
        columns["phase"] = list(extra["phase"])
    metadata = {k: extra[k] for k in PLAN_METADATA if k in extra}
    return columns, labels, metadata


def _row(arm: Any, base: Any, joints: list[str], here: str) -> dict[str, Any]:
    """One plan row from a joint point and its base point (same time)."""
    if not isinstance(arm, Mapping) or not isinstance(arm.get("positions"), list):
        raise InputError(f"{here}: joint_trajectory point needs positions")
    if len(arm["positions"]) != len(joints):
        raise InputError(f"{here}: {len(arm['positions'])} positions for {len(joints)} joint_names")
    t = _seconds(arm.get("time_from_start"), here)
    base_t = _seconds(base.get("time_from_start") if isinstance(base, Mapping) else None, here)
    if abs(t - base_t) > 1e-6:
        raise InputError(f"{here}: joint and base points at different times")
    x, y, theta = _base_pose(base, here)
    return {"t": t, "x": x, "y": y, "theta": theta, **dict(zip(joints, arm["positions"]))}


def _gripper(spec: Any, columns: dict[str, list[Any]], source: str) -> list[int]:
    if not isinstance(spec, Mapping):
        raise InputError(
            f"{source}: a MoveIt trajectory carries no gripper: give --set "
            "bag.gripper.joint=NAME (a joint of the trajectory) or --set bag.gripper.close_at=T, "
            "or add mmtrack: {gripper: {joint: NAME, closed_above: VALUE}} to the file"
        )
    times = columns["t"]
    if "joint" in spec:
        name = str(spec["joint"])
        if name not in columns:
            raise InputError(
                f"{source}: gripper joint '{name}' is not in joint_trajectory (a gripper on a "
                "bag topic of its own: --set bag.gripper.topic=TOPIC)"
            )
        threshold = float(spec.get("closed_above", 0.5))
        return [int(float(v) > threshold) for v in columns[name]]
    if "close_at" in spec:
        close = float(spec["close_at"])
        open_at = float(spec.get("open_at", math.inf))
        return [int(close <= t < open_at) for t in times]
    raise InputError(f"{source}: mmtrack.gripper needs 'joint' or 'close_at'")

"""A run as a ROS 2 bag (rosbag2, MCAP storage, written by :mod:`mmtrack.io.rosbag`): what
Foxglove, ``ros2 bag play`` and RViz read.

Topics (stamps: the run's time from 0, in the header and as the bag's log time):

- ``/joint_states`` ``sensor_msgs/JointState``: measured positions [rad], velocities
  [rad/s] and the applied torques as efforts [N m];
- ``/joint_trajectory`` ``trajectory_msgs/JointTrajectory``: the controller's set-point for
  the next period (positions, velocities, torques; ``time_from_start`` one period);
- ``/cmd_vel`` ``geometry_msgs/Twist``: the base command (``linear.x`` [m/s],
  ``angular.z`` [rad/s]);
- ``/tf`` ``tf2_msgs/TFMessage``: ``world → base_link`` and ``base_link → <ee frame>``
  measured, ``world → base_link_reference`` and ``base_link_reference →
  <ee frame>_reference`` of the reference;
- ``/obstacles`` ``visualization_msgs/MarkerArray``: every obstacle present, from when it
  appears (in ``world``);
- ``/scene`` ``visualization_msgs/MarkerArray`` (once, at 0): the plan's part (a 4 cm cube)
  and its stations (boxes under their top surface);
- ``/tracking_error`` ``std_msgs/Float64MultiArray``: the error series, the names and
  units in the layout's dimension labels.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from mmtrack.config import from_dict
from mmtrack.io.rosbag import T, duration, header, write_bag, yaw_quaternion
from mmtrack.model.collision import Obstacle
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout
from mmtrack.report.run import RunData, station_box
from mmtrack.sim.metrics import ERROR_NAMES, ERROR_UNITS

TOPICS = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "/cmd_vel": "geometry_msgs/msg/Twist",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/obstacles": "visualization_msgs/msg/MarkerArray",
    "/scene": "visualization_msgs/msg/MarkerArray",
    "/tracking_error": "std_msgs/msg/Float64MultiArray",
}
WORLD, BASE = "world", "base_link"


def _transform(t: float, parent: str, child: str, xyz: Any, rotation: Any) -> Any:
    V3 = T["geometry_msgs/msg/Vector3"]
    return T["geometry_msgs/msg/TransformStamped"](
        header=header(t, parent),
        child_frame_id=child,
        transform=T["geometry_msgs/msg/Transform"](
            translation=V3(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])), rotation=rotation
        ),
    )


def _quaternion(xyzw: Any) -> Any:
    x, y, z, w = (float(c) for c in xyzw)
    return T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)


def _ee_in_base(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The end effector's position and quaternion ``(x, y, z, w)`` in the base frame."""
    pose = robot.ee_pose(np.zeros(3), q)
    return pose.translation.copy(), pin.Quaternion(pose.rotation).coeffs()


def _tf(robot: RobotModel, L: StateLayout, run: RunData, k: int, ee: str) -> Any:
    t, x, ref = float(run.data["t"][k]), run.data["state"][k], run.reference
    j = min(k, len(ref.t) - 1)
    transforms = []
    for suffix, pose, q in (("", x[L.pose], x[L.q]), ("_reference", ref.base[j], ref.q[j])):
        base = BASE + suffix
        transforms.append(
            _transform(t, WORLD, base, (pose[0], pose[1], 0.0), yaw_quaternion(pose[2]))
        )
        xyz, quat = _ee_in_base(robot, q)
        transforms.append(_transform(t, base, ee + suffix, xyz, _quaternion(quat)))
    return T["tf2_msgs/msg/TFMessage"](transforms=transforms)


def _marker(t: float, ns: str, index: int, kind: int, xyz: Any, rotation: Any, scale: Any,
            rgba: tuple[float, float, float, float]) -> Any:  # fmt: skip
    M: Any = T["visualization_msgs/msg/Marker"]
    V3, P = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Point"]
    pose = T["geometry_msgs/msg/Pose"](
        position=P(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])), orientation=rotation
    )
    r, g, b, a = rgba
    return M(
        header=header(t, WORLD), ns=ns, id=index, type=kind, action=M.ADD,
        pose=pose, scale=V3(x=float(scale[0]), y=float(scale[1]), z=float(scale[2])),
        color=T["std_msgs/msg/ColorRGBA"](r=r, g=g, b=b, a=a),
        lifetime=duration(0.0), frame_locked=False,
        points=[], colors=[], texture_resource="", texture=T["sensor_msgs/msg/CompressedImage"](
            header=header(t), format="", data=np.zeros(0, dtype=np.uint8)
        ), uv_coordinates=[], text="", mesh_resource="",
        mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, dtype=np.uint8)),
        mesh_use_embedded_materials=False,
    )  # fmt: skip


def _obstacle_marker(t: float, index: int, obstacle: Obstacle, elapsed: float) -> Any:
    M: Any = T["visualization_msgs/msg/Marker"]
    position = np.asarray(obstacle.position) + elapsed * np.asarray(obstacle.velocity)
    scale: tuple[float, ...]
    if obstacle.shape == "sphere":
        kind, scale = M.SPHERE, (2 * obstacle.radius,) * 3
    elif obstacle.shape == "cylinder":  # the marker's origin is its centre, ours the base's
        kind, scale = M.CYLINDER, (2 * obstacle.radius, 2 * obstacle.radius, obstacle.height)
        position = position + np.array([0.0, 0.0, obstacle.height / 2])
    else:
        kind, scale = M.CUBE, tuple(obstacle.size)
    rotation = yaw_quaternion(obstacle.yaw)
    return _marker(t, obstacle.name, index, kind, position, rotation, scale, (0.9, 0.3, 0.2, 0.7))


PART_SIZE = 0.04  # m, the edge of the cube drawn for the part


def _scene_markers(run: RunData) -> list[Any]:
    """The plan's part (a cube) and stations (boxes under their top surface), in ``world``."""
    M: Any = T["visualization_msgs/msg/Marker"]
    scene = run.meta.get("scene") or {}
    markers = []
    part = scene.get("part")
    if part:
        rotation = _quaternion(pin.Quaternion(pin.rpy.rpyToMatrix(*part["rpy"])).coeffs())
        size = (PART_SIZE,) * 3
        markers.append(_marker(0.0, "part", 0, M.CUBE, part["position"], rotation, size, (0.2, 0.7, 0.2, 0.9)))  # fmt: skip
    for k, station in enumerate(scene.get("stations", [])):
        centre, size = station_box(station)
        rotation = _quaternion(pin.Quaternion(pin.rpy.rpyToMatrix(*station["rpy"])).coeffs())
        markers.append(_marker(0.0, station["name"], k, M.CUBE, centre, rotation, size, (0.6, 0.6, 0.6, 0.6)))  # fmt: skip
    return markers


def run_obstacles(run: RunData) -> list[Obstacle]:
    """The obstacles of the run's scenario (from the run file's metadata)."""
    scenario = run.meta.get("scenario") or {}
    return [from_dict(Obstacle, o, "scenario.obstacles") for o in scenario.get("obstacles", [])]


def _messages(robot: RobotModel, run: RunData) -> Iterator[tuple[str, float, Any]]:
    L = StateLayout(robot.n_arm)
    d, joints, dt = run.data, list(robot.joint_names), run.reference.dt
    ee = robot.config.ee_frame
    obstacles = run_obstacles(run)
    labels = ",".join(f"{n} [{u}]" for n, u in zip(ERROR_NAMES, ERROR_UNITS))
    layout = T["std_msgs/msg/MultiArrayLayout"](
        dim=[T["std_msgs/msg/MultiArrayDimension"](label=labels, size=len(ERROR_NAMES), stride=len(ERROR_NAMES))],
        data_offset=0,
    )  # fmt: skip
    scene = _scene_markers(run)
    if scene:
        yield "/scene", 0.0, T["visualization_msgs/msg/MarkerArray"](markers=scene)
    for k, t in enumerate(d["t"].tolist()):
        x, u = d["state"][k], d["command"][k]
        tau = u[L.tau].astype(float)
        yield "/joint_states", t, T["sensor_msgs/msg/JointState"](
            header=header(t), name=joints, position=x[L.q].astype(float),
            velocity=x[L.qd].astype(float), effort=tau,
        )  # fmt: skip
        point = T["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=d["joint_position_setpoint"][k].astype(float),
            velocities=d["joint_velocity_setpoint"][k].astype(float),
            accelerations=np.zeros(0), effort=tau,
            time_from_start=duration(dt),
        )  # fmt: skip
        yield (
            "/joint_trajectory",
            t,
            T["trajectory_msgs/msg/JointTrajectory"](
                header=header(t), joint_names=joints, points=[point]
            ),
        )
        v, omega = d["base_twist_cmd"][k]
        V3 = T["geometry_msgs/msg/Vector3"]
        yield (
            "/cmd_vel",
            t,
            T["geometry_msgs/msg/Twist"](
                linear=V3(x=float(v), y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=float(omega))
            ),
        )
        yield "/tf", t, _tf(robot, L, run, k, ee)
        present = [(i, o) for i, o in enumerate(obstacles) if o.appears_at <= t + 1e-9]
        if present:
            markers = [_obstacle_marker(t, i, o, t - o.appears_at) for i, o in present]
            yield "/obstacles", t, T["visualization_msgs/msg/MarkerArray"](markers=markers)
        yield (
            "/tracking_error",
            t,
            T["std_msgs/msg/Float64MultiArray"](layout=layout, data=d["errors"][k].astype(float)),
        )


def write_run_bag(robot: RobotModel, run: RunData, folder: Path, overwrite: bool = False) -> int:
    """Write ``run`` as a rosbag2 folder (MCAP) at ``folder``; the number of messages
    (atomic, and an existing folder replaced only as :func:`mmtrack.io.rosbag.write_bag`
    allows)."""
    return write_bag(folder, TOPICS, _messages(robot, run), overwrite)

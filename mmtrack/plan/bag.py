"""Plans in ROS 2 bags: what a planner records, read as a plan (and a plan written as one).

A bag (a rosbag2 folder) holds the plan as

* a ``moveit_msgs/DisplayTrajectory`` (what MoveIt publishes on
  ``/display_planned_path``) or a ``moveit_msgs/RobotTrajectory``: read as
  :mod:`mmtrack.plan.moveit` reads their YAML; or
* a ``trajectory_msgs/JointTrajectory`` for the arm plus a ``nav_msgs/Path`` for the base:
  the base pose at each joint point is the path's pose at that time (the path's stamps
  against the trajectory's; a path without distinct stamps must have one pose per joint
  point).

The first message of the topic chosen (``bag.topic``, default the first topic of one of
these types) is the plan. A trajectory carries no gripper and no part: they come from the
``bag`` options of the plan config, or from a ``/mmtrack/plan_options`` topic
(``std_msgs/String``, the YAML of the plan metadata) that bags mmtrack writes carry; the
options given win.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from pydantic import Field, model_validator

from mmtrack.config import ConfigModel
from mmtrack.errors import InputError
from mmtrack.io.rosbag import (
    T,
    bag_topics,
    duration,
    first_message,
    header,
    write_bag,
    yaw_quaternion,
)
from mmtrack.io.text import decode_text, load_yaml_text, read_bytes, yaml_problem
from mmtrack.model.trajectory import Plan
from mmtrack.plan.files import RawPlan, plan_metadata
from mmtrack.plan.moveit import moveit_rows, yaw_of

MOVEIT_TYPES = ("moveit_msgs/msg/DisplayTrajectory", "moveit_msgs/msg/RobotTrajectory")
JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
PATH = "nav_msgs/msg/Path"
OPTIONS_TOPIC, OPTIONS_TYPE = "/mmtrack/plan_options", "std_msgs/msg/String"
GRIPPER_JOINT = "mmtrack_gripper"  # the gripper's joint in the bags mmtrack writes


class GripperSpec(ConfigModel):
    """Where a trajectory says the gripper closes: a joint of its ``joint_names`` (closed
    above ``closed_above``), or times [s] of the trajectory; in a bag, or the ``joint`` of
    a JointTrajectory on a ``topic`` of its own (a planner's ``/gripper_trajectory``; its
    one joint if it has one), on the same time base as the arm's trajectory."""

    joint: str | None = None
    closed_above: float = 0.5
    close_at: float | None = Field(default=None, ge=0.0)
    open_at: float | None = Field(default=None, ge=0.0)
    topic: str | None = None

    @model_validator(mode="after")
    def _one(self) -> GripperSpec:
        if self.topic is not None:
            if self.close_at is not None or self.open_at is not None:
                raise ValueError("give topic (and joint) or close_at, not both")
        elif (self.joint is None) == (self.close_at is None):
            raise ValueError("give either joint or close_at (or topic)")
        return self

    def as_plan_option(self) -> dict[str, Any]:
        """The ``mmtrack: gripper`` option of a MoveIt trajectory (a topic is read from the
        bag instead: :func:`_gripper_from_topic`)."""
        if self.joint is not None:
            return {"joint": self.joint, "closed_above": self.closed_above}
        return {
            "close_at": self.close_at,
            **({} if self.open_at is None else {"open_at": self.open_at}),
        }


class BagImportConfig(ConfigModel):
    """How a MoveIt plan is read: from a rosbag2 folder, and (``gripper``, ``options``) from
    a MoveIt YAML or JSON file too, over its ``mmtrack:`` section.

    Attributes
    ----------
    topic : str or None
        Topic of the plan (a DisplayTrajectory, RobotTrajectory or JointTrajectory); None:
        the first topic of one of these types.
    path_topic : str or None
        Topic of the base's ``nav_msgs/Path`` beside a JointTrajectory; None: the first.
    gripper : GripperSpec or None
        The gripper, when the bag or file does not say it (over what it says).
    options : str or None
        A YAML/JSON file of plan metadata (the keys of a MoveIt file's ``mmtrack:``
        section: ``gripper``, ``part``, ``stations``, ``allow_reverse``, ``grasp_window``,
        ``notes``), over the bag's or the file's own.
    """

    topic: str | None = None
    path_topic: str | None = None
    gripper: GripperSpec | None = None
    options: str | None = None


def read_bag_plan(folder: Path, cfg: BagImportConfig) -> RawPlan:
    """The plan a bag holds, as named columns (validated later, as any plan)."""
    topics = bag_topics(folder)
    topic = cfg.topic or next(
        (t for t, m in topics.items() if m in (*MOVEIT_TYPES, JOINT_TRAJECTORY)), None
    )
    if topic is None or topic not in topics:
        found = ", ".join(f"{t} ({m})" for t, m in topics.items()) or "none"
        raise InputError(
            f"{folder}: no plan topic {cfg.topic or ''} (a DisplayTrajectory, RobotTrajectory "
            f"or JointTrajectory); topics: {found}"
        )
    message = first_message(folder, (*MOVEIT_TYPES, JOINT_TRAJECTORY), topic)
    if message is None:
        raise InputError(f"{folder}: topic {topic} holds no message")
    source = f"{folder}: {topic} message 0"
    data = message.data
    if message.msgtype == JOINT_TRAJECTORY:
        data = {
            "joint_trajectory": data,
            "multi_dof_joint_trajectory": _base_from_path(folder, topics, cfg, data, source),
        }
    return RawPlan(
        *moveit_rows({**data, "mmtrack": _options(folder, topics, cfg)}, source), str(folder)
    )


def given_options(cfg: BagImportConfig) -> dict[str, Any]:
    """The plan options the user gave (``bag.options``' file, then ``bag.gripper`` without a
    topic), over what a MoveIt input says itself."""
    options: dict[str, Any] = {}
    if cfg.options is not None:
        text = decode_text(read_bytes(Path(cfg.options), "plan options"), cfg.options)
        options = _mapping(text, cfg.options)
    if cfg.gripper is not None and cfg.gripper.topic is None:
        options["gripper"] = cfg.gripper.as_plan_option()
    return options


def file_options(cfg: BagImportConfig) -> dict[str, Any]:
    """:func:`given_options` for a MoveIt YAML or JSON file (a gripper topic is a bag's)."""
    if cfg.gripper is not None and cfg.gripper.topic is not None:
        raise InputError(
            f"bag.gripper.topic {cfg.gripper.topic}: a gripper topic is read from a bag; "
            "for a MoveIt file give bag.gripper.joint or bag.gripper.close_at"
        )
    return given_options(cfg)


def _options(folder: Path, topics: dict[str, str], cfg: BagImportConfig) -> dict[str, Any]:
    options: dict[str, Any] = {}
    stored = (
        first_message(folder, (OPTIONS_TYPE,), OPTIONS_TOPIC) if OPTIONS_TOPIC in topics else None
    )
    if stored is not None:
        options = _mapping(stored.data["data"], f"{folder}: {OPTIONS_TOPIC}")
    options = {**options, **given_options(cfg)}
    if cfg.gripper is not None and cfg.gripper.topic is not None:
        options["gripper"] = _gripper_from_topic(folder, topics, cfg.gripper)
    if "gripper" not in options:
        raise InputError(
            f"{folder}: the bag does not say where the gripper closes: give --set "
            "bag.gripper.joint=NAME (a joint of the trajectory) or --set bag.gripper.close_at=T"
        )
    return options


def _gripper_from_topic(folder: Path, topics: dict[str, str], spec: GripperSpec) -> dict[str, Any]:
    """``close_at``/``open_at`` [s] of the gripper JointTrajectory on ``spec.topic``: its
    joint's first point above ``closed_above`` and the first below after it."""
    where = f"{folder}: {spec.topic}"
    if topics.get(str(spec.topic)) != JOINT_TRAJECTORY:
        found = ", ".join(f"{t} ({m})" for t, m in topics.items())
        raise InputError(f"{where}: no JointTrajectory topic of that name; topics: {found}")
    message = first_message(folder, (JOINT_TRAJECTORY,), spec.topic)
    if message is None or not message.data["points"]:
        raise InputError(f"{where}: holds no trajectory points")
    names = list(message.data["joint_names"])
    joint = spec.joint or (names[0] if len(names) == 1 else None)
    if joint not in names:
        raise InputError(
            f"{where}: give the gripper's joint, one of {', '.join(names)} "
            "(--set bag.gripper.joint=NAME)"
        )
    j = names.index(joint)
    t = np.array([_seconds(p["time_from_start"]) for p in message.data["points"]])
    closed = (
        np.array([float(p["positions"][j]) for p in message.data["points"]]) > spec.closed_above
    )
    if not closed.any():
        raise InputError(f"{where}: {joint} never goes above {spec.closed_above:g}: no grasp")
    first = int(np.argmax(closed))
    option: dict[str, Any] = {"close_at": float(t[first])}
    opened = np.flatnonzero(~closed[first:])
    if opened.size:
        option["open_at"] = float(t[first + opened[0]])
        if closed[first + opened[0] :].any():
            raise InputError(f"{where}: {joint} closes twice (one grasp per plan)")
    return option


def _mapping(text: str, where: str) -> dict[str, Any]:
    """Plan options from their YAML text: a mapping."""
    try:
        data = load_yaml_text(text)
    except yaml.YAMLError as exc:
        raise InputError(
            f"{where}: plan options are not valid YAML ({yaml_problem(exc)})"
        ) from None
    if not isinstance(data, Mapping):
        raise InputError(f"{where}: plan options must be a mapping")
    return dict(data)


def _seconds(stamp: Mapping[str, Any]) -> float:
    return float(stamp["sec"]) + 1e-9 * float(stamp["nanosec"])


def _base_from_path(
    folder: Path,
    topics: dict[str, str],
    cfg: BagImportConfig,
    trajectory: dict[str, Any],
    where: str,
) -> dict[str, Any]:
    """The base's MultiDOFJointTrajectory at the joint points' times, from a nav_msgs/Path."""
    topic = cfg.path_topic or next((t for t, m in topics.items() if m == PATH), None)
    path = first_message(folder, (PATH,), topic) if topic in topics else None
    if path is None:
        raise InputError(
            f"{where}: a JointTrajectory needs the base as a nav_msgs/Path (bag.path_topic)"
        )
    poses = path.data["poses"]
    times = [_seconds(p["time_from_start"]) for p in trajectory["points"]]
    if not poses:
        raise InputError(f"{folder}: {topic}: the path holds no pose")
    base = np.array(
        [
            [
                p["pose"]["position"]["x"],
                p["pose"]["position"]["y"],
                yaw_of(*(p["pose"]["orientation"][k] for k in "xyzw")),
            ]
            for p in poses
        ]
    )
    base[:, 2] = np.unwrap(base[:, 2])
    stamps = np.array([_seconds(p["header"]["stamp"]) for p in poses])
    if len(poses) > 1 and np.all(
        np.diff(stamps) > 0
    ):  # a timed path: interpolate at the joint times
        start = _seconds(trajectory["header"]["stamp"]) or stamps[0]
        at = np.asarray(times) + start - stamps[0]
        base = np.column_stack([np.interp(at, stamps - stamps[0], base[:, j]) for j in range(3)])
    elif len(poses) != len(times):
        raise InputError(
            f"{folder}: {topic}: an untimed path needs one pose per joint point "
            f"({len(poses)} poses for {len(times)} points)"
        )
    points = [
        {"transforms": [{"translation": {"x": x, "y": y, "z": 0.0},
                         "rotation": {"x": 0.0, "y": 0.0, "z": math.sin(th / 2), "w": math.cos(th / 2)}}],
         "time_from_start": p["time_from_start"]}
        for (x, y, th), p in zip(base.tolist(), trajectory["points"])
    ]  # fmt: skip
    return {"joint_names": ["base"], "points": points}


PlanLayout = Literal["display", "path"]


def write_plan_bag(
    plan: Plan,
    folder: Path,
    layout: PlanLayout = "display",
    model_id: str = "",
    overwrite: bool = False,
    with_options: bool = True,
) -> int:
    """Write ``plan`` as a bag a planner could have recorded; the number of messages.

    ``display``: a DisplayTrajectory on ``/display_planned_path``, the gripper as the joint
    :data:`GRIPPER_JOINT` (0 open, 1 closed). ``path``: a JointTrajectory on
    ``/arm_trajectory`` and a timed ``nav_msgs/Path`` on ``/base_path``, the gripper as
    times. With ``with_options`` (else the bag is what a planner records, and importing it
    needs ``bag.gripper``) both carry the plan's metadata on ``/mmtrack/plan_options``.
    Untimed plans are given 0.1 s per row."""
    t = plan.t - plan.t[0] if plan.t is not None else 0.1 * np.arange(plan.n_rows)
    options = {**plan_metadata(plan), "phase": list(plan.phase)}
    if plan.grasp_window:
        options["grasp_window"] = list(plan.grasp_window)
    with_gripper = layout == "display"
    arm = _joint_trajectory(plan, t, with_gripper)
    if with_gripper:
        options["gripper"] = {"joint": GRIPPER_JOINT, "closed_above": 0.5}
        robot_trajectory = T["moveit_msgs/msg/RobotTrajectory"](
            joint_trajectory=arm, multi_dof_joint_trajectory=_multi_dof(plan, t)
        )
        message = T["moveit_msgs/msg/DisplayTrajectory"](
            model_id=model_id, trajectory=[robot_trajectory], trajectory_start=_start_state(plan)
        )
        topics = {"/display_planned_path": MOVEIT_TYPES[0]}
        messages = [("/display_planned_path", 0.0, message)]
    else:
        options["gripper"] = gripper_times(plan, t)
        topics = {"/arm_trajectory": JOINT_TRAJECTORY, "/base_path": PATH}
        messages = [("/arm_trajectory", 0.0, arm), ("/base_path", 0.0, _path(plan, t))]
    if with_options:
        topics[OPTIONS_TOPIC] = OPTIONS_TYPE
        messages.append(
            (OPTIONS_TOPIC, 0.0, T[OPTIONS_TYPE](data=yaml.safe_dump(options, sort_keys=False)))
        )
    return write_bag(folder, topics, messages, overwrite)


def _joint_trajectory(plan: Plan, t: np.ndarray, with_gripper: bool) -> Any:
    names = [*plan.joint_names, *([GRIPPER_JOINT] if with_gripper else [])]
    positions = np.column_stack([plan.q, plan.gripper]) if with_gripper else plan.q
    empty = np.zeros(0)
    points = [
        T["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=row.astype(float), velocities=empty, accelerations=empty, effort=empty,
            time_from_start=duration(float(tk)),
        )
        for row, tk in zip(positions, t)
    ]  # fmt: skip
    return T[JOINT_TRAJECTORY](header=header(0.0, "world"), joint_names=names, points=points)


def _multi_dof(plan: Plan, t: np.ndarray) -> Any:
    V3 = T["geometry_msgs/msg/Vector3"]
    points = [
        T["trajectory_msgs/msg/MultiDOFJointTrajectoryPoint"](
            transforms=[T["geometry_msgs/msg/Transform"](
                translation=V3(x=float(x), y=float(y), z=0.0), rotation=yaw_quaternion(float(th))
            )],
            velocities=[], accelerations=[], time_from_start=duration(float(tk)),
        )
        for (x, y, th), tk in zip(plan.base, t)
    ]  # fmt: skip
    return T["trajectory_msgs/msg/MultiDOFJointTrajectory"](
        header=header(0.0, "world"), joint_names=["virtual_joint"], points=points
    )


def _path(plan: Plan, t: np.ndarray) -> Any:
    P = T["geometry_msgs/msg/Point"]
    poses = [
        T["geometry_msgs/msg/PoseStamped"](
            header=header(float(tk), "world"),
            pose=T["geometry_msgs/msg/Pose"](position=P(x=float(x), y=float(y), z=0.0), orientation=yaw_quaternion(float(th))),
        )
        for (x, y, th), tk in zip(plan.base, t)
    ]  # fmt: skip
    return T[PATH](header=header(0.0, "world"), poses=poses)


def _start_state(plan: Plan) -> Any:
    empty = np.zeros(0)
    joint_state = T["sensor_msgs/msg/JointState"](
        header=header(0.0), name=list(plan.joint_names), position=plan.q[0].astype(float),
        velocity=empty, effort=empty,
    )  # fmt: skip
    multi_dof = T["sensor_msgs/msg/MultiDOFJointState"](
        header=header(0.0), joint_names=[], transforms=[], twist=[], wrench=[]
    )
    return T["moveit_msgs/msg/RobotState"](
        joint_state=joint_state,
        multi_dof_joint_state=multi_dof,
        attached_collision_objects=[],
        is_diff=False,
    )


def gripper_times(plan: Plan, t: np.ndarray) -> dict[str, float]:
    """The gripper as ``close_at``/``open_at`` [s] of the times ``t`` of the rows: midway
    between the rows where it changes (so rounding the times changes nothing)."""
    closed = np.flatnonzero(plan.gripper > 0)
    if closed.size and np.any(np.diff(closed) > 1):
        raise InputError(f"{plan.source}: the gripper closes twice: write it as a display bag")
    if closed.size == 0:
        return {"close_at": float(t[-1]) + 1.0}  # never closes within the plan
    first, last = int(closed[0]), int(closed[-1])
    spec = {"close_at": round(float(t[first] + t[max(first - 1, 0)]) / 2, 6)}
    if last + 1 < plan.n_rows:
        spec["open_at"] = round(float(t[last] + t[last + 1]) / 2, 6)
    return spec

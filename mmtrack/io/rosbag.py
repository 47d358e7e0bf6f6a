"""ROS 2 bags (rosbag2) through ``rosbags``, the one module that imports it: the message
types (ROS 2 Humble's, plus the ``moveit_msgs`` a planner writes), writing a bag folder
atomically, and reading the messages of a bag back as plain data.

Reading uses the definitions a bag stores (MCAP bags of ROS 2 Iron and later, and every
bag mmtrack writes); a bag without them (the SQLite bags of Humble) is read with this
module's types. ``rosbags``' failures are re-raised as :class:`~mmtrack.errors.InputError`
(a bag that cannot be read) or :class:`~mmtrack.errors.IOFailure` (one that cannot be
written).
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import shutil
import tempfile
from collections.abc import Generator, Iterable
from dataclasses import dataclass, fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from mmtrack.errors import InputError, IOFailure

# moveit_msgs (humble branch of github.com/moveit/moveit_msgs), comments dropped
MOVEIT_MSGS = {
    "moveit_msgs/msg/DisplayTrajectory": """string model_id
moveit_msgs/RobotTrajectory[] trajectory
moveit_msgs/RobotState trajectory_start""",
    "moveit_msgs/msg/RobotTrajectory": """trajectory_msgs/JointTrajectory joint_trajectory
trajectory_msgs/MultiDOFJointTrajectory multi_dof_joint_trajectory""",
    "moveit_msgs/msg/RobotState": """sensor_msgs/JointState joint_state
sensor_msgs/MultiDOFJointState multi_dof_joint_state
moveit_msgs/AttachedCollisionObject[] attached_collision_objects
bool is_diff""",
    "moveit_msgs/msg/AttachedCollisionObject": """string link_name
moveit_msgs/CollisionObject object
string[] touch_links
trajectory_msgs/JointTrajectory detach_posture
float64 weight""",
    "moveit_msgs/msg/CollisionObject": """std_msgs/Header header
geometry_msgs/Pose pose
string id
object_recognition_msgs/ObjectType type
shape_msgs/SolidPrimitive[] primitives
geometry_msgs/Pose[] primitive_poses
shape_msgs/Mesh[] meshes
geometry_msgs/Pose[] mesh_poses
shape_msgs/Plane[] planes
geometry_msgs/Pose[] plane_poses
string[] subframe_names
geometry_msgs/Pose[] subframe_poses
byte ADD=0
byte REMOVE=1
byte APPEND=2
byte MOVE=3
byte operation""",
    "object_recognition_msgs/msg/ObjectType": "string key\nstring db",
}


def _typestore() -> Any:
    store = get_typestore(Stores.ROS2_HUMBLE)
    for name, text in MOVEIT_MSGS.items():
        store.register(get_types_from_msg(text, name))
    return store


TYPESTORE = _typestore()
T = TYPESTORE.types  # message classes by type name, e.g. T["sensor_msgs/msg/JointState"]


def stamp(t: float) -> Any:
    """``builtin_interfaces/Time`` of ``t`` [s] (rounded to the nanosecond)."""
    ns = round(t * 1e9)
    return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def duration(t: float) -> Any:
    """``builtin_interfaces/Duration`` of ``t`` [s]."""
    ns = round(t * 1e9)
    return T["builtin_interfaces/msg/Duration"](sec=ns // 10**9, nanosec=ns % 10**9)


def header(t: float, frame: str = "") -> Any:
    return T["std_msgs/msg/Header"](stamp=stamp(t), frame_id=frame)


def yaw_quaternion(theta: float) -> Any:
    """``geometry_msgs/Quaternion`` of a rotation by ``theta`` [rad] about z."""
    return T["geometry_msgs/msg/Quaternion"](
        x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2)
    )


def write_bag(
    folder: Path, topics: dict[str, str], messages: Iterable[tuple[str, float, Any]],
    overwrite: bool = False,
) -> int:  # fmt: skip
    """Write ``messages`` (topic, log time [s], message) as a rosbag2 folder (MCAP) at
    ``folder`` with the ``topics`` (name → message type); the number of messages.

    The bag is written next to ``folder`` and renamed into place: no partial bag is ever
    left under the name. An existing ``folder`` is replaced only with ``overwrite`` and
    only if it is a rosbag2 folder (``metadata.yaml``, no sub-folders)."""
    if folder.exists() or folder.is_symlink():
        _check_replaceable(folder, overwrite)
    parent = folder.resolve().parent
    try:
        scratch = Path(tempfile.mkdtemp(prefix=".mmtrack-bag-", dir=parent))
    except OSError as exc:
        raise IOFailure(f"{folder}: cannot write here ({exc.strerror})") from exc
    staged = scratch / folder.name
    try:
        count = _write(staged, topics, messages)
        if folder.exists():
            shutil.rmtree(folder)
        staged.rename(folder)
    except OSError as exc:
        raise IOFailure(f"{folder}: write failed ({exc.strerror or exc})") from exc
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return count


def _write(staged: Path, topics: dict[str, str], messages: Iterable[tuple[str, float, Any]]) -> int:
    count = 0
    with Writer(staged, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {
            topic: writer.add_connection(topic, msgtype, typestore=TYPESTORE)
            for topic, msgtype in topics.items()
        }
        for topic, t, message in messages:
            data = TYPESTORE.serialize_cdr(message, topics[topic])
            writer.write(connections[topic], round(t * 1e9), data)
            count += 1
    return count


def _check_replaceable(folder: Path, overwrite: bool) -> None:
    if not overwrite:
        raise IOFailure(f"{folder} exists: pass --force to replace it")
    if folder.is_symlink() or not folder.is_dir():
        raise IOFailure(f"{folder}: not a folder (a bag is a folder); refusing to replace it")
    if not is_bag(folder) or any(p.is_dir() for p in folder.iterdir()):
        raise IOFailure(f"{folder}: not a rosbag2 folder; refusing to replace it")


def is_bag(path: Path) -> bool:
    """Whether ``path`` is a rosbag2 folder (it holds a ``metadata.yaml``)."""
    return path.is_dir() and (path / "metadata.yaml").is_file()


@dataclass(frozen=True)
class BagMessage:
    """One message read from a bag, as plain data (mappings, lists, numbers, strings)."""

    topic: str
    msgtype: str
    log_time: float  # s
    data: dict[str, Any]


def read_messages(
    folder: Path, msgtypes: Iterable[str], topic: str | None = None
) -> Generator[BagMessage, None, None]:
    """The messages of a bag on ``topic`` (or on every topic of one of ``msgtypes``), in
    log-time order; types as ``pkg/msg/Name``."""
    wanted = set(msgtypes)
    try:
        with AnyReader([folder], default_typestore=TYPESTORE) as reader:
            chosen = [
                c for c in reader.connections
                if (c.topic == topic if topic else c.msgtype in wanted)
            ]  # fmt: skip
            if topic and chosen and chosen[0].msgtype not in wanted:
                raise InputError(
                    f"{folder}: topic {topic} holds {chosen[0].msgtype}, not one of "
                    f"{', '.join(sorted(wanted))}"
                )
            for connection, log_time, raw in reader.messages(connections=chosen):
                message = reader.deserialize(raw, connection.msgtype)
                yield BagMessage(
                    connection.topic, connection.msgtype, log_time * 1e-9, plain(message)
                )
    except (AnyReaderError, KeyError, ValueError, OSError) as exc:  # rosbags' own errors
        raise InputError(f"{folder}: cannot read the bag ({exc})") from None


def first_message(folder: Path, msgtypes: Iterable[str], topic: str | None) -> BagMessage | None:
    """The first message :func:`read_messages` gives (the bag closed again), or None."""
    with contextlib.closing(read_messages(folder, msgtypes, topic)) as messages:
        return next(messages, None)


def bag_topics(folder: Path) -> dict[str, str]:
    """Topic → message type of every connection of a bag."""
    try:
        with AnyReader([folder], default_typestore=TYPESTORE) as reader:
            return {c.topic: c.msgtype for c in reader.connections}
    except (AnyReaderError, KeyError, ValueError, OSError) as exc:
        raise InputError(f"{folder}: cannot read the bag ({exc})") from None


def plain(message: Any) -> Any:
    """A deserialized message as nested dicts and lists (arrays as lists of floats)."""
    if is_dataclass(message):
        return {f.name: plain(getattr(message, f.name)) for f in fields(message)}
    if isinstance(message, np.ndarray):
        return message.tolist()
    if isinstance(message, list | tuple):
        return [plain(m) for m in message]
    return message


def bag_sha256(folder: Path) -> str:
    """SHA-256 over a bag folder's files (names and bytes, in name order): the input's hash."""
    digest = hashlib.sha256()
    try:
        for path in sorted(p for p in folder.iterdir() if p.is_file()):
            digest.update(path.name.encode() + b"\0")
            with path.open("rb") as stream:
                for block in iter(lambda: stream.read(1 << 20), b""):
                    digest.update(block)
    except OSError as exc:
        raise InputError(f"{folder}: cannot read the bag ({exc.strerror})") from None
    return digest.hexdigest()

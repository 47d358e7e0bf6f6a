"""The robot a reference was made for, carried in its file.

A reference retimed for one robot and tracked with another is silently wrong (a UR10
reference tracked with the shipped UR5: 255 mm EE error, exit 0). So every reference and
run file records its robot: the robot YAML as resolved (``robot_config``, JSON) and the
arm URDF's text (``robot_urdf``). ``mmtrack simulate REF.h5`` rebuilds that robot; a
``--robot`` that is not the same robot is refused.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from mmtrack.config import from_dict, to_dict
from mmtrack.errors import IOFailure
from mmtrack.model.robot import RobotConfig, RobotModel


def robot_record(robot: RobotModel) -> dict[str, str]:
    """The root attributes that carry ``robot``: its config (JSON) and URDF text."""
    try:
        urdf = robot.urdf_text
    except OSError as exc:
        raise IOFailure(f"{robot.urdf}: cannot read the URDF ({exc.strerror})") from exc
    return {"robot_config": json.dumps(to_dict(robot.config)), "robot_urdf": urdf}


def robot_from_record(meta: dict[str, Any], source: str) -> RobotModel | None:
    """The robot a file recorded (None for files written before 0.3, which hold none)."""
    config, urdf = meta.get("robot_config"), meta.get("robot_urdf")
    if not config or not urdf:
        return None
    try:
        data = json.loads(config)
    except ValueError as exc:
        raise IOFailure(f"{source}: damaged robot record ({exc})") from exc
    return RobotModel(from_dict(RobotConfig, data, "robot_config"), urdf_text=str(urdf))


def robot_fingerprint(robot: RobotModel) -> str:
    """Same for two robots exactly when their model and limits are (the URDF's file name
    aside): a SHA-256 of the resolved config and the URDF text."""
    config = to_dict(robot.config)
    config.pop("urdf", None)
    text = json.dumps(config, sort_keys=True) + "\n" + robot.urdf_text
    return hashlib.sha256(text.encode()).hexdigest()

"""What every replanning step works with: the robot, its retiming limits, its spheres and
the options."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mmtrack.model.collision import RobotSpheres, robot_spheres
from mmtrack.model.robot import RobotModel
from mmtrack.model.trajectory import PHASES, Reference
from mmtrack.plan.retime import RetimeConfig, limited_robot
from mmtrack.replan.config import ReplanConfig

MIN_SPEED = 0.1  # m/s, below this the slowdown's slope is that of this speed


@dataclass(frozen=True)
class ReplanContext:
    """``limited``: the robot with the limits a reference is retimed to (headroom and
    feedback margin off, :func:`mmtrack.plan.retime.limited_robot`)."""

    robot: RobotModel
    limited: RobotModel
    spheres: RobotSpheres
    config: ReplanConfig
    retime: RetimeConfig

    @classmethod
    def of(cls, robot: RobotModel, config: ReplanConfig, retime: RetimeConfig) -> ReplanContext:
        return cls(robot, limited_robot(robot, retime), robot_spheres(robot), config, retime)

    @property
    def braking(self) -> float:
        """The deceleration [m/s²] a slowdown brakes (and speeds up again) with: 80 % of the
        base's limit."""
        return 0.8 * self.robot.limits.base_v_dot

    def recovery(self, speed: float) -> float:
        """The old time [s] it takes at most to get back to full speed from a standstill
        driving at up to ``speed`` [m/s], and the smoothing's."""
        return max(speed, MIN_SPEED) / self.braking + 0.6


def motion_end(reference: Reference) -> int:
    """The sample after the reference's motion (one sample at rest included)."""
    moving = np.flatnonzero(reference.phase < PHASES.index("settle"))
    return int(moving[-1]) + 2 if moving.size else 0

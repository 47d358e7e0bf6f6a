"""When a run ends: at the reference's end if the robot has settled on its final pose, else
after a tail that goes on tracking that pose (held at rest, phase ``tail``) until the robot
has settled there or a time cap has passed.

A robot *settled* on the goal is within the tolerances of :class:`GoalConfig` (end-effector
position, base position and heading, base and joint speeds) for ``dwell`` seconds in a row,
on its true state. A reference that ends in motion (cut short) gets no tail. The outcome is one event of the run, ``goal_reached`` or
``goal_not_reached`` (with the reason), which the run statistics report.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Self

import numpy as np
from pydantic import Field, model_validator

from mmtrack.config import ConfigModel, NonNegative, Positive
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout
from mmtrack.model.trajectory import REST_RATES, Reference

MAX_TAIL_S = 600.0  # a longer tail is a mistake (bounded work)
AT_REST = 1e-9  # a reference whose final rates are all below this ends at rest
REACHED, NOT_REACHED = "goal_reached", "goal_not_reached"  # the run's goal event
STALL_SPEED = 1e-3  # base [m/s, rad/s] and joint [rad/s] speeds below this: the robot is still


class GoalConfig(ConfigModel):
    """When the robot has reached the reference's final pose, and how long to wait for it.

    max_tail : time the loop may go on past the reference's end [s]; 0 ends every run
        with the reference
    ee_tolerance, base_tolerance : end-effector and base position error [m]
    heading_tolerance : base heading error [rad]
    base_speed_tolerance : |v| [m/s] and |ω| [rad/s]; joint_speed_tolerance : |q̇| [rad/s]
    dwell : time the robot must stay within every tolerance [s]
    stall_time : a robot still (every speed below 1e-3) this long [s] outside the
        tolerances ends the run: it will not get there (a steady-state offset)
    max_steps : end every run after this many control periods (None: no cut); the
        controller still sees the whole reference, so a cut run tracks exactly like the
        start of the whole one (comparisons of slow controllers on the first periods)
    """

    max_tail: NonNegative = 10.0
    ee_tolerance: Positive = 0.005
    base_tolerance: Positive = 0.05
    heading_tolerance: Positive = 0.05
    base_speed_tolerance: Positive = 0.02
    joint_speed_tolerance: Positive = 0.05
    dwell: Positive = 0.2
    stall_time: Positive = 1.0
    max_steps: Annotated[int, Field(ge=1)] | None = None

    @model_validator(mode="after")
    def _check(self) -> Self:
        if self.max_tail > MAX_TAIL_S:
            raise ValueError(f"max_tail must be at most {MAX_TAIL_S:.0f} s")
        if max(self.dwell, self.stall_time) > 10.0:
            raise ValueError("dwell and stall_time must be at most 10 s")
        return self


class GoalMonitor:
    """Watches the true state over the last samples of a reference and its tail."""

    def __init__(self, cfg: GoalConfig, robot: RobotModel, reference: Reference) -> None:
        self.cfg, self.robot = cfg, robot
        self.layout = StateLayout(robot.n_arm)
        self.end = len(reference.t) - 1  # the reference's last sample
        last = np.concatenate([np.ravel(getattr(reference, name)[-1]) for name in REST_RATES])
        self.ends_at_rest = bool(np.abs(last).max() <= AT_REST)
        tail = cfg.max_tail if self.ends_at_rest else 0.0  # a pose held in motion is no goal
        self.tail_samples = math.ceil(tail / reference.dt - 1e-9)
        self.dwell_samples = max(1, round(cfg.dwell / reference.dt))
        self.stall_samples = max(1, round(cfg.stall_time / reference.dt))
        self.still = 0  # samples in a row with the robot still
        self.base_goal = reference.base[-1]
        self.ee_goal = reference.ee[-1, :3]
        self.streak = 0

    def at_goal(self, x: np.ndarray) -> bool:
        """Whether state ``x`` (plant layout) is within every tolerance of the final pose."""
        cfg, L = self.cfg, self.layout
        pose, twist = x[L.pose], x[L.twist]
        heading = abs(math.remainder(float(pose[2] - self.base_goal[2]), 2 * math.pi))
        if (
            np.linalg.norm(pose[:2] - self.base_goal[:2]) > cfg.base_tolerance
            or heading > cfg.heading_tolerance
            or np.abs(twist).max() > cfg.base_speed_tolerance
            or np.abs(x[L.qd]).max() > cfg.joint_speed_tolerance
        ):
            return False
        ee = self.robot.ee_pose(pose, x[L.q]).translation
        return bool(np.linalg.norm(ee - self.ee_goal) <= cfg.ee_tolerance)

    def observe(self, k: int, x: np.ndarray) -> None:
        """The true state at sample ``k`` (every sample, in order)."""
        if k > self.end - self.dwell_samples:
            self.streak = self.streak + 1 if self.at_goal(x) else 0
        if k > self.end - self.stall_samples:
            L = self.layout
            speed = max(np.abs(x[L.twist]).max(), np.abs(x[L.qd]).max())
            self.still = self.still + 1 if speed <= STALL_SPEED else 0

    @property
    def settled(self) -> bool:
        return self.streak >= self.dwell_samples

    @property
    def stalled(self) -> bool:
        return not self.settled and self.still >= self.stall_samples

    def finished(self, k: int, stopped: bool) -> bool:
        """Whether sample ``k`` is the run's last: from the reference's end on, once the
        robot has settled, has stalled outside the tolerances, a controlled stop has held it,
        or the tail's cap is reached."""
        if self.cfg.max_steps is not None and k >= self.cfg.max_steps - 1:
            return True
        done = self.settled or self.stalled or stopped
        return k >= self.end and (done or k >= self.end + self.tail_samples)

    def outcome(self, k: int, t: float, stopped: bool) -> dict[str, Any]:
        """The run's goal event at its last sample ``k``, time ``t`` [s]."""
        if k < self.end:  # cut by max_steps
            return {"event": NOT_REACHED, "t": t, "reason": f"cut after {k + 1} steps"}
        if self.settled:
            return {"event": REACHED, "t": t}
        if stopped:
            reason = "controlled stop"
        elif self.stalled:
            reason = "at rest outside the goal's tolerance"
        elif not self.ends_at_rest:
            reason = "the reference ends in motion (no final pose to settle on)"
        else:
            reason = f"not settled within {self.cfg.max_tail:g} s past the reference's end"
        return {"event": NOT_REACHED, "t": t, "reason": reason}

"""Limit usage of a sampled motion: one place that knows every limit of the robot.

Usage is ``|value| / limit`` per sample; 1.0 means exactly at the limit. The
names are stable (reports, JSON and tests use them): ``joint_position:<joint>`` (distance
from mid-range over half the range: 1.0 at either limit), ``joint_velocity:<joint>``,
``joint_acceleration:<joint>``, ``joint_torque:<joint>``, ``base_v``,
``base_omega``, ``base_v_dot``, ``base_omega_dot``, ``wheel_speed``,
``tool_speed``, and inside the grasp/place windows ``window_base_v`` and
``window_joint_velocity``; the jerk limits (:func:`jerk_usage`, over a control period)
``base_v_ddot``, ``base_omega_ddot``, ``joint_jerk:<joint>``.

Two kinds: *hardware* limits (what the robot's controller or safety system enforces:
joint positions, speeds and torques, the tool speed, the base twist, its accelerations and
the wheel speeds) and *planning* limits (:data:`PLANNING_LIMITS`: bounds the retimed
reference keeps so that the motion is smooth; a closed loop exceeds them when its feedback
accelerates on top of a time-optimal reference). A run's ``violations`` are the hardware
limits it exceeds; the planning limits it exceeds are listed apart.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Self

import numpy as np
from pydantic import model_validator

from mmtrack.config import ConfigModel
from mmtrack.model.robot import Limits

JERK_LIMITS = ("joint_jerk", "base_v_ddot", "base_omega_ddot")
"""Jerk limit kinds: reported over a control period, not yet enforced."""
PLANNING_LIMITS = ("joint_acceleration", *JERK_LIMITS)
"""Limit kinds (the part of a usage name before ``:``) that bound the plan, not the
hardware: a UR arm has no joint acceleration or jerk limit of its own (its motion is
bounded by the torques and speeds), and the base jerk bounds are smoothness defaults."""


def is_jerk_limit(name: str) -> bool:
    """Whether the usage ``name`` (``joint_jerk:elbow_joint``, ``base_v_ddot``) is a jerk limit."""
    return name.split(":", 1)[0] in JERK_LIMITS


def is_planning_limit(name: str) -> bool:
    """Whether the usage ``name`` (``joint_acceleration:elbow_joint``) is a planning limit."""
    return name.split(":", 1)[0] in PLANNING_LIMITS


class WindowLimits(ConfigModel):
    """Slower bounds inside the grasp and place windows.

    Attributes
    ----------
    base_speed : base speed bound [m/s]
    joint_speed_scale : fraction of the arm joint velocity limits
    """

    base_speed: float = 0.3
    joint_speed_scale: float = 1.0

    @model_validator(mode="after")
    def _check(self) -> Self:
        if self.base_speed <= 0 or not 0 < self.joint_speed_scale <= 1:
            raise ValueError("window base_speed must be > 0 and joint_speed_scale in (0, 1]")
        return self


@dataclass(frozen=True)
class MotionSamples:
    """A motion sampled in time: K rows (arm arrays K × n, wheel speeds K × 2 right/left).
    A limit whose samples are None is not checked (a run records no tool speed)."""

    v: np.ndarray
    omega: np.ndarray
    v_dot: np.ndarray
    omega_dot: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    wheel_speed: np.ndarray
    qdd: np.ndarray | None = None
    tool_speed: np.ndarray | None = None
    in_window: np.ndarray | None = None
    q: np.ndarray | None = None  # joint positions [rad]: usage |q − mid| / half-range


def usage_series(
    lim: Limits, joints: tuple[str, ...], m: MotionSamples, window: WindowLimits
) -> dict[str, np.ndarray]:
    """Per-sample usage of every limit ``m`` has samples of (fractions, K each)."""
    out: dict[str, np.ndarray] = {}
    if m.q is not None and lim.joint_position_lower and lim.joint_position_upper:
        lower, upper = np.asarray(lim.joint_position_lower), np.asarray(lim.joint_position_upper)
        mid, half = 0.5 * (upper + lower), 0.5 * (upper - lower)
        for j, name in enumerate(joints):  # 100 % at either limit, 0 % mid-range
            out[f"joint_position:{name}"] = np.abs(m.q[:, j] - mid[j]) / half[j]
    for j, name in enumerate(joints):
        out[f"joint_velocity:{name}"] = np.abs(m.qd[:, j]) / lim.joint_velocity[j]
        if m.qdd is not None:
            out[f"joint_acceleration:{name}"] = np.abs(m.qdd[:, j]) / lim.joint_acceleration[j]
        out[f"joint_torque:{name}"] = np.abs(m.tau[:, j]) / lim.joint_torque[j]
    out["base_v"] = np.abs(m.v) / lim.base_v
    out["base_omega"] = np.abs(m.omega) / lim.base_omega
    out["base_v_dot"] = np.abs(m.v_dot) / lim.base_v_dot
    out["base_omega_dot"] = np.abs(m.omega_dot) / lim.base_omega_dot
    out["wheel_speed"] = np.abs(m.wheel_speed).max(axis=1) / lim.wheel_speed
    if m.tool_speed is not None:
        out["tool_speed"] = m.tool_speed / lim.tool_speed
    if m.in_window is not None:
        inside = m.in_window.astype(bool)
        out["window_base_v"] = np.where(inside, np.abs(m.v) / window.base_speed, 0.0)
        scaled = np.abs(m.qd) / (np.asarray(lim.joint_velocity) * window.joint_speed_scale)
        out["window_joint_velocity"] = np.where(inside, scaled.max(axis=1), 0.0)
    return out


def jerk_usage(
    lim: Limits,
    joints: tuple[str, ...],
    dt: float,
    base_acceleration: np.ndarray,
    qdd: np.ndarray,
    lag: int = 1,
) -> dict[str, np.ndarray]:
    """Usage of the jerk limits over each period ``dt`` [s] of samples of the base
    accelerations ``(v̇, ω̇)`` (K, 2) and joint accelerations (K, n): the change from one
    sample to the one ``lag`` samples later (``dt`` apart) over ``dt`` (K values, the first
    ``lag`` 0). Only the jerk limits ``lim`` has (they are optional)."""

    def rate(x: np.ndarray) -> np.ndarray:
        change = np.abs(x[lag:] - x[:-lag]) / dt
        return np.concatenate((np.zeros((min(lag, len(x)), *x.shape[1:])), change))

    out = {}
    base = rate(base_acceleration)
    for k, (name, limit) in enumerate(
        (("base_v_ddot", lim.base_v_ddot), ("base_omega_ddot", lim.base_omega_ddot))
    ):
        if limit is not None:
            out[name] = base[:, k] / limit
    if lim.joint_jerk is not None:
        arm = rate(qdd)
        for j, joint in enumerate(joints):
            out[f"joint_jerk:{joint}"] = arm[:, j] / lim.joint_jerk[j]
    return out


def peak_usage(series: dict[str, np.ndarray]) -> dict[str, float]:
    """Largest usage of each limit."""
    return {k: float(np.max(v)) if v.size else 0.0 for k, v in series.items()}


def active_limits(
    t: np.ndarray, series: dict[str, np.ndarray], threshold: float = 0.98, gap: float = 0.05
) -> list[tuple[float, float, str]]:
    """Intervals ``(t_start, t_end, limit)`` where the most used limit is above ``threshold``.

    Intervals of the same limit less than ``gap`` [s] apart are merged.
    """
    names = list(series)
    stacked = np.vstack([series[n] for n in names])
    top = np.argmax(stacked, axis=0)
    active = stacked[top, np.arange(t.size)] >= threshold
    intervals: list[tuple[float, float, str]] = []
    start = None
    for k in range(t.size + 1):
        same = k < t.size and active[k] and start is not None and top[k] == top[start]
        if start is not None and not same:
            name = names[top[start]]
            if intervals and intervals[-1][2] == name and t[start] - intervals[-1][1] <= gap:
                intervals[-1] = (intervals[-1][0], float(t[k - 1]), name)
            else:
                intervals.append((float(t[start]), float(t[k - 1]), name))
            start = None
        if k < t.size and active[k] and start is None:
            start = k
    return intervals

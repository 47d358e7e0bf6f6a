"""Data types that flow through mmtrack: the geometric :class:`Plan` and the timed :class:`Reference`.

Units are SI throughout: positions [m], angles [rad], time [s]. Poses of the
part and stations are a position ``(x, y, z)`` [m] and roll-pitch-yaw ``rpy`` [rad]
in the world frame. Arrays are read-only views once inside a frozen dataclass.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

PLAN_PHASES = ("approach", "grasp", "lift", "transport", "place", "retreat")
"""Phases a plan's rows may have."""
PHASES = (*PLAN_PHASES, "settle", "tail")
"""Phases of a reference: the plan's, then ``settle`` (the robot brought to rest at the end),
then, in a run, ``tail`` (the final pose held past the reference's end until the robot has
settled there, :mod:`mmtrack.sim.goal`)."""
REST_RATES = ("v", "omega", "v_dot", "omega_dot", "qd", "qdd", "wheel_speed")
"""Reference fields that are zero while a pose is held."""


@dataclass(frozen=True)
class Pose:
    """World pose: position [m] and roll-pitch-yaw [rad]."""

    position: tuple[float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Part:
    """The part to pick: its mass [kg] (None if unknown) and its pose."""

    pose: Pose
    mass: float | None = None


@dataclass(frozen=True)
class Station:
    """A pick or place station, for reports and plots."""

    name: str
    pose: Pose
    size: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class Plan:
    """A validated geometric pick-and-transport plan, one row per waypoint.

    Attributes
    ----------
    base : (K, 3) array
        Base pose ``x, y, θ`` [m, m, rad], θ unwrapped (continuous).
    q : (K, n) array
        Arm joint positions [rad], columns in ``joint_names`` order (chain order).
    gripper : (K,) int array
        0 open, 1 closed.
    t : (K,) array or None
        Planner time stamps [s]; None for an untimed plan (retiming ignores them).
    phase : tuple of str
        Phase of each row, one of :data:`PHASES`.
    grasp_window, place_window : (first_row, last_row) or None
        Rows where the gripper must stay on the part (pick) and on the place pose.
    row_labels : tuple of str
        Where each row is in its file (``line 12``, ``columns.x[3]``), for messages.
    """

    base: np.ndarray
    q: np.ndarray
    gripper: np.ndarray
    joint_names: tuple[str, ...]
    phase: tuple[str, ...]
    t: np.ndarray | None = None
    grasp_window: tuple[int, int] | None = None
    place_window: tuple[int, int] | None = None
    part: Part | None = None
    stations: tuple[Station, ...] = ()
    allow_reverse: bool = False
    notes: str = ""
    source: str = "<memory>"
    row_labels: tuple[str, ...] = ()

    @property
    def n_rows(self) -> int:
        return int(self.base.shape[0])

    def where(self, row: int) -> str:
        """``source: label`` of a row, as the importer's messages name it."""
        label = self.row_labels[row] if row < len(self.row_labels) else f"row {row}"
        return f"{self.source}: {label}"


@dataclass(frozen=True)
class Reference:
    """A retimed reference sampled at a fixed period ``dt``.

    Attributes
    ----------
    t : (K,) [s]
    base : (K, 3) base pose ``x, y, θ`` [m, m, rad]
    v, omega, v_dot, omega_dot : (K,) base twist [m/s, rad/s] and its rate [m/s², rad/s²]
    q, qd, qdd : (K, n) arm joints [rad, rad/s, rad/s²]
    tau : (K, n) feed-forward joint torques [N m] from the coupled inverse dynamics
    ee : (K, 7) end-effector pose, position [m] and quaternion ``(x, y, z, w)``
    wheel_speed : (K, 2) right/left wheel speeds [rad/s]
    gripper : (K,) 0/1, phase : (K,) indices into :data:`PHASES`
    s : (K,) path parameter (chord length of the plan)
    grasp_window, place_window : (t_start, t_end) [s] or None
    usage : peak usage (fraction of the limit) per limit name, checked on a dense grid
    """

    dt: float
    t: np.ndarray
    base: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    v_dot: np.ndarray
    omega_dot: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    ee: np.ndarray
    wheel_speed: np.ndarray
    gripper: np.ndarray
    phase: np.ndarray
    s: np.ndarray
    joint_names: tuple[str, ...]
    grasp_window: tuple[float, float] | None = None
    place_window: tuple[float, float] | None = None
    usage: dict[str, float] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def rows(self, index: np.ndarray) -> Reference:
        """The samples at ``index`` (indices into this reference's samples)."""
        K = len(self.t)
        picked = {
            f.name: getattr(self, f.name)[index]
            for f in dataclasses.fields(self)
            if isinstance(getattr(self, f.name), np.ndarray) and len(getattr(self, f.name)) == K
        }
        return dataclasses.replace(self, **picked)

    def held(self, samples: int) -> Reference:
        """This reference and ``samples`` more holding its final pose at rest (phase ``tail``),
        one period ``dt`` apart."""
        if samples <= 0:
            return self
        K = len(self.t)
        out = self.rows(np.r_[np.arange(K), np.full(samples, K - 1)])
        t = np.r_[self.t, self.t[-1] + self.dt * np.arange(1, samples + 1)]
        phase = out.phase.copy()
        phase[K:] = PHASES.index("tail")
        rest = {}
        for name in REST_RATES:
            values = getattr(out, name).copy()
            values[K:] = 0.0
            rest[name] = values
        return dataclasses.replace(out, t=t, phase=phase, **rest)

"""Generator of USC-style pick-and-transport plans (Thakar et al. 2018).

The base drives a path of straight lines and arcs past a station without
stopping; the arm goes from its transport pose to a pre-grasp pose above the
part, descends, keeps the flange on the part *while the base moves* during the
grasp window (inverse kinematics at every row), lifts and folds back. A
``pick_place`` plan then puts the part down at a second station the same way.

Everything is laid out along the base arc length σ [m]; the nominal time of a
row is σ / ``base_speed`` (retiming replaces it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Self

import numpy as np
import pinocchio as pin
from pydantic import model_validator

from mmtrack.choices import GENERATOR_SHAPES
from mmtrack.config import ConfigModel
from mmtrack.errors import InputError
from mmtrack.model.robot import RobotModel
from mmtrack.model.trajectory import Part, Plan, Pose, Station
from mmtrack.plan.blends import ends_curved, ends_with, smoothstep, starts_curved, starts_with
from mmtrack.plan.files import MAX_PLAN_ROWS
from mmtrack.plan.ik import first_solution, solve_ik

SHAPES = GENERATOR_SHAPES
IK_TOLERANCE = 1e-10  # SE(3) log error: rows 0.2 mm apart must not differ by IK noise


class GeneratorConfig(ConfigModel):
    """Parameters of a generated plan (SI units).

    Attributes
    ----------
    shape : "straight", "curved" or "pick_place"
    base_speed : nominal base speed for the plan's time column [m/s]
    station_distance : base arc length at which the part is abreast [m]; for
        ``curved``, the length of the straight run-in before the 90° left arc
        in the middle of which the station stands
    part_offset : lateral distance of the part from the arm mount, left positive [m]
    part_height : height of the grasp point [m]
    part_yaw : part yaw relative to the path heading [rad]
    part_mass : [kg]
    grasp_duration : time the flange stays on the part at ``base_speed`` [s]
    approach_height : pre-grasp and lift height above the part [m]
    arm_travel : base travel during each joint-space arm move [m]
    descend_travel : base travel during the descent and the lift [m]
    turn_radius : arc radius of the curved plans [m]
    place_distance : base travel from the pick to the place station (pick_place) [m]
    row_spacing : base travel between rows [m]
    """

    shape: str = "straight"
    base_speed: float = 0.3
    station_distance: float = 2.5
    part_offset: float = 0.6
    part_height: float = 0.8
    part_yaw: float = 0.0
    part_mass: float = 0.5
    grasp_duration: float = 1.0
    approach_height: float = 0.10
    arm_travel: float = 0.8
    descend_travel: float = 0.2
    turn_radius: float = 3.0
    place_distance: float = 3.0
    row_spacing: float = 0.02
    transport_pose: tuple[float, ...] | None = field(default=None)

    @model_validator(mode="after")
    def _check(self) -> Self:
        if self.shape not in SHAPES:
            raise ValueError(f"shape must be one of {', '.join(SHAPES)}, got {self.shape!r}")
        for name in (
            "base_speed",
            "grasp_duration",
            "arm_travel",
            "descend_travel",
            "turn_radius",
            "row_spacing",
            "station_distance",
            "place_distance",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive")
        return self


class BasePath:
    """A planar path of lines and left arcs, parametrized by arc length σ [m]."""

    def __init__(self, segments: list[tuple[float, float]]) -> None:
        # segments: (length [m], curvature [1/m]); the path starts at the origin heading +x
        self.segments = segments
        self.length = sum(length for length, _ in segments)

    def pose(self, sigma: float) -> np.ndarray:
        x = y = theta = 0.0
        remaining = sigma
        for length, kappa in self.segments:
            ds = min(remaining, length)
            if abs(kappa) < 1e-12:
                x += ds * math.cos(theta)
                y += ds * math.sin(theta)
            else:
                x += (math.sin(theta + kappa * ds) - math.sin(theta)) / kappa
                y -= (math.cos(theta + kappa * ds) - math.cos(theta)) / kappa
                theta += kappa * ds
            remaining -= ds
            if remaining <= 0:
                break
        return np.array([x, y, theta])


@dataclass
class _Task:
    """One pick or place: where along the path, and the world pose of the flange."""

    sigma_start: float  # the flange reaches the part here
    sigma_end: float  # and leaves it here
    target: pin.SE3
    closes: bool  # True: pick (gripper closes), False: place (opens)


def _station_pose(
    path: BasePath, sigma: float, cfg: GeneratorConfig, side: float, forward: float
) -> pin.SE3:
    """Part pose abreast of the arm mount (``forward`` ahead of the base origin) at σ."""
    x, y, theta = path.pose(sigma)
    c, s = math.cos(theta), math.sin(theta)
    lateral = side * cfg.part_offset
    position = np.array(
        [x + forward * c - lateral * s, y + forward * s + lateral * c, cfg.part_height]
    )
    rotation = pin.rpy.rpyToMatrix(0.0, 0.0, theta + cfg.part_yaw) @ pin.rpy.rpyToMatrix(
        math.pi, 0, 0
    )
    return pin.SE3(rotation, position)


def _layout(cfg: GeneratorConfig, forward: float) -> tuple[BasePath, list[_Task]]:
    hold = cfg.base_speed * cfg.grasp_duration
    lead = cfg.station_distance
    tail = cfg.arm_travel + cfg.descend_travel + 1.0
    if cfg.shape == "straight":
        path = BasePath([(lead + tail, 0.0)])
    elif cfg.shape == "curved":
        # straight run-in of station_distance, then a left 90° arc with the station at its middle
        arc = 0.5 * math.pi * cfg.turn_radius
        path = BasePath([(lead, 0.0), (arc, 1.0 / cfg.turn_radius), (tail, 0.0)])
        lead += 0.5 * arc
    else:
        path = BasePath([(lead + cfg.place_distance + tail, 0.0)])
    tasks = [
        _Task(lead - hold / 2, lead + hold / 2, _station_pose(path, lead, cfg, 1.0, forward), True)
    ]
    if cfg.shape == "pick_place":
        place = lead + cfg.place_distance
        needed = hold + 2 * (cfg.arm_travel + cfg.descend_travel)
        if cfg.place_distance < needed:
            raise InputError(f"generate: place_distance must be at least {needed:.2f} m")
        tasks.append(
            _Task(
                place - hold / 2,
                place + hold / 2,
                _station_pose(path, place, cfg, -1.0, forward),
                False,
            )
        )
    if tasks[0].sigma_start - cfg.descend_travel - cfg.arm_travel < 0:
        raise InputError("generate: station_distance too short for the approach")
    return path, tasks


def generate_plan(robot: RobotModel, cfg: GeneratorConfig) -> Plan:
    """Make a pick-and-transport :class:`Plan` for ``robot``.

    Raises
    ------
    InputError
        If a pose is unreachable or a joint limit would be violated.
    """
    transport = cfg.transport_pose or robot.config.poses.transport
    if transport is None:
        raise InputError("generate: the robot file has no poses.transport and none was given")
    q_transport = np.array(transport, dtype=float)
    if q_transport.shape != (robot.n_arm,):
        raise InputError(f"generate: transport pose needs {robot.n_arm} joint values")
    path, tasks = _layout(cfg, robot.config.base.mount.xyz[0])
    sigma = _row_positions(path, cfg)
    base = np.array([path.pose(s) for s in sigma])
    q = np.tile(q_transport, (sigma.size, 1))
    gripper = np.zeros(sigma.size, dtype=np.int8)
    phase = np.array(["approach"] * sigma.size, dtype=object)

    for task in tasks:
        s_lift = _arm_motion(robot, cfg, task, sigma, base, q, q_transport)
        window = (sigma >= task.sigma_start) & (sigma <= task.sigma_end)
        after = sigma > task.sigma_end
        if task.closes:
            gripper[sigma >= task.sigma_start] = 1
            phase[window] = "grasp"
            phase[after & (sigma <= s_lift)] = "lift"
            phase[sigma > s_lift] = "transport"
        else:
            gripper[after] = 0
            phase[window] = "place"
            phase[after] = "retreat"
    _check_limits(robot, q, sigma)
    t = sigma / cfg.base_speed
    part = Part(_pose_of(tasks[0].target), cfg.part_mass)
    notes = f"mmtrack generate --shape {cfg.shape} (base_speed {cfg.base_speed} m/s, grasp {cfg.grasp_duration} s)"

    def rows(name: str) -> tuple[int, int] | None:
        idx = np.flatnonzero(phase == name)
        return (int(idx[0]), int(idx[-1])) if idx.size else None

    return Plan(
        base=base,
        q=q,
        gripper=gripper,
        joint_names=robot.joint_names,
        phase=tuple(str(p) for p in phase),
        t=t,
        grasp_window=rows("grasp"),
        place_window=rows("place"),
        part=part,
        stations=_stations(cfg, tasks),
        notes=notes,
        source="<generated>",
    )


def _row_positions(path: BasePath, cfg: GeneratorConfig) -> np.ndarray:
    """Base arc length σ [m] of every row, ``row_spacing`` apart."""
    n_rows = max(2, round(path.length / cfg.row_spacing) + 1)
    if n_rows > MAX_PLAN_ROWS:
        raise InputError(
            f"generate: row_spacing {cfg.row_spacing:g} m over {path.length:.1f} m makes "
            f"{n_rows:,} rows (at most {MAX_PLAN_ROWS:,})"
        )
    return np.linspace(0.0, path.length, n_rows)


STATION_SIDE = 0.4  # m, the square table each part stands on
PART_ABOVE_TABLE = 0.05  # m, from the table top to the grasp point


def _stations(cfg: GeneratorConfig, tasks: list[_Task]) -> tuple[Station, ...]:
    """A table under each pick or place target, for reports and plots."""
    table = cfg.part_height - PART_ABOVE_TABLE
    return tuple(
        Station(
            f"station_{k}",
            Pose(
                (float(task.target.translation[0]), float(task.target.translation[1]), table),
                (0.0, 0.0, _pose_of(task.target).rpy[2]),
            ),
            (STATION_SIDE, STATION_SIDE, table),
        )
        for k, task in enumerate(tasks)
    )


def _pose_of(M: pin.SE3) -> Pose:
    rpy = pin.rpy.matrixToRpy(M.rotation)
    return Pose(
        (float(M.translation[0]), float(M.translation[1]), float(M.translation[2])),
        (float(rpy[0]), float(rpy[1]), float(rpy[2])),
    )


def _arm_motion(
    robot: RobotModel,
    cfg: GeneratorConfig,
    task: _Task,
    sigma: np.ndarray,
    base: np.ndarray,
    q: np.ndarray,
    q_transport: np.ndarray,
) -> float:
    """Fill ``q`` for one pick/place: move, descend, hold, lift, fold back. Returns σ of the lift end."""
    s_pre = task.sigma_start - cfg.descend_travel
    s_lift = task.sigma_end + cfg.descend_travel

    def above(height: float) -> pin.SE3:
        offset = np.array([0.0, 0.0, cfg.approach_height * height])
        return pin.SE3(task.target.rotation, task.target.translation + offset)

    # descent, hold and lift: the flange follows the part's vertical line in the world
    cartesian = np.flatnonzero((sigma >= s_pre) & (sigma <= s_lift))
    q_prev = first_solution(robot, base[cartesian[0]], above(1.0), q_transport, IK_TOLERANCE)
    for i in cartesian:
        s = sigma[i]
        if s <= task.sigma_start:
            height = 1.0 - float(smoothstep((s - s_pre) / (task.sigma_start - s_pre)))
        elif s <= task.sigma_end:
            height = 0.0
        else:
            height = float(smoothstep((s - task.sigma_end) / (s_lift - task.sigma_end)))
        q[i] = solve_ik(robot, base[i], above(height), q_prev, tol=IK_TOLERANCE)
        if i != cartesian[0] and np.abs(q[i] - q_prev).max() > 0.5:
            raise InputError(
                f"generate: arm changes branch at base pose {np.round(base[i], 3).tolist()}"
            )
        q_prev = q[i]
    _join_moves(robot, cfg, sigma, base, q, q_transport, cartesian, (s_pre, s_lift))
    return s_lift


def _join_moves(
    robot: RobotModel,
    cfg: GeneratorConfig,
    sigma: np.ndarray,
    base: np.ndarray,
    q: np.ndarray,
    q_transport: np.ndarray,
    cartesian: np.ndarray,
    ends: tuple[float, float],
) -> None:
    """Fill ``q`` for the joint-space moves from the transport pose to the Cartesian rows
    ``cartesian`` (σ from ``ends[0]`` to ``ends[1]``) and back."""
    s_pre, s_lift = ends
    # joined with the Cartesian phase's joint velocity and curvature (C2: a velocity jump
    # would be an infinite acceleration at any base speed, a curvature jump an infinite
    # jerk, and a dense plan keeps the kink the spline of a coarse one smooths)
    first, last = cartesian[0], cartesian[-1]
    s_move = s_pre - cfg.arm_travel
    move = (sigma >= s_move) & (sigma < s_pre)
    span = sigma[first] - s_move
    u = ((sigma[move] - s_move) / span)[:, None]
    rate = _arm_rate(robot, sigma, base, q[first], first)
    curve = _curvature(sigma, q, cartesian[:4])
    q[move] = (
        q_transport
        + (q[first] - q_transport) * smoothstep(u)
        + span * rate * ends_with(u)
        + span**2 * curve * ends_curved(u)
    )
    back = (sigma > s_lift) & (sigma <= s_lift + cfg.arm_travel)
    span = s_lift + cfg.arm_travel - sigma[last]
    u = ((sigma[back] - sigma[last]) / span)[:, None]
    rate = _arm_rate(robot, sigma, base, q[last], last)
    curve = _curvature(sigma, q, cartesian[-1:-5:-1])
    q[back] = (
        q[last]
        + (q_transport - q[last]) * smoothstep(u)
        + span * rate * starts_with(u)
        + span**2 * curve * starts_curved(u)
    )


def _curvature(sigma: np.ndarray, q: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``d²q/dσ²`` [rad/m²] at ``rows[0]`` from it and the next three rows (one-sided,
    second order: ``(2 q₀ − 5 q₁ + 4 q₂ − q₃) / h²``, rows evenly spaced)."""
    if rows.size < 4:
        return np.zeros(q.shape[1])
    h = sigma[rows[1]] - sigma[rows[0]]
    return (2 * q[rows[0]] - 5 * q[rows[1]] + 4 * q[rows[2]] - q[rows[3]]) / h**2


def _arm_rate(
    robot: RobotModel, sigma: np.ndarray, base: np.ndarray, q: np.ndarray, row: int
) -> np.ndarray:
    """``dq/dσ`` [rad/m] that holds the flange still in the world while the base drives on
    at row ``row`` (the Cartesian phase's ends, where the vertical motion is at rest)."""
    lo, hi = max(row - 1, 0), min(row + 1, len(sigma) - 1)
    curvature = (base[hi, 2] - base[lo, 2]) / (sigma[hi] - sigma[lo])
    J = robot.ee_jacobian(base[row], q)  # least squares: the minimum-norm rate of a 7-DOF arm
    flange = J[:, :3] @ np.array([1.0, 0.0, curvature])
    return -np.linalg.lstsq(J[:, 3:], flange, rcond=None)[0]


def _check_limits(robot: RobotModel, q: np.ndarray, sigma: np.ndarray) -> None:
    for j, name in enumerate(robot.joint_names):
        bad = np.flatnonzero((q[:, j] < robot.q_lower[j]) | (q[:, j] > robot.q_upper[j]))
        if bad.size:
            raise InputError(
                f"generate: joint {name} outside its limits at σ = {sigma[bad[0]]:.2f} m"
            )

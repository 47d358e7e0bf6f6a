"""Clearance between the robot's collision spheres and obstacles (computed here only).

The robot is a set of spheres fixed to frames (links and base footprint, from
the robot YAML). Clearance of a sphere to an obstacle is the signed distance
between their surfaces (negative: penetration depth). Each function also
returns the unit normal pointing from the obstacle to the sphere centre, the
gradient of the distance with respect to the centre.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Self

import numpy as np
import pinocchio as pin
from pydantic import Field, model_validator

from mmtrack.config import ConfigModel
from mmtrack.model.robot import RobotModel

SHAPES = ("sphere", "cylinder", "box")
ANCHORS = ("path", "grasp")
LEAD_TO = ("centre", "contact")


class Anchor(ConfigModel):
    """An obstacle placed relative to the plan instead of in world coordinates, so that a
    scenario means the same on every plan (placed by :meth:`Scenario.placed`).

    ``frame: path``: at ``arc_length`` [m] along the reference's base path (negative: from
    its end; with ``from_grasp``, from where the base is when the grasp window starts,
    negative before it), ``offset`` = (along, left, up) [m] in the path's frame there; it
    appears ``lead_time`` [s] before the reference base reaches that point (``lead_to:
    contact``: before the reference first brings the base's footprint, its spheres' reach,
    within reach of the obstacle: the warning the robot has before it would touch it, the
    same at any speed). With ``free_fraction`` (0–1) it stands that fraction of the way
    along the path's free stretches instead (``arc_length`` and ``from_grasp`` unused): the
    path less where the obstacle, at its offset, would stand within reach of the robot where
    it starts or ends or while the tool holds the part (grasp and place windows):
    an obstacle in the way before, between or after them, which a detour can get around
    without moving the base off the grasp (:mod:`mmtrack.sim.placement`). An anchored
    obstacle's ``velocity`` is in the anchor's frame too (a person crossing the path:
    ``(0, 1.4, 0)`` walks from its right to its left on any plan). ``frame: grasp``: at the
    part (the end effector where the grasp window starts), ``offset`` = (forward, left, up)
    [m] in the base's heading frame then; it appears ``lead_time`` before the grasp window
    starts. A box's ``yaw`` is relative to the frame's heading.
    """

    frame: str = "path"
    arc_length: float = 0.0
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lead_time: Annotated[float, Field(ge=0.0)] = 1.5
    from_grasp: bool = False
    free_fraction: Annotated[float, Field(ge=0.0, le=1.0)] | None = None
    lead_to: str = "centre"

    @model_validator(mode="after")
    def _check(self) -> Self:
        if self.frame not in ANCHORS:
            raise ValueError(f"anchor frame must be one of {', '.join(ANCHORS)}")
        if self.lead_to not in LEAD_TO:
            raise ValueError(f"anchor lead_to must be one of {', '.join(LEAD_TO)}")
        return self


class Obstacle(ConfigModel):
    """A sphere, a vertical cylinder or a box (yawed), possibly moving at constant velocity.

    ``position`` is the centre of the sphere/box, or the centre of the cylinder's
    base circle (the cylinder rises ``height`` above it). It is where the obstacle
    is at ``appears_at`` [s]; the controller knows nothing of it before then.
    """

    name: str = "obstacle"
    shape: str = "sphere"
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 0.2
    height: float = 1.0
    size: tuple[float, float, float] = (0.4, 0.4, 0.4)
    yaw: float = 0.0
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    appears_at: float = 0.0
    anchor: Anchor | None = None  # relative to the plan: replaces position and appears_at
    present: bool = True  # false: left out of the run (drawn per seed with scenario.vary)

    @property
    def extent(self) -> float:
        """Its horizontal reach [m] from ``position``: radius, or a box's half diagonal."""
        if self.shape == "box":
            return 0.5 * float(np.hypot(self.size[0], self.size[1]))
        return self.radius

    @model_validator(mode="after")
    def _check(self) -> Self:
        if self.shape not in SHAPES:
            raise ValueError(f"obstacle shape must be one of {', '.join(SHAPES)}")
        if self.radius <= 0 or self.height <= 0 or min(self.size) <= 0:
            raise ValueError("obstacle radius, height and size must be positive")
        return self


@dataclass(frozen=True)
class RobotSpheres:
    """Collision spheres: frame ids, offsets in the frame [m], radii [m], names."""

    frames: np.ndarray
    offsets: np.ndarray
    radii: np.ndarray
    names: tuple[str, ...]


def robot_spheres(robot: RobotModel) -> RobotSpheres:
    """The spheres of the robot YAML's ``collision`` section (frames must exist)."""
    frames, offsets, radii, names = [], [], [], []
    for sphere in robot.config.collision:  # frames checked when the robot was loaded
        frames.append(robot.model.getFrameId(sphere.frame))
        offsets.append(sphere.offset)
        radii.append(sphere.radius)
        names.append(sphere.name or sphere.frame)
    return RobotSpheres(
        np.array(frames, dtype=int),
        np.array(offsets, dtype=float).reshape(-1, 3),
        np.array(radii, dtype=float),
        tuple(names),
    )


def base_spheres(robot: RobotModel, spheres: RobotSpheres) -> np.ndarray:
    """Mask of the spheres fixed to the base (their frame hangs on the planar root joint,
    joint 1 of the model)."""
    return np.array([robot.model.frames[int(f)].parentJoint == 1 for f in spheres.frames])


def footprint_reach(robot: RobotModel) -> float:
    """How far [m] the base's spheres reach horizontally from the base frame."""
    spheres = robot_spheres(robot)
    base = base_spheres(robot, spheres)
    if not base.any():
        return 0.0
    return float((np.hypot(*spheres.offsets[base, :2].T) + spheres.radii[base]).max())


def sphere_centres(
    robot: RobotModel,
    spheres: RobotSpheres,
    base: np.ndarray,
    q: np.ndarray,
    jacobians: bool = False,
) -> tuple[np.ndarray, np.ndarray | None]:
    """World centres (k, 3) and, optionally, their Jacobians (k, 3, 3 + n) w.r.t. the
    generalized velocity (planar base in the body frame, then the arm joints)."""
    model, data = robot.model, robot.data
    q_full = robot.configuration(base, q)
    pin.framesForwardKinematics(model, data, q_full)
    centres = np.empty((len(spheres.radii), 3))
    J = np.empty((len(spheres.radii), 3, model.nv)) if jacobians else None
    if jacobians:
        pin.computeJointJacobians(model, data, q_full)
    for k, (frame, offset) in enumerate(zip(spheres.frames, spheres.offsets, strict=True)):
        M = data.oMf[int(frame)]
        centres[k] = M.translation + M.rotation @ offset
        if J is not None:
            Jf = pin.getFrameJacobian(model, data, int(frame), pin.LOCAL_WORLD_ALIGNED)
            r = M.rotation @ offset
            J[k] = Jf[:3] - pin.skew(r) @ Jf[3:]  # velocity of the offset point
    return centres, J


def sphere_mounts(robot: RobotModel, spheres: RobotSpheres) -> tuple[np.ndarray, np.ndarray]:
    """Where the spheres sit on the model: each one's joint (k,) and its centre (k, 3) [m]
    in that joint's frame (the frame placement and the offset folded together)."""
    frames = [robot.model.frames[int(f)] for f in spheres.frames]
    joints = np.array([f.parentJoint for f in frames])
    local = np.array([f.placement.act(o) for f, o in zip(frames, spheres.offsets, strict=True)])
    return joints, local


def sphere_centres_along(
    robot: RobotModel, mounts: tuple[np.ndarray, np.ndarray], base: np.ndarray, q: np.ndarray
) -> np.ndarray:
    """World centres (K, k, 3) [m] of the spheres on ``mounts`` (:func:`sphere_mounts`) at
    base poses ``base`` (K, 3) and joints ``q`` (K, n), all at once
    (:meth:`mmtrack.model.arm_chain.ArmKinematics.points`)."""
    mounted = robot.arm.points(q, *mounts)  # (K, k, 3) in the base frame
    c, s = np.cos(base[:, 2])[:, None], np.sin(base[:, 2])[:, None]
    x, y = mounted[..., 0], mounted[..., 1]
    world = np.stack((c * x - s * y, s * x + c * y, mounted[..., 2]), axis=-1)
    world[..., :2] += base[:, None, :2]
    return world


def distance(
    obstacle: Obstacle, t: float, centre: np.ndarray, radius: float
) -> tuple[float, np.ndarray]:
    """Signed surface distance [m] of a sphere to ``obstacle`` at time ``t``, and its gradient."""
    d, n = distances(obstacle, np.array([t]), np.asarray(centre, float)[None], np.array([radius]))
    return float(d[0]), n[0]


def distances(
    obstacle: Obstacle, t: np.ndarray, centres: np.ndarray, radii: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Signed surface distances [m] of M spheres to ``obstacle`` and their gradients
    (unit normals from the obstacle to the centres): times (M,), centres (M, 3), radii (M,)
    -> (M,), (M, 3). Inside a cylinder or box the nearest surface gives the normal."""
    p = np.asarray(obstacle.position) + np.outer(t - obstacle.appears_at, obstacle.velocity)
    if obstacle.shape == "sphere":
        d = centres - p
        norm = np.linalg.norm(d, axis=1)
        n = np.where((norm > 1e-12)[:, None], d / np.maximum(norm, 1e-12)[:, None], [0.0, 0.0, 1.0])
        return norm - obstacle.radius - radii, n
    if obstacle.shape == "box":
        c, s = np.cos(obstacle.yaw), np.sin(obstacle.yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        local = (centres - p) @ R
        half = 0.5 * np.asarray(obstacle.size)
        outside = local - np.clip(local, -half, half)
        norm = np.linalg.norm(outside, axis=1)
        normal = outside / np.maximum(norm, 1e-12)[:, None]
        depth = half - np.abs(local)
        inside = norm <= 1e-12
        axis = np.argmin(depth, axis=1)
        inner = np.zeros_like(local)
        inner[np.arange(len(local)), axis] = np.where(
            local[np.arange(len(local)), axis] >= 0, 1.0, -1.0
        )
        d = np.where(inside, -depth[np.arange(len(local)), axis], norm) - radii
        return d, np.where(inside[:, None], inner, normal) @ R.T
    # vertical cylinder from p_z to p_z + height
    d_xy = centres[:, :2] - p[:, :2]
    r_xy = np.linalg.norm(d_xy, axis=1)
    unit_xy = d_xy / np.maximum(r_xy, 1e-12)[:, None]
    z_lo, z_hi = p[:, 2], p[:, 2] + obstacle.height
    closest = np.empty_like(centres)
    closest[:, :2] = p[:, :2] + unit_xy * np.minimum(r_xy, obstacle.radius)[:, None]
    closest[:, 2] = np.clip(centres[:, 2], z_lo, z_hi)
    gap = centres - closest
    norm = np.linalg.norm(gap, axis=1)
    d = norm - radii
    normal = gap / np.maximum(norm, 1e-12)[:, None]
    inside = np.flatnonzero(
        (r_xy < obstacle.radius) & (centres[:, 2] > z_lo) & (centres[:, 2] < z_hi)
    )
    if inside.size:  # centres inside: the nearest surface (side, bottom or top) gives the normal
        z = centres[inside, 2]
        depths = np.column_stack(
            (obstacle.radius - r_xy[inside], z - z_lo[inside], z_hi[inside] - z)
        )
        axis = np.argmin(depths, axis=1)
        d[inside] = -depths[np.arange(inside.size), axis] - radii[inside]
        normal[inside] = np.where(
            (axis == 0)[:, None],
            np.column_stack((unit_xy[inside], np.zeros(inside.size))),
            np.where((axis == 1)[:, None], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]),
        )
    return d, normal


def clearances(
    robot: RobotModel,
    spheres: RobotSpheres,
    obstacles: tuple[Obstacle, ...],
    t: float,
    base: np.ndarray,
    q: np.ndarray,
) -> np.ndarray:
    """Signed distances (k spheres × m obstacles) at time ``t``; +inf for obstacles not yet there."""
    centres, _ = sphere_centres(robot, spheres, base, q)
    out = np.full((len(spheres.radii), len(obstacles)), np.inf)
    times = np.full(len(spheres.radii), t)
    for j, obstacle in enumerate(obstacles):
        if t + 1e-12 >= obstacle.appears_at:
            out[:, j] = distances(obstacle, times, centres, spheres.radii)[0]
    return out

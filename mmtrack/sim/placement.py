"""Where an anchored obstacle stands on a plan (:class:`mmtrack.model.collision.Anchor`):
its world position, velocity, heading and appearance time on the reference it is placed on.

An anchored obstacle is never placed on the robot where it starts: at least the footprint
reach, the obstacle's extent and ``CLEARANCE`` from the base's start, pushed along the path
in ``PUSH_STEP``-s. One placed by ``free_fraction`` stands on the path's free stretches:
``CLEARANCE`` beyond that from the base where it starts and ends and wherever the plan has it
while the tool holds the part (grasp and place windows), and ``CLEARANCE`` beyond its extent
from the tool then. Units: m, s, rad.
"""

from __future__ import annotations

import numpy as np

from mmtrack.errors import ConfigError, NotApplicable
from mmtrack.model.collision import Anchor, Obstacle
from mmtrack.model.trajectory import Reference
from mmtrack.plan.path import chord_length

CLEARANCE, PUSH_STEP = 0.3, 0.05
FREE_STEP = 0.01  # m, the resolution of the free stretches


def place(obstacle: Obstacle, reference: Reference, reach: float = 0.0) -> Obstacle:
    """``obstacle`` in world coordinates on ``reference`` (unchanged without an anchor);
    ``reach`` [m] is the robot's footprint reach
    (:func:`mmtrack.model.collision.footprint_reach`)."""
    anchor = obstacle.anchor
    if anchor is None:
        return obstacle
    if anchor.frame == "grasp":
        if reference.grasp_window is None:
            raise ConfigError(
                f"obstacle {obstacle.name!r} is anchored at the grasp: the plan has none"
            )
        t_ref = reference.grasp_window[0]
        k = min(int(np.searchsorted(reference.t, t_ref)), len(reference.t) - 1)
        origin, heading = reference.ee[k, :3], float(reference.base[k, 2])
    else:
        arc = chord_length(reference.base[:, :2])  # the base path's arc length [m]
        keep = reach + obstacle.extent + CLEARANCE
        if anchor.free_fraction is not None:
            s = _free_position(obstacle, reference, arc, keep)
        else:
            s = _arc_position(obstacle, reference, arc)
            start = reference.base[:1, :2]
            while reach > 0.0 and _gaps(reference, arc, s, anchor, start)[0] < keep and s < arc[-1]:
                s = min(s + PUSH_STEP, float(arc[-1]))
        origin, heading, t_ref = _path_frame(reference, arc, s)
    c, s_ = np.cos(heading), np.sin(heading)
    along, left, up = anchor.offset
    position = (
        origin[0] + c * along - s_ * left,
        origin[1] + s_ * along + c * left,
        origin[2] + up,
    )
    along, left, up = obstacle.velocity  # in the anchor's frame
    velocity = (c * along - s_ * left, s_ * along + c * left, up)
    if anchor.lead_to == "contact":  # warned before the footprint would reach it
        gap = np.hypot(*(reference.base[:, :2] - np.asarray(position[:2])).T)
        near = np.flatnonzero(gap <= reach + obstacle.extent)
        t_ref = float(reference.t[near[0]]) if near.size else t_ref
    return obstacle.model_copy(
        update={
            "position": tuple(float(v) for v in position),
            "velocity": tuple(float(v) for v in velocity),
            "yaw": obstacle.yaw + heading,
            "appears_at": max(0.0, t_ref - anchor.lead_time),
            "anchor": None,
        }
    )


def _arc_position(obstacle: Obstacle, reference: Reference, arc: np.ndarray) -> float:
    """Where [m along the base path, of arc lengths ``arc``] a path anchor puts ``obstacle``."""
    anchor = obstacle.anchor
    assert anchor is not None
    s = anchor.arc_length if anchor.arc_length >= 0 else arc[-1] + anchor.arc_length
    where = ""
    if anchor.from_grasp:
        if reference.grasp_window is None:
            raise ConfigError(
                f"obstacle {obstacle.name!r} is placed from the grasp: the plan has none"
            )
        s = float(np.interp(reference.grasp_window[0], reference.t, arc)) + anchor.arc_length
        where = " from the grasp"
    if not 0.0 <= s <= arc[-1]:
        raise ConfigError(
            f"obstacle {obstacle.name!r}: arc_length {anchor.arc_length} m{where} is off "
            f"the base path ({arc[-1]:.2f} m long)"
        )
    return float(s)


def _free_position(obstacle: Obstacle, reference: Reference, arc: np.ndarray, keep: float) -> float:
    """The arc length [m] ``free_fraction`` of the way along the path's free stretches: where
    the obstacle at its offset is ``keep`` [m] from the base's start, end and held poses, and
    its extent + ``CLEARANCE`` from the tool while it holds the part."""
    anchor = obstacle.anchor
    assert anchor is not None and anchor.free_fraction is not None
    s = np.append(np.arange(0.0, arc[-1], FREE_STEP), arc[-1])
    held = np.zeros(len(reference.t), dtype=bool)
    for window in (reference.grasp_window, reference.place_window):
        if window is not None:
            held |= (reference.t >= window[0]) & (reference.t <= window[1])
    base = np.vstack((reference.base[[0, -1], :2], reference.base[held, :2]))
    free = _gaps(reference, arc, s, anchor, base) >= keep
    if held.any():
        tool = reference.ee[held, :2]
        free &= _gaps(reference, arc, s, anchor, tool) >= obstacle.extent + CLEARANCE
    run = np.concatenate(([0.0], np.cumsum(np.diff(s) * (free[1:] & free[:-1]))))
    if run[-1] < FREE_STEP:
        raise NotApplicable(
            f"obstacle {obstacle.name!r} (reaching {obstacle.extent:.2f} m from its centre, "
            f"{anchor.offset[1]:+.2f} m left of the path): no stretch of the base path "
            f"({arc[-1]:.2f} m) keeps it clear of the robot where it starts and ends and "
            "while the tool holds the part"
        )
    where = np.flatnonzero(free)  # the first free sample that far along the free length
    k = min(int(np.searchsorted(run[where], anchor.free_fraction * run[-1])), where.size - 1)
    return float(s[where[k]])


def _path_frame(reference: Reference, arc: np.ndarray, s: float) -> tuple[np.ndarray, float, float]:
    """The base path's point, heading [rad] and time [s] at arc length ``s`` [m]."""
    xy = reference.base[:, :2]
    k = min(int(np.searchsorted(arc, s)), len(arc) - 1)
    origin = np.array([np.interp(s, arc, xy[:, 0]), np.interp(s, arc, xy[:, 1]), 0.0])
    return origin, float(reference.base[k, 2]), float(np.interp(s, arc, reference.t))


def _gaps(
    reference: Reference, arc: np.ndarray, s: np.ndarray | float, anchor: Anchor, xy: np.ndarray
) -> np.ndarray:
    """How far [m] the point ``anchor.offset`` (along, left) from the path at each arc length
    ``s`` is from the nearest of the points ``xy`` (M, 2)."""
    s = np.atleast_1d(np.asarray(s, dtype=float))
    k = np.minimum(np.searchsorted(arc, s), len(arc) - 1)
    heading = reference.base[k, 2]
    along, left = anchor.offset[0], anchor.offset[1]
    c, s_ = np.cos(heading), np.sin(heading)
    point = np.column_stack(
        (
            np.interp(s, arc, reference.base[:, 0]) + c * along - s_ * left,
            np.interp(s, arc, reference.base[:, 1]) + s_ * along + c * left,
        )
    )
    gaps = np.full(len(s), np.inf)
    for chunk in np.array_split(xy, max(1, len(xy) // 256)):
        d = point[:, None, :] - chunk[None, :, :]
        gaps = np.minimum(gaps, np.hypot(d[..., 0], d[..., 1]).min(axis=1))
    return gaps

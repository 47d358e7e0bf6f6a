"""Giving way to an obstacle that crosses the path: the path kept, the robot slowed before
the crossing so that the obstacle has passed when it gets there."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mmtrack.model.collision import Obstacle
from mmtrack.model.trajectory import Reference
from mmtrack.replan.conflict import Conflict, SweptSpheres, clearance_deficit, sphere_clearance
from mmtrack.replan.context import ReplanContext, motion_end
from mmtrack.replan.pace import giving_way
from mmtrack.replan.splice import PAD, Blocked, Detour, Span, finish, span_motion
from mmtrack.replan.warp import Slowdown

ATTEMPTS = 3  # margins tried when the slowed reference still comes too close
CREEP = 0.95  # the deepest slowdown giving way: the robot creeps at 5 % of the plan's pace


def passes_after(
    swept: SweptSpheres, start: int, stop: int, obstacle: Obstacle, margin: float
) -> Callable[[Slowdown], bool]:
    """Whether, slowed down by a slowdown from the splice ``start`` on, the robot's spheres
    at samples ``start … stop − 1`` (on the same path, reached later) keep ``margin`` [m]
    from the moving ``obstacle``."""
    ref, radii = swept.reference, swept.spheres.radii
    centres, t = swept.centres(start, stop), ref.t[start:stop]
    t0 = float(ref.t[start])

    def passes(slowdown: Slowdown) -> bool:
        when = t0 + slowdown.inverse(t - t0)
        return bool(sphere_clearance(obstacle, when, centres, radii).min() >= margin)

    return passes


def give_way(
    ctx: ReplanContext,
    reference: Reference,
    start: int,
    conflict: Conflict,
    obstacles: list[Obstacle],
) -> Detour:
    """The reference from the splice ``start`` slowed before ``conflict`` so that its moving
    obstacle has passed, clear of every obstacle by the margin. Raises :class:`Blocked`."""
    ref, cfg, name = reference, ctx.config, conflict.obstacle.name
    end = motion_end(ref)
    if conflict.first <= start + 2 or end - start < 10:
        raise Blocked(f"{name!r} seen too late to give way to it")
    swept = SweptSpheres(ctx.robot, ctx.spheres, ref)
    reach = min(end, conflict.last + round(cfg.max_wait / ref.dt))
    old_t = ref.t[start:end] - ref.t[start]
    until = float(old_t[conflict.first - start])
    recover = ctx.recovery(float(np.abs(ref.v[start:end]).max()))
    # room to creep on for as long as the wait may take, then to speed up again
    stop = min(start + int(np.searchsorted(old_t, until + cfg.max_wait + recover)), end - 1)
    span = Span(start, stop, max(start - PAD, 0), min(stop + PAD, end))
    rows = span.rows
    motion = span_motion(ctx.robot, ctx.limited, ref, span, ref.base[rows], ref.q[rows], ctx.retime)
    horizon = float(old_t[stop - start])
    margin = cfg.margin
    for _ in range(ATTEMPTS):  # with a wider margin while the slowed reference comes closer
        passes = passes_after(swept, start, reach, conflict.obstacle, margin)
        timed = giving_way(motion, horizon, until, passes, ctx.braking, CREEP)
        if timed is None:
            raise Blocked(f"the robot cannot slow down enough to let {name!r} pass")
        detour = finish(motion, ref, span, timed)
        new = detour.reference
        check = SweptSpheres(ctx.robot, ctx.spheres, new)
        last = min(len(new.t), reach + round(detour.time_lost / ref.dt))
        deficit = clearance_deficit(check, start, last, list(obstacles), cfg.margin)
        if deficit <= 0.0:
            return detour
        margin += deficit + 0.02
    raise Blocked(f"no slowdown keeps the margin from {name!r}")

"""Swerving around a static obstacle: the base path offset to one side over the conflict,
the arm re-solved where the tool holds the part, the span slowed where the limits need it."""

from __future__ import annotations

import dataclasses

import numpy as np

from mmtrack.model.collision import Obstacle
from mmtrack.model.trajectory import Reference
from mmtrack.plan.path import chord_length
from mmtrack.replan.conflict import Conflict, SweptSpheres, clearance_deficit
from mmtrack.replan.context import ReplanContext, motion_end
from mmtrack.replan.detour import Offset, deform, ramp_length
from mmtrack.replan.pace import within_limits
from mmtrack.replan.ramps import place_ramps
from mmtrack.replan.splice import PAD, Blocked, Detour, Span, finish, hold_tool, span_motion

ATTEMPTS = 3  # offsets tried when the deformed reference is still too close
WIDEN = 0.2  # s of old time the full offset is held longer at each end on every new attempt


def swerve(
    ctx: ReplanContext,
    reference: Reference,
    start: int,
    conflict: Conflict,
    side: int,
    need: np.ndarray,
    obstacles: list[Obstacle],
) -> Detour:
    """The detour from the splice ``start`` around ``conflict`` on ``side`` (+1 left), at
    least the offsets ``need``-ed over it, clear of every static obstacle in ``obstacles``
    by the margin (the offset grown by the deficit while it is not). Raises
    :class:`Blocked` or :class:`mmtrack.replan.splice.Unreachable`."""
    static = [o for o in obstacles if not any(o.velocity)]
    extra, pad = 0.01, 0
    for _ in range(ATTEMPTS):
        wider, need_wider = _widened(conflict, need, pad, start, len(reference.t))
        detour = _build(ctx, reference, start, wider, side, need_wider, extra)
        ref = detour.reference
        stop = min(len(ref.t), detour.span.stop + round(detour.slowdown.lost / ref.dt))
        swept = SweptSpheres(ctx.robot, ctx.spheres, ref)
        deficit = clearance_deficit(swept, start, stop, static, ctx.config.margin)
        if deficit <= 0.0:
            return detour
        # still too close: a larger offset, held longer (the ramps turn the arm with the base)
        extra += deficit + 0.01
        pad += round(WIDEN / ref.dt)
        if need.max() + extra > ctx.config.max_offset:
            break
    raise Blocked(f"no detour within {ctx.config.max_offset:g} m clears every obstacle")


def _widened(
    conflict: Conflict, need: np.ndarray, pad: int, start: int, samples: int
) -> tuple[Conflict, np.ndarray]:
    """``conflict`` and its ``need``-ed offsets held ``pad`` samples longer at each end (not
    before the splice ``start``, nor past the reference's ``samples``)."""
    before = max(0, min(pad, conflict.first - start - 3))
    after = max(0, min(pad, samples - 1 - conflict.last))
    if before == after == 0:
        return conflict, need
    first, last = conflict.first - before, conflict.last + after
    wider = dataclasses.replace(conflict, first=first, last=last)
    return wider, np.concatenate((np.full(before, need[0]), need, np.full(after, need[-1])))


def _build(
    ctx: ReplanContext,
    ref: Reference,
    start: int,
    conflict: Conflict,
    side: int,
    need: np.ndarray,
    extra: float,
) -> Detour:
    end, name, cfg = motion_end(ref), conflict.obstacle.name, ctx.config
    if conflict.first <= start + 2 or end - start < 10:
        raise Blocked(f"{name!r} seen too late to steer around it")
    v = ref.v[start:end]
    c0, c1 = conflict.first - start, conflict.last - start
    if c1 >= len(v) - 2:
        raise Blocked(
            f"the plan's goal is within {cfg.margin:g} m of {name!r}: "
            "no detour rejoins the path before it"
        )
    if v[c0 : c1 + 1].min() < cfg.min_speed:
        raise Blocked("the base is (nearly) still where it meets the obstacle")
    sigma = chord_length(ref.base[start:end, :2])  # the base's arc length [m]
    old_t = ref.t[start:end] - ref.t[start]
    size = float(need.max()) + extra
    offset = Offset(side, size, *_ramps(ctx, ref, start, sigma, c0, need, size))
    after = float(np.interp(offset.end, sigma, old_t)) + ctx.recovery(float(np.abs(v).max()))
    # the span ends once the speed is back, or with the motion (at rest: nothing to shift)
    stop = min(start + int(np.searchsorted(old_t, after)), end - 1)
    span = Span(start, stop, max(start - PAD, 0), min(stop + PAD, end))
    rows = span.rows
    kappa = ref.omega[start:end] / np.maximum(np.abs(v), cfg.min_speed)
    base, moved = ref.base[rows].copy(), rows[rows >= start]  # none moves before the splice
    base[rows >= start] = deform(
        ref.base[moved], kappa[moved - start], sigma[moved - start], offset
    )
    q = hold_tool(ctx.robot, ref, rows, base, cfg.hold_blend)
    motion = span_motion(ctx.robot, ctx.limited, ref, span, base, q, ctx.retime)
    timed = within_limits(motion, float(old_t[stop - start]), ctx.braking, cfg.max_slowdown)
    if timed is None:
        raise Blocked(f"no timing within the limits passes {name!r}")
    return finish(motion, ref, span, timed, offset)


def _ramps(
    ctx: ReplanContext,
    ref: Reference,
    start: int,
    sigma: np.ndarray,
    c0: int,
    need: np.ndarray,
    size: float,
) -> tuple[tuple[float, float], tuple[float, float]]:
    """The ramp-in and ramp-out (arc lengths from the splice ``start``, :mod:`.ramps`)."""
    lim, blend, v = ctx.robot.limits, ctx.config.hold_blend, ref.v[start:]
    t = ref.t[start : start + len(sigma)]
    windows = [
        (float(np.interp(w[0] - blend, t, sigma)), float(np.interp(w[1] + blend, t, sigma)))
        for w in (ref.grasp_window, ref.place_window)
        if w is not None
    ]
    want = tuple(
        ramp_length(size, float(v[k]), lim.base_omega, lim.base_omega_dot)
        for k in (c0, c0 + need.size - 1)
    )
    at = sigma[c0 : c0 + need.size]
    room = (max(float(sigma[2]), float(np.interp(0.1, t - t[0], sigma))), float(sigma[-1]) - 0.05)
    ramps = place_ramps(at, need, size, (want[0], want[1]), room, windows)
    if ramps is None:
        raise Blocked("no room to swerve around the obstacle and rejoin the path")
    a0, a1, b0, b1 = ramps
    return (a0, a1), (b0, b1)

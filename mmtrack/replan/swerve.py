"""Swerving around a static obstacle: the base path offset to one side over the conflict,
the arm re-solved where the tool holds the part, the span slowed where the limits need it."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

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


Build = Callable[[ReplanContext, Reference, int, Conflict, int, np.ndarray, float], Detour]
"""A detour from the splice (reference, splice, conflict, side, offsets needed, extra
offset [m]): :func:`offset_and_slow` here, a stop and a start from rest in :mod:`.restart`."""


def swerve(
    ctx: ReplanContext,
    reference: Reference,
    start: int,
    conflict: Conflict,
    side: int,
    need: np.ndarray,
    obstacles: list[Obstacle],
    build: Build | None = None,
    widen_before: bool = True,
) -> Detour:
    """The detour from the splice ``start`` around ``conflict`` on ``side`` (+1 left), at
    least the offsets ``need``-ed over it, clear of every static obstacle in ``obstacles``
    by the margin (the offset grown by the deficit while it is not), built by ``build``
    (:func:`offset_and_slow` by default; ``widen_before`` false: the full offset is held
    longer only after the obstacle, where the robot cannot start it earlier). Raises
    :class:`Blocked` or :class:`mmtrack.replan.splice.Unreachable`."""
    build = build or offset_and_slow
    static = [o for o in obstacles if not any(o.velocity)]
    extra, pad = 0.01, 0
    for _ in range(ATTEMPTS):
        before = pad if widen_before else 0
        wider, need_wider = _widened(conflict, need, (before, pad), start, len(reference.t))
        detour = build(ctx, reference, start, wider, side, need_wider, extra)
        ref = detour.reference
        stop = detour.rejoin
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
    conflict: Conflict, need: np.ndarray, pad: tuple[int, int], start: int, samples: int
) -> tuple[Conflict, np.ndarray]:
    """``conflict`` and its ``need``-ed offsets held ``pad`` = (before, after) samples longer
    at its ends (not before the splice ``start``, nor past the reference's ``samples``)."""
    before = max(0, min(pad[0], conflict.first - start - 3))
    after = max(0, min(pad[1], samples - 1 - conflict.last))
    if before == after == 0:
        return conflict, need
    first, last = conflict.first - before, conflict.last + after
    wider = dataclasses.replace(conflict, first=first, last=last)
    return wider, np.concatenate((np.full(before, need[0]), need, np.full(after, need[-1])))


def offset_and_slow(
    ctx: ReplanContext,
    ref: Reference,
    start: int,
    conflict: Conflict,
    side: int,
    need: np.ndarray,
    extra: float,
) -> Detour:
    """The base path offset around the conflict from the splice on, the plan's time law
    slowed where the limits need it (:func:`mmtrack.replan.pace.within_limits`)."""
    end, name, cfg = motion_end(ref), conflict.obstacle.name, ctx.config
    if conflict.first <= start + 2 or end - start < 10:
        raise Blocked(f"{name!r} seen too late to steer around it")
    v = ref.v[start:end]
    c0, c1 = conflict.first - start, conflict.last - start
    rejoins_before(conflict, end, cfg.margin)
    if v[c0 : c1 + 1].min() < cfg.min_speed:
        raise Blocked("the base is (nearly) still where it meets the obstacle")
    old_t = ref.t[start:end] - ref.t[start]
    offset, sigma = lateral_offset(ctx, ref, start, end, conflict, side, need, extra)
    after = float(np.interp(offset.end, sigma, old_t)) + ctx.recovery(float(np.abs(v).max()))
    # the span ends once the speed is back, or with the motion (at rest: nothing to shift)
    stop = min(start + int(np.searchsorted(old_t, after)), end - 1)
    span = Span(start, stop, max(start - PAD, 0), min(stop + PAD, end))
    base, q = deformed(ctx, ref, span.rows, start, sigma, offset)
    motion = span_motion(ctx.robot, ctx.limited, ref, span, base, q, ctx.retime)
    timed = within_limits(motion, float(old_t[stop - start]), ctx.braking, cfg.max_slowdown)
    if timed is None:
        raise Blocked(f"no timing within the limits passes {name!r}")
    return finish(motion, ref, span, timed, offset)


def rejoins_before(conflict: Conflict, end: int, margin: float) -> None:
    """Raises :class:`Blocked` if ``conflict`` lasts until the motion's ``end`` sample."""
    if conflict.last >= end - 2:
        raise Blocked(
            f"the plan's goal is within {margin:g} m of {conflict.obstacle.name!r}: "
            "no detour rejoins the path before it"
        )


def lateral_offset(
    ctx: ReplanContext,
    ref: Reference,
    first: int,
    end: int,
    conflict: Conflict,
    side: int,
    need: np.ndarray,
    extra: float,
    at_rest: bool = False,
) -> tuple[Offset, np.ndarray]:
    """The offset on ``side`` around ``conflict`` (``need``-ed, and ``extra`` [m] more)
    along the base path of samples ``first … end − 1``, and their arc lengths from
    ``first`` [m]. From a base ``at_rest`` at ``first`` the offset rises at once, over as
    long a ramp as the room allows (nothing is gained by leaving the path late there)."""
    sigma = chord_length(ref.base[first:end, :2])
    size = float(need.max()) + extra
    ramps = _ramps(ctx, ref, first, sigma, conflict.first - first, need, size, at_rest)
    return Offset(side, size, *ramps), sigma


def deformed(
    ctx: ReplanContext,
    ref: Reference,
    rows: np.ndarray,
    first: int,
    sigma: np.ndarray,
    offset: Offset,
) -> tuple[np.ndarray, np.ndarray]:
    """Base poses and arm joints of samples ``rows`` moved by ``offset`` (``sigma``: arc
    lengths of samples ``first …``; none moves before ``first``), the tool held on its task
    (:func:`mmtrack.replan.splice.hold_tool`)."""
    v = ref.v[first : first + len(sigma)]
    kappa = ref.omega[first : first + len(sigma)] / np.maximum(np.abs(v), ctx.config.min_speed)
    base, moved = ref.base[rows].copy(), rows[rows >= first]
    base[rows >= first] = deform(
        ref.base[moved], kappa[moved - first], sigma[moved - first], offset
    )
    return base, hold_tool(ctx.robot, ref, rows, base, ctx.config.hold_blend)


def _ramps(
    ctx: ReplanContext,
    ref: Reference,
    start: int,
    sigma: np.ndarray,
    c0: int,
    need: np.ndarray,
    size: float,
    at_rest: bool,
) -> tuple[tuple[float, float], tuple[float, float]]:
    """The ramp-in and ramp-out (arc lengths from ``start``, :mod:`.ramps`)."""
    lim, blend, v = ctx.robot.limits, ctx.config.hold_blend, ref.v[start:]
    t = ref.t[start : start + len(sigma)]
    windows = [
        (float(np.interp(w[0] - blend, t, sigma)), float(np.interp(w[1] + blend, t, sigma)))
        for w in (ref.grasp_window, ref.place_window)
        if w is not None
    ]
    want = [
        ramp_length(size, float(v[k]), lim.base_omega, lim.base_omega_dot)
        for k in (c0, c0 + need.size - 1)
    ]
    at = sigma[c0 : c0 + need.size]
    first = 0.0 if at_rest else max(float(sigma[2]), float(np.interp(0.1, t - t[0], sigma)))
    if at_rest:  # the longest, gentlest ramp-in
        want[0] = max(want[0], float(at[0]) - first)
    room = (first, float(sigma[-1]) - 0.05)
    ramps = place_ramps(at, need, size, (want[0], want[1]), room, windows, early=at_rest)
    if ramps is None:
        raise Blocked("no room to swerve around the obstacle and rejoin the path")
    a0, a1, b0, b1 = ramps
    return (a0, a1), (b0, b1)

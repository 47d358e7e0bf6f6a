"""Stopping, then going around from rest: where no slowdown of the plan's own time law gets
around a static obstacle (it is seen too late at speed, or the robot stands where the plan
accelerates at its limits), the base brakes to rest on its path as early as its limits
allow, and the rest of the plan, its base path offset around the obstacle, is retimed from
rest by TOPP-RA under every limit, jerk included (:func:`mmtrack.plan.retime.retime`, as
``mmtrack plan`` retimes a plan).

The braking keeps the plan's path and slows its time law to rest (:class:`Braking`): the
old time ``w`` runs at the rate ``ẇ = r(t)``, 1 at the splice with its derivatives (the
moving state is kept), then falling as fast as every channel (base speed and turn rate,
each joint) allows within a share of its acceleration limit, the old law's own acceleration
counted (:func:`braking_rate`), smoothed by three boxes as wide as the jerk limits want
(C²). The base rests on the plan's path, where the remainder starts. A robot already at
rest holds its pose for ``rest_latency`` (the replan's budget) and starts from there. The
remainder must be computed by the time the robot is at rest: the replan's budget is its
latency and the braking's duration.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import maximum_filter1d, minimum_filter1d, uniform_filter1d

from mmtrack.errors import InfeasibleError, InputError
from mmtrack.model.trajectory import Plan, Reference
from mmtrack.plan.path import PlanPath
from mmtrack.plan.refine import Checked, jerk_window, rescore
from mmtrack.plan.retime import retime
from mmtrack.plan.timing import inverse_table
from mmtrack.replan.conflict import Conflict
from mmtrack.replan.context import ReplanContext, motion_end
from mmtrack.replan.detour import Offset
from mmtrack.replan.splice import (
    PAD,
    TOLERANCE,
    Blocked,
    Detour,
    Span,
    merged_usage,
    replaced,
    rows_plan,
    span_motion,
)
from mmtrack.replan.swerve import Build, deformed, lateral_offset, rejoins_before
from mmtrack.replan.warp import GRID, SMOOTHING

AT_REST = 1e-3  # m/s, rad/s: below this the reference stands still
STEP = 5  # old samples per plan row of the remainder away from the detour
NEAR = 0.3  # m of path past the offset's end on which every old sample is a plan row
SHARES = (0.9, 0.75, 0.6, 0.45, 0.3)  # of each acceleration limit the braking may use
INTEGRATION_STEP = 0.005  # s, the braking's rate integrated on this grid
MAX_BRAKING = 30.0  # s


def braking_rate(
    old_t: np.ndarray,
    velocity: np.ndarray,
    acceleration: np.ndarray,
    limit: np.ndarray,
    smoothing: float,
    cautious: bool = False,
) -> np.ndarray:
    """The braking's rate before its smoothing, on the grid ``1 / GRID`` [s] from the
    splice: 1 for the smoothing's reach, then falling as fast as every channel allows with
    the old law's own acceleration (``velocity``, ``acceleration``: (C, K) at the old times
    ``old_t``; ``limit``: (C,) accelerations), 0 from rest on for the smoothing's reach.
    Driven at the rate ``r``, a channel's acceleration along its motion is ``a r² + |v| ṙ``;
    the boxes of ``smoothing`` [s] that will smooth the rate spread its changes over
    ``3 smoothing / 2`` each way: ``cautious``, each channel counts its least ``a`` and
    largest ``|v|`` within that reach of old time."""
    lead, step = 1.5 * smoothing, INTEGRATION_STEP
    along, speed = acceleration * np.sign(velocity), np.abs(velocity)
    if cautious:
        size = 2 * math.ceil(lead / float(old_t[1] - old_t[0])) + 1
        along = minimum_filter1d(along, size, axis=1, mode="nearest")
        speed = maximum_filter1d(speed, size, axis=1, mode="nearest")
    w, r, rates = lead, 1.0, [1.0]
    while r > 0.0 and len(rates) * step < MAX_BRAKING:
        k = min(max(int(np.searchsorted(old_t, w)), 1), old_t.size - 1)
        f = (w - old_t[k - 1]) / (old_t[k] - old_t[k - 1])
        v = speed[:, k - 1] + f * (speed[:, k] - speed[:, k - 1])
        a = along[:, k - 1] + f * (along[:, k] - along[:, k - 1])
        moving = v > 1e-6
        bound = -(limit[moving] + a[moving] * r * r) / v[moving]
        r_dot = min(0.0, float(np.max(bound, initial=-np.inf)))
        w, r = w + r * step, max(r + r_dot * step, 0.0)
        rates.append(r)
    coarse = np.concatenate(([1.0], rates))
    times = np.concatenate(([0.0], lead + step * np.arange(len(rates))))
    grid = np.arange(math.ceil((times[-1] + lead) * GRID) + 1) / GRID
    return np.interp(grid, times, coarse, right=0.0)


class Braking:
    """The old time law ``S(w)`` (path positions ``s`` at old times ``old_t`` [s from the
    splice]) braked to rest at the ``rate`` of :func:`braking_rate` smoothed by three boxes
    of ``smoothing`` [s] (the module docstring): a :class:`mmtrack.plan.timing.TimeLaw`, at
    rest from its :attr:`duration` on, at old time :attr:`stop`."""

    def __init__(
        self, old_t: np.ndarray, s: np.ndarray, rate: np.ndarray, smoothing: float
    ) -> None:
        h = 1.0 / GRID
        t = np.arange(rate.size) * h
        self._duration = float(t[-1])
        size = 2 * round(smoothing / (2 * h)) + 1
        for _ in range(3):  # r = 1 before the splice and 0 after the stop: C²
            rate = uniform_filter1d(rate, size, mode="nearest")
        self.r = CubicSpline(t, rate)
        self.w = self.r.antiderivative()
        self.stop = float(self.w(self._duration))  # old time [s] at rest
        self.S = CubicSpline(old_t, s)

    @property
    def duration(self) -> float:
        return self._duration

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        moving = t < self._duration
        tc = np.clip(t, 0.0, self._duration)
        w, wd, wdd = self.w(tc), self.r(tc), self.r(tc, 1)
        S1 = self.S(w, 1)
        sd = np.where(moving, S1 * wd, 0.0)
        return self.S(w), sd, np.where(moving, self.S(w, 2) * wd**2 + S1 * wdd, 0.0)

    def old_time(self, t: np.ndarray) -> np.ndarray:
        """Old times [s from the splice] at new times ``t``."""
        return np.asarray(self.w(np.clip(t, 0.0, self._duration)))

    @functools.cached_property
    def _table(self) -> tuple[np.ndarray, np.ndarray]:
        return inverse_table(self)

    def time_at(self, s: np.ndarray | float) -> np.ndarray:
        return np.asarray(np.interp(s, *self._table))


@dataclasses.dataclass(frozen=True)
class Head:
    """The new reference's samples from the splice to rest: the braking (or a hold at
    rest), their old times [s], and the braking's check (None: a hold)."""

    arrays: dict[str, np.ndarray]
    old_t: np.ndarray
    check: Checked | None
    first: int  # the old sample the remainder starts from (its pose: where the robot rests)


def _at_rest(ref: Reference, k: int) -> bool:
    return bool(
        abs(ref.v[k]) < AT_REST
        and abs(ref.omega[k]) < AT_REST
        and np.abs(ref.qd[k]).max() < AT_REST
    )


def stop_and_go(k: int) -> Build:
    """The detour from the splice that stops on the plan's path first (at once if the
    reference stands still at sample ``k``: the robot holds its pose meanwhile) and goes
    around from rest (a :data:`mmtrack.replan.swerve.Build`)."""

    def build(
        ctx: ReplanContext,
        ref: Reference,
        start: int,
        conflict: Conflict,
        side: int,
        need: np.ndarray,
        extra: float,
    ) -> Detour:
        name, end = conflict.obstacle.name, motion_end(ref)
        rejoins_before(conflict, end, ctx.config.margin)
        if _at_rest(ref, k):
            splice, head = k + 1, _hold(ctx, ref, k)
        else:
            splice, head = start, _brake(ctx, ref, start, end, conflict)
        offset, sigma = lateral_offset(ctx, ref, head.first, end, conflict, side, need, extra, True)
        plan_rows, plan = _remainder(ctx, ref, head, end, sigma, offset)
        longest = (end - head.first) * ref.dt + ctx.config.max_stop_delay
        try:
            tail = retime(ctx.robot, plan, ctx.retime, longest).reference
        except (InfeasibleError, InputError) as exc:
            raise Blocked(f"no timing from rest passes {name!r}: {exc}") from exc
        path_s = PlanPath(plan, ctx.retime.angle_weight).row_s
        new = _spliced(ctx, ref, splice, head, tail, plan_rows, path_s)
        moved_until = head.first + int(np.searchsorted(sigma, offset.end))
        span = Span(splice, min(moved_until, end - 1), splice, min(moved_until, end - 1))
        lost = (len(new.t) - len(ref.t)) * ref.dt
        budget = len(head.old_t) * ref.dt
        return Detour(new, lost, 1.0, span, len(new.t), offset, budget)

    return build


def _hold(ctx: ReplanContext, ref: Reference, k: int) -> Head:
    """The pose of sample ``k`` held for ``rest_latency``."""
    n = max(1, math.ceil(ctx.config.rest_latency / ref.dt - 1e-9))
    arrays = {name: np.repeat(getattr(ref, name)[k : k + 1], n, axis=0) for name in _FIELDS}
    for name in ("v", "omega", "v_dot", "omega_dot", "qd", "qdd", "wheel_speed"):
        arrays[name] = np.zeros_like(arrays[name])
    return Head(arrays, np.full(n, ref.t[k]), None, k)


def _brake(ctx: ReplanContext, ref: Reference, start: int, end: int, conflict: Conflict) -> Head:
    """The braking on the plan's path from the splice ``start`` to rest before the
    ``conflict`` (``end``: the sample after the plan's motion), within every limit (each channel braking with a share of its acceleration
    limit, less while the dense check fails; then each counting the old law's worst within
    the smoothing's reach: :func:`braking_rate`). Raises :class:`Blocked`."""
    lim, dt = ctx.limited.limits, ref.dt
    stop = min(conflict.first, end - 1)
    span = Span(start, stop, max(start - PAD, 0), min(stop + PAD, end))
    rows = span.rows
    motion = span_motion(ctx.robot, ctx.limited, ref, span, ref.base[rows], ref.q[rows], ctx.retime)
    velocity = np.vstack((ref.v[rows], ref.omega[rows], ref.qd[rows].T))
    acceleration = np.vstack((ref.v_dot[rows], ref.omega_dot[rows], ref.qdd[rows].T))
    limit = np.array([lim.base_v_dot, lim.base_omega_dot, *lim.joint_acceleration])
    smoothing = jerk_window(lim) or SMOOTHING  # a swing of the acceleration within the jerk
    for cautious, share in itertools.product((False, True), SHARES):
        rate = braking_rate(
            motion.old_t, velocity, acceleration, share * limit, smoothing, cautious
        )
        law = Braking(motion.old_t, motion.path.row_s, rate, smoothing)
        first = start + math.ceil(law.stop / dt - 1e-9)  # its pose: where the robot rests
        if first >= conflict.first - 2:
            continue
        delivered = np.arange(math.ceil(law.duration / dt - 1e-9) + 1) * dt
        check = motion.check_law(law, delivered, ctx.retime.check_rate)
        if max(check.peaks().values()) <= TOLERANCE:
            old_t = law.old_time(delivered)
            head = motion.law_arrays(law, delivered, old_t)
            return Head(head, ref.t[start] + old_t, check, first)
    raise Blocked(f"the base cannot brake to rest before {conflict.obstacle.name!r}")


def _remainder(
    ctx: ReplanContext,
    ref: Reference,
    head: Head,
    end: int,
    sigma: np.ndarray,
    offset: Offset,
) -> tuple[np.ndarray, Plan]:
    """The plan from the rest pose to the goal: old samples ``head.first … end − 1``, moved
    by ``offset`` (``sigma``: their arc lengths), every one near the detour, every
    ``STEP``-th elsewhere (and the windows' edges); its first row where the head rests."""
    rows = np.arange(head.first, end)
    moved = rows[sigma <= offset.end + 1e-9]
    base, q = ref.base[rows].copy(), ref.q[rows].copy()
    base[: moved.size], q[: moved.size] = deformed(ctx, ref, moved, head.first, sigma, offset)
    keep = (sigma <= offset.end + NEAR) | ((rows - head.first) % STEP == 0)
    keep[-1] = True
    for window in (ref.grasp_window, ref.place_window):
        if window is not None:
            keep[np.searchsorted(ref.t[rows], window, side="left").clip(0, rows.size - 1)] = True
    base[0], q[0] = head.arrays["base"][-1], head.arrays["q"][-1]
    weights = np.concatenate(([1.0, 1.0], np.full(1 + q.shape[1], ctx.retime.angle_weight)))
    points = np.column_stack((base, q)) * weights
    kept = np.flatnonzero(keep)
    advance = np.linalg.norm(np.diff(points[kept], axis=0), axis=1) > 1e-9
    kept = kept[np.concatenate(([True], advance))]  # a row that does not move is dropped
    return rows[kept], rows_plan(ref, rows[kept], base[kept], q[kept])


_FIELDS = (
    *("base", "v", "omega", "v_dot", "omega_dot", "q", "qd", "qdd", "tau", "ee"),
    *("wheel_speed", "gripper", "phase", "s"),
)


def _spliced(
    ctx: ReplanContext,
    ref: Reference,
    splice: int,
    head: Head,
    tail: Reference,
    plan_rows: np.ndarray,
    path_s: np.ndarray,
) -> Reference:
    """``ref`` up to the ``splice``, then the ``head`` to rest, then the retimed ``tail``
    (its first sample is the head's last: at rest there); ``plan_rows`` the old samples of
    the tail's plan rows, at path positions ``path_s``."""
    n_head, dt = len(head.old_t), ref.dt
    old_s = ref.s[plan_rows].astype(float)
    old_s[0] = head.arrays["s"][-1]
    tail_fields = {name: getattr(tail, name)[1:] for name in _FIELDS}
    tail_fields["s"] = np.interp(tail.s[1:], path_s, old_s)  # the plan's path parameter
    fields = {
        name: np.concatenate((getattr(ref, name)[:splice], head.arrays[name], tail_fields[name]))
        for name in _FIELDS
    }
    t_head, t_tail = float(ref.t[splice]), float(ref.t[0]) + (splice + n_head - 1) * dt

    def moved(window: tuple[float, float] | None) -> tuple[float, float] | None:
        if window is None:
            return None
        new = []
        for x in window:
            if x < ref.t[splice]:
                new.append(float(x))
            elif x <= head.old_t[-1]:
                new.append(t_head + float(np.interp(x, head.old_t, np.arange(n_head) * dt)))
            else:
                s = np.interp(x, ref.t[plan_rows], path_s)
                new.append(t_tail + float(np.interp(s, tail.s, tail.t)))
        return new[0], new[1]

    usage = tail.usage
    if head.check is not None:
        full = rescore(head.check, ctx.robot.joint_names, ctx.robot.limits, ctx.retime)
        usage = merged_usage(usage, full.peaks())
    return replaced(ref, fields, usage, (moved(ref.grasp_window), moved(ref.place_window)))

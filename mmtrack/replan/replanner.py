"""The replanning stage: watches the remaining reference for obstacles in the way and hands
the controller a detour (:class:`mmtrack.sim.replanning.Replans`)."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mmtrack.model.collision import Obstacle, robot_spheres
from mmtrack.model.robot import RobotModel
from mmtrack.model.trajectory import PHASES, Reference
from mmtrack.plan.refine import rescore
from mmtrack.plan.retime import RetimeConfig, limited_robot
from mmtrack.replan.config import ReplanConfig
from mmtrack.replan.conflict import (
    Conflict,
    SweptSpheres,
    base_spheres,
    find_conflict,
    required_offsets,
    sphere_clearance,
    tool_side,
)
from mmtrack.replan.detour import (
    Offset,
    arc_length,
    deform,
    ramp_length,
    smoothstep,
)
from mmtrack.replan.splice import PAD, Span, SpanMotion, Unreachable, hold_tool, span_plan, spliced
from mmtrack.replan.warp import Slowdown
from mmtrack.sim.replanning import Replanned

HOLD_PAD = 0.1  # m of full offset before and after the conflict
MIN_RAMP = 0.3  # m, the shortest ramp in or out
SIDE_NAMES = {1: "left", -1: "right"}
ATTEMPTS = 3  # offsets tried when the deformed reference is still too close


class Blocked(Exception):
    """No detour: the reason is the message."""


@dataclass(frozen=True)
class Detour:
    reference: Reference
    offset: Offset
    slowdown: Slowdown
    span: Span


class Replanner:
    """Deforms the rest of the base path around static obstacles in the way
    (:mod:`mmtrack.replan`). Moving obstacles are left to the controller (it yields)."""

    def __init__(self, robot: RobotModel, config: ReplanConfig, retime: RetimeConfig) -> None:
        self.robot, self.config, self.retime = robot, config, retime
        self.limited = limited_robot(robot, retime)
        self.spheres = robot_spheres(robot)
        self.base = base_spheres(robot, self.spheres)
        self.sides: dict[str, int] = {}  # obstacle → side chosen (kept: hysteresis)
        self.switches: dict[str, int] = {}
        self.given_up: set[str] = set()

    def reset(self, reference: Reference) -> None:
        self.reference = reference
        self.swept = SweptSpheres(self.robot, self.spheres, reference)
        self.checked: dict[int, int] = {}  # obstacle index → first sample not yet checked
        phase = reference.phase
        moving = np.flatnonzero(phase < PHASES.index("settle"))
        self.motion_end = int(moving[-1]) + 2 if moving.size else 0  # and one sample at rest

    def consider(self, k: int, obstacles: Sequence[Obstacle]) -> Replanned | None:
        if not self.config.enabled:
            return None
        ref, cfg = self.reference, self.config
        horizon = min(len(ref.t), k + 1 + round(cfg.look_ahead / ref.dt))
        for j, obstacle in enumerate(obstacles):
            first = max(self.checked.get(j, k + 1), k + 1)
            if any(obstacle.velocity) or obstacle.name in self.given_up or first >= horizon:
                continue
            conflict = find_conflict(obstacle, self.swept, self.base, first, horizon, cfg.margin)
            self.checked[j] = horizon
            if conflict is not None:
                return self._replan(k, conflict, obstacles)
        return None

    # -- one replan ------------------------------------------------------------
    def _replan(self, k: int, conflict: Conflict, obstacles: Sequence[Obstacle]) -> Replanned:
        tic = time.perf_counter()
        ref, name = self.reference, conflict.obstacle.name
        start = k + max(1, math.ceil(self.config.latency / ref.dt - 1e-9))
        try:
            side, need = self._side(conflict)
            detour = self._detour(start, conflict, side, need, obstacles)
        except (Blocked, Unreachable) as exc:
            self.given_up.add(name)
            reason = "part unreachable" if isinstance(exc, Unreachable) else "blocked"
            failed = {
                "t": float(ref.t[k]),
                "event": "replan_failed",
                "obstacle": name,
                "reason": reason,
                "detail": str(exc),
                "compute_ms": 1e3 * (time.perf_counter() - tic),
            }
            return Replanned(None, k, [failed], f"{reason}: {exc}")
        seconds = time.perf_counter() - tic
        takes_over = max(start, k + math.ceil(seconds / ref.dt - 1e-9))
        lost = detour.slowdown.lost
        event: dict[str, Any] = {
            "t": float(ref.t[k]),
            "event": "replan",
            "obstacle": name,
            "side": SIDE_NAMES[side],
            "offset_m": detour.offset.size,
            "compute_ms": 1e3 * seconds,
            "latency_s": float((takes_over - k) * ref.dt),
            "over_budget": bool(seconds > self.config.latency),
            "takes_over_at": float(ref.t[min(takes_over, len(ref.t) - 1)]),
            "splice_at": float(ref.t[start]),  # where the new reference leaves the old
            "slowdown": detour.slowdown.alpha,
            "time_lost_s": float(lost),
        }
        self.reset(detour.reference)
        return Replanned(detour.reference, takes_over, [event])

    def _side(self, conflict: Conflict) -> tuple[int, np.ndarray]:
        """The side to pass on (kept once chosen, one switch at most) and the offsets [m]
        needed there at each sample of the conflict."""
        cfg, name = self.config, conflict.obstacle.name
        need = {
            s: required_offsets(
                conflict,
                self.swept,
                conflict.first,
                conflict.last + 1,
                s,
                cfg.margin,
                cfg.max_offset,
            )
            for s in (1, -1)
        }
        size = {s: float(need[s].max()) for s in need}
        side = self.sides.get(name)
        if side is None:
            if abs(size[1] - size[-1]) <= cfg.side_hysteresis:  # a tie: away from the arm
                side = -tool_side(self.robot, self.reference, conflict.first)
            else:
                side = 1 if size[1] < size[-1] else -1
        elif math.isinf(size[side]) and self.switches.get(name, 0) == 0:
            side, self.switches[name] = -side, 1
        if math.isinf(size[side]):
            raise Blocked(f"no lateral offset up to {cfg.max_offset:g} m passes {name!r}")
        self.sides[name] = side
        return side, need[side]

    def _detour(
        self,
        start: int,
        conflict: Conflict,
        side: int,
        need: np.ndarray,
        obstacles: Sequence[Obstacle],
    ) -> Detour:
        static = [o for o in obstacles if not any(o.velocity)]
        extra = 0.01
        for _ in range(ATTEMPTS):
            detour = self._build(start, conflict, side, need, extra)
            deficit = self._deficit(detour, static)
            if deficit <= 0.0:
                return detour
            extra += deficit + 0.01
            if need.max() + extra > self.config.max_offset:
                break
        raise Blocked(f"no detour within {self.config.max_offset:g} m clears every obstacle")

    def _deficit(self, detour: Detour, obstacles: Sequence[Obstacle]) -> float:
        """How much [m] the detour's spheres come closer than the margin to ``obstacles``."""
        ref = detour.reference
        stop = min(len(ref.t), detour.span.stop + round(detour.slowdown.lost / ref.dt))
        swept = SweptSpheres(self.robot, self.spheres, ref)
        centres = swept.centres(detour.span.start, stop)
        t = ref.t[detour.span.start : stop]
        worst = max(
            float(self.config.margin - sphere_clearance(o, t, centres, self.spheres.radii).min())
            for o in obstacles
        )
        return worst

    def _ramps(
        self,
        sigma: np.ndarray,
        old_t: np.ndarray,
        c0: int,
        need: np.ndarray,
        size: float,
        v: np.ndarray,
    ) -> tuple[float, float, float, float]:
        """Arc lengths [m from the splice] where the offset starts rising, is full, starts
        falling and is gone: above the offsets ``need``-ed from sample ``c0`` on, ramps as
        long as the base's turn-rate limits want, or shorter where the room is short; kept
        out of the grasp and place windows (the tool holds the part there) where that
        leaves room."""
        lim, ref, blend = self.robot.limits, self.reference, self.config.hold_blend
        at = sigma[c0 : c0 + need.size]
        low = max(float(sigma[2]), float(np.interp(0.1, old_t, sigma)))
        high = float(sigma[-1]) - 0.05
        bounded_low, bounded_high = low, high
        for window in (ref.grasp_window, ref.place_window):
            if window is None:
                continue
            w0, w1 = np.interp(np.add(window, (-blend, blend)) - self._t0, old_t, sigma)
            if w1 <= at[0]:
                bounded_low = max(bounded_low, float(w1))
            if w0 >= at[-1]:
                bounded_high = min(bounded_high, float(w0))
        speed_in, speed_out = float(v[c0]), float(v[c0 + need.size - 1])
        want_in = ramp_length(size, speed_in, lim.base_omega, lim.base_omega_dot)
        want_out = ramp_length(size, speed_out, lim.base_omega, lim.base_omega_dot)
        for lo, hi in ((bounded_low, bounded_high), (low, high)):
            rising = _rise(at, need, size, lo, want_in)
            falling = _fall(at, need, size, hi, want_out)
            if rising is not None and falling is not None:
                return (*rising, *falling)
        raise Blocked("no room to swerve around the obstacle and rejoin the path")

    def _build(
        self, start: int, conflict: Conflict, side: int, need: np.ndarray, extra: float
    ) -> Detour:
        ref, end = self.reference, self.motion_end
        if conflict.first <= start + 2 or end - start < 10:
            raise Blocked(f"{conflict.obstacle.name!r} seen too late to steer around it")
        v = ref.v[start:end]
        c0, c1 = conflict.first - start, conflict.last - start
        if c1 >= len(v) - 2:
            raise Blocked(
                f"the plan's goal is within {self.config.margin:g} m of "
                f"{conflict.obstacle.name!r}: no detour rejoins the path before it"
            )
        if v[c0 : c1 + 1].min() < self.config.min_speed:
            raise Blocked("the base is (nearly) still where it meets the obstacle")
        sigma = arc_length(ref.base[start:end, :2])
        kappa = ref.omega[start:end] / np.maximum(np.abs(v), self.config.min_speed)
        old_t = ref.t[start:end] - ref.t[start]
        self._t0 = float(ref.t[start])
        size = float(need.max()) + extra
        a0, a1, b0, b1 = self._ramps(sigma, old_t, c0, need, size, v)
        offset = Offset(side, size, (a0, a1), (b0, b1))
        # the base brakes and speeds up again at half its acceleration limit
        slope = 0.8 * self.robot.limits.base_v_dot / max(float(np.abs(v).max()), 1e-3)
        recover = self.config.max_slowdown / slope + 0.6  # and the profile's smoothing
        after = float(np.interp(b1, sigma, old_t)) + recover
        # the span ends once the speed is back, or with the motion (at rest: nothing to shift)
        stop = min(start + int(np.searchsorted(old_t, after)), end - 1)
        horizon = float(old_t[stop - start])
        span = Span(start, stop, max(start - PAD, 0), min(stop + PAD, end))
        rows = span.rows
        base, moved = ref.base[rows].copy(), rows[rows >= start]  # none moves before the splice
        base[rows >= start] = deform(
            ref.base[moved], kappa[moved - start], sigma[moved - start], offset
        )
        q = hold_tool(self.robot, ref, rows, base, self.config.hold_blend)
        plan = span_plan(ref, span, base, q)
        if not (np.diff(plan.base[:, :2], axis=0) ** 2).sum(axis=1).min() > 0.0:
            raise Blocked("the base pauses inside the detour")
        motion = SpanMotion(self.robot, self.limited, ref, span, plan, self.retime)
        if not motion.admissible():
            raise Blocked("the deformed path is not a unicycle's")
        timed = motion.slowest_needed(horizon, slope, self.config.max_slowdown)
        if timed is None:
            raise Blocked(f"no timing within the limits passes {conflict.obstacle.name!r}")
        slowdown, check = timed
        usage = rescore(check, self.robot.joint_names, self.robot.limits, self.retime).peaks()
        arrays = motion.arrays(ref, span, slowdown)
        return Detour(spliced(ref, span, arrays, slowdown, usage), offset, slowdown, span)


def _rise(
    at: np.ndarray, need: np.ndarray, size: float, low: float, want: float
) -> tuple[float, float] | None:
    """The ramp-in ``(a0, a1)``: as long as ``want`` [m] or as close to it as the offsets
    ``need``-ed at arc lengths ``at`` allow with ``a0 ≥ low``, and as late as they allow."""

    def above(a1: float, length: float) -> bool:
        return bool((size * smoothstep((at - a1 + length) / length)[0] >= need - 1e-6).all())

    for length in np.geomspace(max(want, MIN_RAMP), MIN_RAMP, 8):
        if not above(low + length, length):
            continue
        early, late = low + length, float(at[int(np.argmax(need))])
        if above(late, length):
            return late - length, late
        for _ in range(20):
            mid = 0.5 * (early + late)
            early, late = (mid, late) if above(mid, length) else (early, mid)
        return early - length, early
    return None


def _fall(
    at: np.ndarray, need: np.ndarray, size: float, high: float, want: float
) -> tuple[float, float] | None:
    """The ramp-out ``(b0, b1)``: as long as ``want`` or as close to it as the offsets
    allow with ``b1 ≤ high``, and as early as they allow."""

    def above(b0: float, length: float) -> bool:
        return bool((size * (1.0 - smoothstep((at - b0) / length)[0]) >= need - 1e-6).all())

    for length in np.geomspace(max(want, MIN_RAMP), MIN_RAMP, 8):
        if not above(high - length, length):
            continue
        early, late = float(at[len(need) - 1 - int(np.argmax(need[::-1]))]), high - length
        if above(early, length):
            return early, early + length
        for _ in range(20):
            mid = 0.5 * (early + late)
            early, late = (early, mid) if above(mid, length) else (mid, late)
        return late, late + length
    return None

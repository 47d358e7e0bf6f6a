"""The replanning stage: watches the remaining reference for obstacles in the way and hands
the controller a new one (:class:`mmtrack.sim.replanning.Replans`): a swerve around a
static obstacle (:mod:`.swerve`), a slowdown that gives way to a moving one
(:mod:`.give_way`), or, when neither exists, the reason the robot will have to stop."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from mmtrack.model.collision import Obstacle, base_spheres
from mmtrack.model.robot import RobotModel
from mmtrack.model.trajectory import Reference
from mmtrack.plan.retime import RetimeConfig
from mmtrack.replan.config import ReplanConfig
from mmtrack.replan.conflict import (
    Conflict,
    SweptSpheres,
    find_conflict,
    required_offsets,
    tool_side,
)
from mmtrack.replan.context import ReplanContext
from mmtrack.replan.give_way import give_way
from mmtrack.replan.restart import stop_and_go
from mmtrack.replan.splice import Blocked, Detour, Unreachable
from mmtrack.replan.swerve import Build, swerve
from mmtrack.sim.replanning import Replanned

SIDE_NAMES = {1: "left", -1: "right"}
STOP_SAFETY = 0.3  # s: a stop the replanner asks for begins this much earlier than needed


class Replanner:
    """Replans the rest of the reference around the obstacles the robot knows of, once per
    obstacle in the way (a static one gets a side, kept; one switch at most)."""

    def __init__(self, robot: RobotModel, config: ReplanConfig, retime: RetimeConfig) -> None:
        self.ctx = ReplanContext.of(robot, config, retime)
        self.base = base_spheres(robot, self.ctx.spheres)
        self.sides: dict[str, int] = {}  # obstacle → side chosen (kept: hysteresis)
        self.switches: dict[str, int] = {}
        self.given_up: set[str] = set()

    def reset(self, reference: Reference) -> None:
        self.reference = reference
        self.swept = SweptSpheres(self.ctx.robot, self.ctx.spheres, reference)
        self.checked: dict[int, int] = {}  # obstacle index → first sample not yet checked

    def consider(self, k: int, obstacles: Sequence[Obstacle]) -> Replanned | None:
        cfg, ref = self.ctx.config, self.reference
        if not cfg.enabled:
            return None
        horizon = min(len(ref.t), k + 1 + round(cfg.look_ahead / ref.dt))
        for j, obstacle in enumerate(obstacles):
            first = max(self.checked.get(j, k + 1), k + 1)
            if obstacle.name in self.given_up or first >= horizon:
                continue
            conflict = find_conflict(obstacle, self.swept, self.base, first, horizon, cfg.margin)
            self.checked[j] = horizon
            if conflict is not None:
                return self._replan(k, conflict, list(obstacles))
        return None

    def _replan(self, k: int, conflict: Conflict, obstacles: list[Obstacle]) -> Replanned:
        tic = time.perf_counter()
        ref, name = self.reference, conflict.obstacle.name
        start = k + max(1, math.ceil(self.ctx.config.latency / ref.dt - 1e-9))
        side: int | None = None
        try:
            if any(conflict.obstacle.velocity):
                detour = give_way(self.ctx, ref, start, conflict, obstacles)
            else:
                side, detour = self._swerve(k, start, conflict, obstacles)
        except (Blocked, Unreachable) as exc:
            self.given_up.add(name)
            reason = "part unreachable" if isinstance(exc, Unreachable) else "blocked"
            failed = {
                "t": float(ref.t[k]),
                "event": "replan_failed",
                "obstacle": name,
                "reason": reason,
                "detail": str(exc),
                "plan_clearance_m": conflict.clearance,  # what the unchanged plan keeps
                "compute_ms": 1e3 * (time.perf_counter() - tic),
            }
            # stopped before a static obstacle the plan would come closer to than the
            # controller keeps; a moving one is the controller's (it yields; a robot that
            # stops in its path is walked into)
            stop_at = None
            moving = any(conflict.obstacle.velocity)
            if not moving and conflict.clearance < self.ctx.config.stop_below:
                stop_at = stop_before(self.ctx, self.reference, k, conflict)
            failed["stop_at"] = stop_at
            return Replanned(None, k, [failed], f"{reason}: {exc}", stop_at)
        seconds = time.perf_counter() - tic
        takes_over = detour.span.start  # the budget: deterministic (the compute is recorded)
        if self.ctx.config.measured_latency:
            takes_over = max(takes_over, k + math.ceil(seconds / ref.dt - 1e-9))
        event = _event(ref, k, takes_over, seconds, name, side, detour, self.ctx.config.latency)
        self.reset(detour.reference)
        return Replanned(detour.reference, takes_over, [event])

    def _swerve(
        self, k: int, start: int, conflict: Conflict, obstacles: list[Obstacle]
    ) -> tuple[int, Detour]:
        """The detour on the side :meth:`_sides` prefers, else on the other while none is
        kept for this obstacle yet (the side is chosen once: where a detour exists); on
        neither, the same stopping first (:mod:`.restart`)."""
        name = conflict.obstacle.name
        failures: list[Blocked | Unreachable | None] = []  # the preferred side's, per way
        # (how, whether the offset may be held longer before the obstacle on a retry)
        builds: list[tuple[Build | None, bool]] = [(None, True)]
        if self.ctx.config.stop_and_go:
            builds.append((stop_and_go(k), False))
        sides = self._sides(conflict)
        for build, widen in builds:
            failure: Blocked | Unreachable | None = None
            for side, need in sides:
                try:
                    detour = swerve(
                        self.ctx,
                        self.reference,
                        start,
                        conflict,
                        side,
                        need,
                        obstacles,
                        build,
                        widen_before=widen,
                    )
                except (Blocked, Unreachable) as exc:
                    failure = failure or exc
                    continue
                if self.sides.get(name, side) != side:
                    self.switches[name] = 1
                self.sides[name] = side
                return side, detour
            failures.append(failure)
        # the reason: the part out of reach on a detour (whatever its timing), else why
        # the most lenient way failed, on the preferred side
        unreachable = [f for f in failures if isinstance(f, Unreachable)]
        reason = unreachable[0] if unreachable else failures[-1]
        assert reason is not None
        raise reason

    def _sides(self, conflict: Conflict) -> list[tuple[int, np.ndarray]]:
        """The sides to try passing on, in order, with the offsets [m] needed there at each
        sample of the conflict: the side kept once chosen (the other once, if it cannot
        pass at all), else the one needing the smaller offset (a tie: away from the arm)
        and then the other."""
        cfg, name = self.ctx.config, conflict.obstacle.name
        span = (conflict.first, conflict.last + 1)
        need = {
            s: required_offsets(conflict, self.swept, *span, s, cfg.margin, cfg.max_offset)
            for s in (1, -1)
        }
        size = {s: float(need[s].max()) for s in need}
        side = self.sides.get(name)
        if side is not None:
            if math.isinf(size[side]) and self.switches.get(name, 0) == 0:
                side = -side
            order = [side]
        else:
            if abs(size[1] - size[-1]) <= cfg.side_hysteresis:
                side = -tool_side(self.reference, conflict.first)
            else:
                side = 1 if size[1] < size[-1] else -1
            order = [side, -side]
        sides = [(s, need[s]) for s in order if not math.isinf(size[s])]
        if not sides:
            raise Blocked(f"no lateral offset up to {cfg.max_offset:g} m passes {name!r}")
        return sides


def _event(
    ref: Reference,
    k: int,
    takes_over: int,
    seconds: float,
    name: str,
    side: int | None,
    detour: Detour,
    latency: float,
) -> dict[str, Any]:
    """The run's record of one replan (``latency`` [s]: the replan's budget before the
    detour's own)."""
    start, budget = detour.span.start, latency + detour.budget
    kind = "give_way" if side is None else "swerve"
    return {
        "t": float(ref.t[k]),
        "event": "replan",
        "kind": "stop_and_go" if side is not None and detour.speed_lost >= 1.0 else kind,
        "obstacle": name,
        "side": None if side is None else SIDE_NAMES[side],
        "offset_m": 0.0 if detour.offset is None else detour.offset.size,
        "compute_ms": 1e3 * seconds,
        "latency_s": float((takes_over - k) * ref.dt),
        "budget_s": budget,
        "over_budget": bool(seconds > budget),
        "takes_over_at": float(ref.t[min(takes_over, len(ref.t) - 1)]),
        "splice_at": float(ref.t[start]),  # where the new reference leaves the old
        "slowdown": detour.speed_lost,
        "time_lost_s": float(detour.time_lost),
        "old_path_xy": _polyline(ref.base[start : detour.span.stop, :2]),  # for the plots
    }


def stop_before(ctx: ReplanContext, ref: Reference, k: int, conflict: Conflict) -> float:
    """When [s] the controlled stop must begin, from sample ``k`` of ``ref``, for the base
    braking at its limit to be at rest before the conflict (and ``STOP_SAFETY`` s earlier)."""
    speed = float(np.abs(ref.v[k : conflict.first + 1]).max())
    braking = speed / ctx.robot.limits.base_v_dot
    return max(float(ref.t[k + 1]), float(ref.t[conflict.first]) - braking - STOP_SAFETY)


def _polyline(xy: np.ndarray, points: int = 30) -> list[list[float]]:
    """``xy`` (K, 2) [m] thinned to about ``points`` vertices, rounded to 1 mm."""
    step = max(1, len(xy) // points)
    kept = np.vstack((xy[::step], xy[-1:]))
    return [[round(float(x), 3), round(float(y), 3)] for x, y in kept]

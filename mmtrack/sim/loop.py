"""The closed loop: controller ⇄ plant over a retimed reference."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from mmtrack.errors import SolverError
from mmtrack.interrupts import reraise_pending
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout, reference_trajectory
from mmtrack.model.trajectory import Reference
from mmtrack.sim.controller import Controller, ControlOutput, StopsOnRequest, declares
from mmtrack.sim.goal import GoalConfig, GoalMonitor
from mmtrack.sim.metrics import TrackingErrors, tracking_errors
from mmtrack.sim.plant import Plant
from mmtrack.sim.replanning import FollowsNewReference, Replanned, Replans
from mmtrack.sim.runtime import ScenarioRuntime
from mmtrack.sim.scenario import Scenario
from mmtrack.sim.usage import PlantRateUsage


@dataclass(frozen=True)
class InitialOffset:
    """Initial state error: base position along x and y [m], heading [rad]."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0

    def state_shift(self, layout: StateLayout) -> np.ndarray:
        """The offset as a state vector (zero but for the base pose)."""
        shift = np.zeros(layout.nx)
        shift[layout.pose] = (self.x, self.y, self.theta)
        return shift


@dataclass(frozen=True)
class Run:
    """A simulated run sampled at the control period.

    Attributes
    ----------
    t : (K,) [s]; state : (K, 5 + 2n) plant state at each control instant
    command : (K, 2 + n) applied (saturated) input; setpoint : (K, 5 + 2n) the
    controller's predicted next state (joint position/velocity set-points)
    tracking : the tracking errors, magnitudes and signed components, and the measured EE
        pose (:class:`mmtrack.sim.metrics.TrackingErrors`); errors : (K, 5) their
        magnitudes, see :data:`mmtrack.sim.metrics.ERROR_NAMES`
    controller_seconds, solve_seconds : (K,) time per step [s]
    iterations : (K,); ok : (K,) bool; status : list of solver status strings
    limit_usage : (K, limits) peak usage of each limit within each control period, from the
        plant's substeps (:mod:`mmtrack.sim.usage`); limit_usage_names : its columns
    """

    t: np.ndarray
    state: np.ndarray
    command: np.ndarray
    setpoint: np.ndarray
    tracking: TrackingErrors
    controller_seconds: np.ndarray
    solve_seconds: np.ndarray
    iterations: np.ndarray
    ok: np.ndarray
    status: list[str]
    controller: str
    wall_seconds: float
    reference: Reference  # what was tracked: the input's reference, and its tail if any
    min_clearance: np.ndarray  # (K,) [m], inf while no obstacle is present
    true_part_error: np.ndarray  # (K,) EE distance to the true part pose [m]
    events: list[dict[str, Any]] = field(default_factory=list)
    collisions: list[dict[str, Any]] = field(default_factory=list)
    scenario: str = "nominal"
    seed: int = 0
    limit_usage: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    limit_usage_names: list[str] = field(default_factory=list)

    @property
    def errors(self) -> np.ndarray:
        """(K, 5) the tracking errors' magnitudes (:data:`mmtrack.sim.metrics.ERROR_NAMES`)."""
        return self.tracking.magnitudes


logger = logging.getLogger(__name__)
RUNAWAY = 50.0  # joint speeds beyond this many times their limits: the loop has diverged


def simulate(
    robot: RobotModel,
    plant: Plant,
    reference: Reference,
    controller: Controller,
    offset: InitialOffset | None = None,
    progress: Callable[[int, int], None] | None = None,
    scenario: Scenario | None = None,
    seed: int = 0,
    goal: GoalConfig | None = None,
    replanner: Replans | None = None,
) -> Run:
    """Track ``reference`` with ``controller`` on ``plant`` from the (offset) initial state.

    With a ``scenario`` drawn for the run (:meth:`Scenario.drawn
    <mmtrack.sim.scenario.Scenario.drawn>`; build ``plant`` with
    :func:`mmtrack.sim.runtime.scenario_plant` from it), its events, noise and delay apply;
    every random draw of the run comes from ``seed``.
    Past the reference's end the loop goes on tracking its final pose until the robot has
    settled there (``goal``, :mod:`mmtrack.sim.goal`); the run's ``reference`` is what it
    tracked, that tail included. A ``replanner`` (:class:`mmtrack.sim.replanning.Replans`)
    is told of the obstacles seen at every step and may hand the controller a new
    reference; the run's reference is then the replanned one.

    BLAS runs single-threaded meanwhile: the controllers' matrices are small, and
    OpenBLAS threads only add overhead there (measured: a 48-parameter LTV-MPC step
    took 23 ms with two threads on two busy cores, 1.3 ms with one).
    """
    placed = scenario or Scenario()
    if not placed.is_drawn:
        raise ValueError("simulate: draw the scenario for the run first (Scenario.drawn)")
    with threadpool_limits(limits=1, user_api="blas"):
        return _closed_loop(
            robot,
            plant,
            reference,
            controller,
            offset,
            progress,
            placed,
            seed,
            goal or GoalConfig(),
            replanner,
        )


class _Log:
    """The per-step records of one run, preallocated for ``K`` control steps."""

    def __init__(self, robot: RobotModel, K: int, nx: int, nu: int) -> None:
        self.usage = PlantRateUsage(robot, K)
        self.state, self.setpoint = np.empty((K, nx)), np.empty((K, nx))
        self.command = np.empty((K, nu))
        self.controller_seconds, self.solve_seconds = np.empty(K), np.empty(K)
        self.iterations, self.ok = np.empty(K, dtype=int), np.empty(K, dtype=bool)
        self.clearance = np.empty(K)
        self.status: list[str] = []

    def grow(self, K: int) -> None:
        """Room for ``K`` control steps (a replanned reference may be longer)."""
        for name, old in list(vars(self).items()):
            if isinstance(old, np.ndarray) and len(old) < K:  # the per-step arrays
                new = np.empty((K, *old.shape[1:]), dtype=old.dtype)
                new[: len(old)] = old
                setattr(self, name, new)
        self.usage.grow(K)

    def record(self, k: int, u: np.ndarray, out: ControlOutput, seconds: float) -> None:
        """Step ``k``: the input applied, the controller's output and its time [s]."""
        self.command[k], self.setpoint[k] = u, out.x_next
        self.controller_seconds[k], self.solve_seconds[k] = seconds, out.solve_seconds
        self.iterations[k], self.ok[k] = out.iterations, out.ok
        self.status.append(out.status)

    def advance(self, plant: Plant, k: int, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """The plant's state a period ``dt`` [s] after ``x``; its substeps go to the usage."""
        x_next, states, rates = plant.advance_sampled(x, u, dt)
        self.usage.record(k, states, rates, u)
        return x_next


def _check_finite(robot: RobotModel, qd_slice: slice, x: np.ndarray, t: float, name: str) -> None:
    """Raise if the loop diverged: a state not finite or joint speeds beyond RUNAWAY× limits."""
    qd = x[qd_slice]
    if not np.isfinite(x).all() or np.any(np.abs(qd) > RUNAWAY * robot.qd_max):
        raise SolverError(
            f"the closed loop diverged at t = {t:.2f} s (controller {name}): joint speeds "
            f"beyond {RUNAWAY:.0f}× their limits or a state no longer finite"
        )


class _Tracked:
    """What the loop tracks: a reference, its tail and the goal on it (a replan swaps them)."""

    def __init__(self, goal_config: GoalConfig, robot: RobotModel, reference: Reference) -> None:
        self.goal = GoalMonitor(goal_config, robot, reference)
        self.extended = reference.held(self.goal.tail_samples)  # what the tail, if any, tracks
        self.K, self.K_max = len(reference.t), len(self.extended.t)


def _closed_loop(
    robot: RobotModel,
    plant: Plant,
    reference: Reference,
    controller: Controller,
    offset: InitialOffset | None,
    progress: Callable[[int, int], None] | None,
    scenario: Scenario,
    seed: int,
    goal_config: GoalConfig,
    replanner: Replans | None,
) -> Run:
    start = time.perf_counter()
    tracked = _Tracked(goal_config, robot, reference)
    X_ref, U_ref = reference_trajectory(tracked.extended)
    x = X_ref[0] + (0.0 if offset is None else offset.state_shift(plant.layout))
    controller.reset(tracked.extended)
    if replanner is not None:
        replanner.reset(reference)
    runtime = ScenarioRuntime(
        scenario, robot, plant, controller, tracked.extended, np.random.default_rng(seed)
    )
    log = _Log(robot, tracked.K_max, plant.layout.nx, plant.layout.nu)
    u_prev = U_ref[0].copy()
    replanning = _Replanning(replanner, controller, runtime)
    k = 0
    while k < tracked.K_max:
        reraise_pending()  # a signal a foreign call took in without raising ends the run here
        if replanning.due(k):
            tracked = replanning.take_over(goal_config, robot, log)
        log.state[k] = x
        tracked.goal.observe(k, x)
        t = float(tracked.extended.t[k])
        measured, log.clearance[k] = runtime.before_step(t, x)
        replanning.ask(k, t)
        tic = time.perf_counter()
        out = controller.step(k, measured, u_prev)
        seconds = time.perf_counter() - tic
        u = plant.saturate(runtime.delayed(out.u, U_ref[0]))
        log.record(k, u, out, seconds)
        last = tracked.goal.finished(k, runtime.stopped)
        if not last:
            x = log.advance(plant, k, x, u, reference.dt)
            next_t = float(tracked.extended.t[k]) + reference.dt
            _check_finite(robot, plant.layout.qd, x, next_t, controller.name)
        u_prev = u
        if k == tracked.K - 1 and not last:
            logger.info("holding the final pose until the robot settles")
        if progress is not None:
            progress(k + 1, tracked.K if k < tracked.K else tracked.K_max)
        if last:
            break
        k += 1
    k = min(k, tracked.K_max - 1)
    log.usage.record(k, x[None], plant.derivative(x, u_prev)[None], u_prev)  # last sample
    run_reference = tracked.extended.rows(np.arange(k + 1))
    goal_event = tracked.goal.outcome(k, float(run_reference.t[-1]), runtime.stopped)
    past, seconds = k + 1 - tracked.K, time.perf_counter() - start
    logger.debug("simulated %d steps (%d past the reference's end) in %.2f s", k + 1, past, seconds)
    return _finish(robot, log, run_reference, runtime, controller.name, goal_event, seed, start)


class _Replanning:
    """The replanning stage's part of the loop: asked at every step once an obstacle is
    known, its new reference swapped in at its ``takes_over`` sample, the controlled stop
    it asks for (no way past an obstacle) begun at its time."""

    def __init__(
        self, replanner: Replans | None, controller: Controller, runtime: ScenarioRuntime
    ) -> None:
        self.replanner, self.controller, self.runtime = replanner, controller, runtime
        self.pending: Replanned | None = None
        self.stop_at = np.inf

    def due(self, k: int) -> bool:
        return self.pending is not None and self.pending.takes_over == k

    def take_over(self, goal_config: GoalConfig, robot: RobotModel, log: _Log) -> _Tracked:
        """The pending reference, now tracked by the controller and the runtime."""
        assert self.pending is not None and self.pending.reference is not None
        tracked = _Tracked(goal_config, robot, self.pending.reference)
        log.grow(tracked.K_max)
        self.runtime.retarget(tracked.extended)
        if declares(self.controller, FollowsNewReference):
            self.controller.retarget(tracked.extended)
        self.pending = None
        return tracked

    def ask(self, k: int, t: float) -> None:
        """Sample ``k`` at time ``t`` [s]: the replanner's answer; its events go to the run."""
        runtime = self.runtime
        if self.replanner is not None and runtime.known and self.pending is None:
            decision = self.replanner.consider(k, runtime.known)
            if decision is not None:
                runtime.events.extend(decision.events)
                for event in decision.events:
                    logger.info("%s at %.2f s: %s", event["event"], event["t"], _describe(event))
                if decision.stop_reason is not None:
                    runtime.stop_reason = decision.stop_reason
                if decision.stop_at is not None:
                    self.stop_at = min(self.stop_at, decision.stop_at)
                if decision.reference is not None:
                    self.pending = decision
        if t + 1e-9 >= self.stop_at and declares(self.controller, StopsOnRequest):
            self.controller.stop_now(t)


def _describe(event: dict[str, Any]) -> str:
    if event["event"] == "replan":
        first = "stops, then goes " if event.get("kind") == "stop_and_go" else ""
        return (
            f"{first}around {event['obstacle']!r} on the {event['side']}, {event['offset_m']:.2f} m "
            f"aside, {event['time_lost_s']:.2f} s lost, {event['compute_ms']:.0f} ms compute"
        )
    return f"{event['obstacle']!r}: {event['reason']} ({event['detail']})"


def _finish(
    robot: RobotModel,
    log: _Log,
    tracked: Reference,
    runtime: ScenarioRuntime,
    controller: str,
    goal_event: dict[str, Any],
    seed: int,
    start: float,
) -> Run:
    """The run of the first ``len(tracked.t)`` samples of ``log``."""
    n = len(tracked.t)
    errors = tracking_errors(robot, tracked, log.state[:n])
    usage_names, usage_peaks = log.usage.finish()
    return Run(
        tracked.t.copy(),
        log.state[:n],
        log.command[:n],
        log.setpoint[:n],
        errors,
        log.controller_seconds[:n],
        log.solve_seconds[:n],
        log.iterations[:n],
        log.ok[:n],
        log.status,
        controller,
        time.perf_counter() - start,
        reference=tracked,
        min_clearance=log.clearance[:n],
        true_part_error=runtime.true_part_error(errors.ee_pose[:, :3]),
        events=[*runtime.events, goal_event],
        collisions=runtime.collisions,
        scenario=runtime.scenario.name,
        seed=seed,
        limit_usage=usage_peaks[:n],
        limit_usage_names=usage_names,
    )

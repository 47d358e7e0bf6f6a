"""An MPC tracking controller: a :class:`TrackingProblem`, a solver and the layers around it.

Each step is the same orchestration whatever the solver: the disturbance observer and
the payload estimate take the measurement, the solver solves the horizon, the controlled
stop takes over when no input keeps the robot clear, and the speed governor checks the
first input before it is sent. Build one with :mod:`mmtrack.control.factory`.
"""

from __future__ import annotations

import numpy as np

from mmtrack.control.config import MPCConfig
from mmtrack.control.layers.governor import SpeedGovernor
from mmtrack.control.layers.observer import DisturbanceObserver
from mmtrack.control.layers.payload import PayloadLayer
from mmtrack.control.layers.stop import ControlledStop
from mmtrack.control.problem import TrackingProblem
from mmtrack.control.solvers.base import Solver
from mmtrack.model.collision import Obstacle
from mmtrack.model.robot import RobotModel
from mmtrack.model.trajectory import Reference
from mmtrack.sim.controller import ControlOutput
from mmtrack.sim.plant import Plant


class MPCController:
    """Tracks a reference with ``solver`` on the tracking problem of ``config``.

    ``model`` is the controller's own model of the robot (shared by the solver and the
    layers; the payload layer changes it). ``governor`` is optional.
    """

    def __init__(
        self,
        robot: RobotModel,
        config: MPCConfig,
        model: Plant,
        solver: Solver,
        payload: PayloadLayer,
        governor: SpeedGovernor | None,
    ) -> None:
        self.robot, self.config, self.model = robot, config, model
        self.solver, self.payload, self.governor = solver, payload, governor
        self.observer = DisturbanceObserver(model.layout, config.disturbance_gain)
        self.stop = ControlledStop(model, robot, config.stop_horizon, config.obstacle_margin)
        self.name = solver.name
        self.observes_in_step = True  # step() folds in its state (see defer_observation)
        self._problem: TrackingProblem | None = None
        self._part: tuple[np.ndarray, float, float] | None = None  # the part's perceived offset

    @property
    def problem(self) -> TrackingProblem:
        if self._problem is None:
            raise RuntimeError("reset() the controller with a reference first")
        return self._problem

    def reset(self, reference: Reference) -> None:
        self.payload.reset(reference)
        self.observer.reset()
        self.stop.reset()
        self._part = None
        self._track(reference, [])

    def retarget(self, reference: Reference) -> None:
        """Track a replanned ``reference`` (:class:`mmtrack.sim.replanning.FollowsNewReference`):
        the problem is built anew on it with the obstacles and the part's offset known so
        far; the estimates, the observer and the payload are kept."""
        self.payload.retarget(reference)
        self._track(reference, self.problem.obstacles)

    def _track(self, reference: Reference, obstacles: list[Obstacle]) -> None:
        """The tracking problem on ``reference`` with ``obstacles`` and the part's offset
        perceived (if any), and the solver prepared for it."""
        with self.payload.unloaded() as model:
            self._problem = TrackingProblem(self.robot, reference, self.config, model)
        for obstacle in obstacles:
            self._problem.add_obstacle(obstacle)
        if self._part is not None and reference.grasp_window is not None:
            self._problem.set_part_offset(*self._part, reference.grasp_window)
        self.solver.reset(self._problem)

    # -- scenario events (sim.controller protocols) ---------------------------
    def add_obstacle(self, obstacle: Obstacle) -> None:
        self.problem.add_obstacle(obstacle)

    def set_part_offset(
        self, offset: np.ndarray, yaw: float, t_perceived: float, window: tuple[float, float]
    ) -> None:
        self._part = (offset, yaw, t_perceived)
        self.problem.set_part_offset(offset, yaw, t_perceived, window)

    def set_payload(self, mass: float, radius: float) -> None:
        if self.payload.tell(mass, radius):
            self.solver.model_changed()

    @property
    def stopped_at(self) -> float | None:
        return self.stop.stopped_at

    def stop_now(self, t: float) -> None:
        if self.stop.stopped_at is None:
            self.stop.begin(t)

    # -- measurements ------------------------------------------------------
    def observe(self, k: int, x: np.ndarray, u_prev: np.ndarray) -> None:
        """The *measured* state at sample ``k`` after ``u_prev`` was applied over the last
        period, for the payload estimate. :meth:`step` calls it itself unless a wrapper
        feeds it predicted states (:meth:`defer_observation`): an estimate fed by its own
        model's predictions chases itself."""
        t = float(self.problem.t[min(k, len(self.problem.t) - 1)])
        if self.payload.observe(t, x, u_prev):
            self.solver.model_changed()

    def defer_observation(self) -> None:
        """From now on the measurements arrive through :meth:`observe` only."""
        self.observes_in_step = False

    # -- the step ----------------------------------------------------------
    def step(self, k: int, x: np.ndarray, u_prev: np.ndarray) -> ControlOutput:
        problem = self.problem
        k = problem.clamp(k)
        if self.stop.stopped_at is not None:
            return self.stop.command(x, problem.dt)
        self.observer.update(x)
        if self.observes_in_step:
            self.observe(k, x, u_prev)
        if self.payload.before_command(float(problem.t[k])):  # the gripper opened
            self.solver.model_changed()
        solution = self.solver.solve(problem, k, x, u_prev, self.observer.disturbance)
        if self.stop.unavoidable(solution, problem.dt):
            self.stop.begin(float(problem.reference.t[k]))
            return self.stop.command(x, problem.dt)
        u, x_next = solution.u, solution.x_next
        if self.governor is not None:
            u, x_next, changed = self.governor.govern(x, solution, problem.dt)
            if changed:  # the plan follows the command actually sent
                self.solver.follow(u - solution.u)
        self.observer.expect(x_next)
        return ControlOutput(
            u, x_next, solution.seconds, solution.iterations, solution.status, solution.ok
        )

"""Compensation of a known actuator delay for any controller (a Smith-predictor-style wrapper).

With a delay of ``d`` control periods the command computed at sample ``k`` acts
from sample ``k + d`` on, and the inputs for samples ``k … k + d − 1`` are the
commands already sent. The wrapper predicts the state at ``k + d`` through those
pending commands with the controller's own model when it has one (so a payload it
was told about is in the prediction; else the nominal robot), one RK4 step per period
(the discretization the MPCs use) plus the model error per period learnt from the
measured transitions (its own offset-free observer: one model step from each measured
state under the command that acted, against the next measurement), and asks the wrapped
controller for the input at ``k + d``. Without it, an MPC that reacts within one period (p = N) destabilizes
the loop under a one-period delay (measured: the straight plan diverges).
"""

from __future__ import annotations

from collections import deque
from typing import Protocol, runtime_checkable

import numpy as np

from mmtrack.control.layers.forwarding import ForwardsEvents
from mmtrack.control.layers.observer import DisturbanceObserver
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout, reference_trajectory
from mmtrack.model.trajectory import Reference
from mmtrack.sim.controller import Controller, ControlOutput
from mmtrack.sim.plant import Plant, PlantConfig


@runtime_checkable
class LearnsFromMeasurements(Protocol):
    """A controller that learns from the measured transitions (a payload estimate)."""

    def observe(self, k: int, x: np.ndarray, u_prev: np.ndarray) -> None: ...

    def defer_observation(self) -> None: ...


@runtime_checkable
class HasModel(Protocol):
    """A controller with its own model of the robot (a payload it carries is in it)."""

    model: Plant


class DelayCompensated(ForwardsEvents):
    """``controller`` driving an actuator that applies each command ``periods`` later.

    The loop must fill the delay line with the reference's first input, as
    :meth:`mmtrack.sim.runtime.ScenarioRuntime.delayed` does. The scenario events go to
    the wrapped controller (those it takes).
    """

    def __init__(
        self, controller: Controller, robot: RobotModel, periods: int, gain: float = 0.2
    ) -> None:
        if periods < 1:
            raise ValueError("delay compensation needs at least one period")
        self._controller, self._robot, self.periods = controller, robot, periods
        self._observer = DisturbanceObserver(StateLayout(robot.n_arm), gain)
        self.name = controller.name
        self._pending: deque[np.ndarray] = deque()
        self._model: Plant | None = None
        # a controller that learns from measurements gets them, not the predictions below
        self._learner = controller if isinstance(controller, LearnsFromMeasurements) else None
        if self._learner is not None:
            self._learner.defer_observation()

    def reset(self, reference: Reference) -> None:
        self._controller.reset(reference)
        self._observer.reset()
        self._dt = reference.dt
        own = self._controller.model if isinstance(self._controller, HasModel) else None
        self._model = own if own is not None else Plant(self._robot, PlantConfig())
        _, U = reference_trajectory(reference)
        self._pending = deque([U[0].copy()] * self.periods)

    def step(self, k: int, x: np.ndarray, u_prev: np.ndarray) -> ControlOutput:
        assert self._model is not None
        if self._learner is not None:
            self._learner.observe(k, x, u_prev)  # the measured transition, applied input
        # the model error per period, learnt from the measured transitions (a Smith
        # predictor's): without it a model error is a steady tracking error behind the delay
        self._observer.update(x)
        w = self._observer.disturbance
        x_ahead = x
        for i, u in enumerate(self._pending):
            x_ahead = self._model.rk4(x_ahead, u, self._dt) + w
            if i == 0:  # what the next measurement should be
                self._observer.expect(x_ahead)
        out = self._controller.step(k + self.periods, x_ahead, self._pending[-1])
        self._pending.popleft()
        # the actuator clips what it receives (the controller's model may not saturate)
        self._pending.append(np.clip(out.u, -self._model.u_max, self._model.u_max))
        return out

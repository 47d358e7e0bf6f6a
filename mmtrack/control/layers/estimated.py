"""A controller fed a state estimate instead of the measured state: the one layer every
filter between the sensors and a controller uses (the localization EKF, the state filter).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from mmtrack.control.layers.forwarding import ForwardsEvents
from mmtrack.model.trajectory import Reference
from mmtrack.sim.controller import Controller, ControlOutput


class Estimator(Protocol):
    """What the layer asks of a filter."""

    def reset(self) -> None: ...

    def estimate(self, x: np.ndarray, u_applied: np.ndarray, dt: float) -> np.ndarray:
        """The state estimate (nx,) from the measured state ``x`` and the input
        ``u_applied`` that acted over the last period ``dt`` [s]."""
        ...


class Estimated(ForwardsEvents):
    """``controller`` fed ``estimator``'s estimate of the measured state. Scenario events go
    to the wrapped controller."""

    def __init__(self, controller: Controller, estimator: Estimator) -> None:
        self._controller, self.estimator = controller, estimator
        self.name = controller.name
        self._dt = 0.0

    def reset(self, reference: Reference) -> None:
        self.estimator.reset()
        self._dt = reference.dt
        self._controller.reset(reference)

    def step(self, k: int, x: np.ndarray, u_prev: np.ndarray) -> ControlOutput:
        return self._controller.step(k, self.estimator.estimate(x, u_prev, self._dt), u_prev)

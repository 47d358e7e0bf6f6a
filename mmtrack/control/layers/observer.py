"""Offset-free tracking: a constant additive disturbance on the predicted steps, estimated
from the one-step prediction error."""

from __future__ import annotations

import numpy as np

from mmtrack.model.state import StateLayout, state_difference


class DisturbanceObserver:
    """Integrates ``gain`` × the one-step prediction error of the base pose and the joint
    velocities (the states a model error shows in first) into ``disturbance`` (nx,)."""

    def __init__(self, layout: StateLayout, gain: float) -> None:
        self.gain = gain
        self.observed = np.zeros(layout.nx, dtype=bool)
        self.observed[layout.pose] = True
        self.observed[layout.qd] = True
        self.disturbance = np.zeros(layout.nx)
        self._x_predicted: np.ndarray | None = None

    def reset(self) -> None:
        self.disturbance = np.zeros_like(self.disturbance)
        self._x_predicted = None

    def update(self, x: np.ndarray) -> None:
        """Fold in the measured state ``x`` against the prediction made for it."""
        if self._x_predicted is not None and self.gain > 0:
            innovation = state_difference(x, self._x_predicted)
            self.disturbance[self.observed] += self.gain * innovation[self.observed]

    def expect(self, x_next: np.ndarray) -> None:
        """The state predicted for the next measurement."""
        self._x_predicted = x_next

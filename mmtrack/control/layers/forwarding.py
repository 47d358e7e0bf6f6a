"""What every layer that wraps a controller does with the scenario's events: pass them to
the wrapped controller if it declares it takes them (:mod:`mmtrack.sim.controller`)."""

from __future__ import annotations

import numpy as np

from mmtrack.model.collision import Obstacle
from mmtrack.model.trajectory import Reference
from mmtrack.sim.controller import (
    CarriesPayload,
    Controller,
    SeesObstacles,
    SeesPart,
    Stops,
    StopsOnRequest,
    declares,
)
from mmtrack.sim.replanning import FollowsNewReference


class ForwardsEvents:
    """Scenario events and the controlled stop of the wrapped ``_controller``."""

    _controller: Controller

    def retarget(self, reference: Reference) -> None:
        """A replanned reference: the wrapped controller takes it (the layer keeps its state)."""
        if declares(self._controller, FollowsNewReference):
            self._controller.retarget(reference)

    def add_obstacle(self, obstacle: Obstacle) -> None:
        if declares(self._controller, SeesObstacles):
            self._controller.add_obstacle(obstacle)

    def set_part_offset(
        self, offset: np.ndarray, yaw: float, t_perceived: float, window: tuple[float, float]
    ) -> None:
        if declares(self._controller, SeesPart):
            self._controller.set_part_offset(offset, yaw, t_perceived, window)

    def set_payload(self, mass: float, radius: float) -> None:
        if declares(self._controller, CarriesPayload):
            self._controller.set_payload(mass, radius)

    def stop_now(self, t: float) -> None:
        if declares(self._controller, StopsOnRequest):
            self._controller.stop_now(t)

    @property
    def stopped_at(self) -> float | None:
        return self._controller.stopped_at if declares(self._controller, Stops) else None

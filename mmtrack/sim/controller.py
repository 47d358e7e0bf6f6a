"""What the closed loop asks of a controller, and the scenario events a controller may take.

The loop needs only :class:`Controller`. A scenario's events (an obstacle appears, the
part is perceived, a payload is attached or released) reach a controller that declares it
takes them (:class:`SeesObstacles`, :class:`SeesPart`, :class:`CarriesPayload`); one that
may stop on its own (:class:`Stops`) says when it did.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, TypeGuard, TypeVar, runtime_checkable

import numpy as np

from mmtrack.model.collision import Obstacle
from mmtrack.model.trajectory import Reference

C = TypeVar("C")


def declares(controller: object, capability: type[C]) -> TypeGuard[C]:
    """Whether ``controller``'s class implements every member of ``capability`` (a method or
    property: an attribute set on one instance declares nothing), remembered per class
    (``isinstance`` with a Protocol looks up every member each time: tens of µs, and the
    loop and every layer ask each step)."""
    key = (type(controller), capability)
    if key not in _DECLARED:
        members = {*vars(capability), *getattr(capability, "__annotations__", {})}
        _DECLARED[key] = all(hasattr(key[0], n) for n in members if not n.startswith("_"))
    return _DECLARED[key]


_DECLARED: dict[tuple[type, type], bool] = {}


@dataclass(frozen=True)
class ControlOutput:
    """One control step.

    Attributes
    ----------
    u : input ``(v̇, ω̇, τ)`` to hold over the next period
    x_next : the controller's predicted state at the next step (joint set-points)
    solve_seconds : time spent in the QP/NLP solver [s]
    iterations : solver iterations
    status : solver status text
    ok : False when the solver failed and a fallback input was used
    """

    u: np.ndarray
    x_next: np.ndarray
    solve_seconds: float = 0.0
    iterations: int = 0
    status: str = "ok"
    ok: bool = True


class Controller(Protocol):
    """A tracking controller: prepared once per reference, then stepped at its period."""

    name: str

    def reset(self, reference: Reference) -> None:
        """Prepare for tracking ``reference`` from its first sample."""

    def step(self, k: int, x: np.ndarray, u_prev: np.ndarray) -> ControlOutput:
        """Input at reference sample ``k`` for measured state ``x``; ``u_prev`` was applied last."""
        ...


@runtime_checkable
class SeesObstacles(Protocol):
    """A controller that keeps clear of obstacles it is told of."""

    def add_obstacle(self, obstacle: Obstacle) -> None:
        """From now on keep clear of ``obstacle``."""


@runtime_checkable
class SeesPart(Protocol):
    """A controller that moves its end-effector target to where the part really is."""

    def set_part_offset(
        self, offset: np.ndarray, yaw: float, t_perceived: float, window: tuple[float, float]
    ) -> None:
        """The part is ``offset`` [m] / ``yaw`` [rad] from the plan's, seen at ``t_perceived``
        [s]; the grasp happens in ``window`` [s]."""


@runtime_checkable
class CarriesPayload(Protocol):
    """A controller whose model can carry a payload it is told of."""

    def set_payload(self, mass: float, radius: float) -> None:
        """The model carries (0: drops) a solid sphere of ``mass`` [kg], ``radius`` [m]."""


@runtime_checkable
class StopsOnRequest(Protocol):
    """A controller that comes to a controlled stop when told to (the replanner found no
    way past an obstacle ahead)."""

    def stop_now(self, t: float) -> None:
        """Begin the controlled stop at reference time ``t`` [s] (no-op if stopped)."""


@runtime_checkable
class Stops(Protocol):
    """A controller that may decide to stop (e.g. a collision it can no longer avoid)."""

    @property
    def stopped_at(self) -> float | None:
        """Reference time [s] of the controlled stop, None while tracking."""

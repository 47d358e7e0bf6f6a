"""What the closed loop asks of a replanner, and how a controller takes a new reference.

The loop tells a :class:`Replans` stage, at every control instant, the obstacles the robot
knows of; the stage may answer with a :class:`Replanned` reference, which the controller
(one that declares it, :class:`FollowsNewReference`) tracks from ``takes_over`` on. The
stage lives above the loop (:mod:`mmtrack.replan`); the loop knows only this protocol.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from mmtrack.model.collision import Obstacle
from mmtrack.model.trajectory import Reference


@dataclass(frozen=True)
class Replanned:
    """The stage's answer at one instant: a new ``reference`` (None: none could be made)
    for the controller to track from sample ``takes_over`` on, and the run's ``events``.
    The reference equals the current one up to where it was spliced: ``takes_over`` when
    the replan's compute fitted its latency budget, a few samples before it when not."""

    reference: Reference | None
    takes_over: int
    events: list[dict[str, Any]] = field(default_factory=list)
    stop_reason: str | None = None  # why the robot will have to stop, when it will
    stop_at: float | None = None  # reference time [s] the controlled stop must begin by


class Replans(Protocol):
    """A replanning stage between perception and the tracker."""

    def reset(self, reference: Reference) -> None:
        """The reference the robot tracks from now on (from its start, or a replan's)."""

    def consider(self, k: int, obstacles: Sequence[Obstacle]) -> Replanned | None:
        """At sample ``k`` the robot knows ``obstacles``: a new reference, or None."""
        ...


@runtime_checkable
class FollowsNewReference(Protocol):
    """A controller that can switch references mid-run, keeping its state (estimates,
    obstacles, the part's offset, its last plan)."""

    def retarget(self, reference: Reference) -> None:
        """Track ``reference`` from now on (same samples as the current one up to now)."""

"""The interface of a tracking-problem solver and what one solve returns."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mmtrack.control.problem import TrackingProblem


@dataclass(frozen=True)
class FirstStage:
    """The linear prediction of the first stage, ``x⁺ = x_ref + dx`` with ``∂x⁺/∂u = B``
    (lets a layer change the first input and keep the prediction consistent); ``dx0`` is
    the measured deviation from the reference."""

    dx0: np.ndarray
    x_ref: np.ndarray
    dx: np.ndarray
    B: np.ndarray

    def x_next(self, du: np.ndarray | None = None) -> np.ndarray:
        """Predicted next state with the first input changed by ``du``."""
        return self.x_ref + (self.dx if du is None else self.dx + self.B @ du)


@dataclass(frozen=True)
class Solution:
    """One solve over the horizon.

    Attributes
    ----------
    u : (nu,) first input; x_next : (nx,) predicted state one period on
    dX : (N, nx) predicted deviations from the reference, None when the solve failed
    clearance : the clearance rows ``(stage, coefficient, lower)`` the solve respected
    first : the linear first stage (LTV solvers), None otherwise
    seconds, iterations, status, ok : solver statistics (``ok`` False: a fallback input)
    """

    u: np.ndarray
    x_next: np.ndarray
    dX: np.ndarray | None
    clearance: tuple[np.ndarray, np.ndarray, np.ndarray] | None
    seconds: float
    iterations: int
    status: str
    ok: bool
    first: FirstStage | None = None


class Solver(Protocol):
    """Solves a :class:`TrackingProblem` from one sample to the next (warm-started)."""

    name: str

    def reset(self, problem: TrackingProblem) -> None:
        """Prepare for a new reference (forget every warm start)."""

    def model_changed(self) -> None:
        """The controller's model changed (a payload): rebuild what depends on it."""

    def solve(
        self,
        problem: TrackingProblem,
        k: int,
        x: np.ndarray,
        u_prev: np.ndarray,
        disturbance: np.ndarray,
    ) -> Solution:
        """Optimal inputs over the horizon from sample ``k`` and measured state ``x``, with
        ``u_prev`` applied last and ``disturbance`` (nx,) added to every predicted step."""
        ...

    def follow(self, du: np.ndarray) -> None:
        """The first input actually sent differs from the solution's by ``du``."""

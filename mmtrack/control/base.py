"""The controller interface the simulation loop talks to."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mmtrack.model.trajectory import Reference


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

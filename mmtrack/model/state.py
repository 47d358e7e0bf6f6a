"""The state and input layout every stage shares, and the reference in that layout.

State ``x = (x, y, θ, v, ω, q, q̇)`` (5 + 2n) [m, m, rad, m/s, rad/s, rad, rad/s];
input ``u = (v̇, ω̇, τ)`` (2 + n) [m/s², rad/s², N m]. Slice states with a
:class:`StateLayout`, never with raw indices.
"""

from __future__ import annotations

import numpy as np

from mmtrack.model.trajectory import Reference


class StateLayout:
    """Index helpers for the state and input vectors of an ``n``-joint arm.

    ``pose`` (x, y, θ), ``twist`` (v, ω), ``q``, ``qd`` slice the state; ``base_input``
    (v̇, ω̇) and ``tau`` slice the input.
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self.nx = 5 + 2 * n
        self.nu = 2 + n
        self.pose = slice(0, 3)
        self.twist = slice(3, 5)
        self.q = slice(5, 5 + n)
        self.qd = slice(5 + n, 5 + 2 * n)
        self.base_input = slice(0, 2)
        self.tau = slice(2, 2 + n)

    def units(self) -> tuple[list[str], list[str]]:
        """Units of each state and input column."""
        n = self.n
        state = ["m", "m", "rad", "m/s", "rad/s", *["rad"] * n, *["rad/s"] * n]
        return state, ["m/s^2", "rad/s^2", *["N m"] * n]

    def names(self, joints: tuple[str, ...]) -> tuple[list[str], list[str]]:
        """Column names of the state and the input."""
        state = ["x", "y", "theta", "v", "omega", *joints, *(f"{j}_dot" for j in joints)]
        inputs = ["v_dot", "omega_dot", *(f"tau_{j}" for j in joints)]
        return state, inputs


def reference_trajectory(reference: Reference) -> tuple[np.ndarray, np.ndarray]:
    """Reference states ``(K, 5 + 2n)`` at the samples and inputs ``(K, 2 + n)`` over each
    period in the shared layout. The jerk-limited reference's accelerations ramp within a
    period: the input held over period ``k`` is the mean of its two ends (exact for a
    ramp), not the value at its start (which lags the ramp by half a period: 9 mm of base
    drift in 1 s of open loop)."""
    X = np.column_stack((reference.base, reference.v, reference.omega, reference.q, reference.qd))
    U = np.column_stack((reference.v_dot, reference.omega_dot, reference.tau))
    U[:-1] = 0.5 * (U[:-1] + U[1:])
    return X, U


def state_to_tangent(layout: StateLayout, x: np.ndarray) -> np.ndarray:
    """(3 + n, nx): state deviation -> configuration tangent (base in the body frame)."""
    c, s = np.cos(x[2]), np.sin(x[2])
    T = np.zeros((3 + layout.n, layout.nx))
    T[0:2, 0:2] = [[c, s], [-s, c]]
    T[2, 2] = 1.0
    T[3:, layout.q] = np.eye(layout.n)
    return T


def state_difference(x: np.ndarray, x_ref: np.ndarray) -> np.ndarray:
    """``x − x_ref`` with the heading difference wrapped to (−π, π]."""
    d = x - x_ref
    d[..., 2] = np.angle(np.exp(1j * d[..., 2]))
    return d

"""Linearization of the plant: continuous Jacobians (pinocchio's analytic RNEA
derivatives) and the exact Jacobians of one RK4 step, ``δx⁺ = A δx + B δu``.

The arm rows follow from differentiating ``RNEA(ξ, ξ̇, [a_b; q̈])_arm = τ``
(implicit function theorem): ``∂q̈/∂z = −M_qq⁻¹ ∂τ_arm/∂z`` for the positions and
velocities, ``∂q̈/∂τ = M_qq⁻¹`` and ``∂q̈/∂a_b = −M_qq⁻¹ M_qb``. Pinocchio's
planar-joint derivatives are taken in the body frame; world ``(x, y)``
perturbations map to it through ``Rᵀ(θ)``.
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dpotrs

from mmtrack.model.state import state_difference
from mmtrack.sim.plant import Plant, rk4


def continuous_jacobians(
    plant: Plant, x: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(∂f/∂x, ∂f/∂u)`` of the plant's ``ẋ = f(x, u)`` at ``(x, u)``."""
    _, fx, fu = evaluate(plant, x, u)
    return fx, fu


def evaluate(
    plant: Plant, x: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(f, ∂f/∂x, ∂f/∂u)`` at ``(x, u)``, sharing the dynamics computations."""
    L = plant.layout
    n = L.n
    nv = n + 3
    theta, v = x[2], x[3]
    c, s = np.cos(theta), np.sin(theta)
    q_full, v_full, a_full = plant.whole_body(x, u)
    a_full[3:] = 0.0
    bias = pin.rnea(plant.pinocchio_model, plant.pinocchio_data, q_full, v_full, a_full)[3:]
    M, factor = plant.arm_factor(q_full)
    qdd = dpotrs(factor, u[L.tau] - bias, lower=0)[0]
    a_full[3:] = qdd
    dtau_dq, dtau_dv, _ = pin.computeRNEADerivatives(
        plant.pinocchio_model, plant.pinocchio_data, q_full, v_full, a_full
    )
    # one Cholesky solve for every column: [∂τ/∂ξ (nv) | ∂τ/∂ξ̇ (nv) | M_qb (3) | I (n)]
    rhs = np.empty((n, 2 * nv + 3 + n))
    rhs[:, :nv], rhs[:, nv : 2 * nv] = dtau_dq[3:], dtau_dv[3:]
    rhs[:, 2 * nv : 2 * nv + 3] = M[:3, 3:].T
    rhs[:, 2 * nv + 3 :] = np.eye(n)
    sol = dpotrs(factor, rhs, lower=0)[0]
    sol[:, 0:2] = sol[:, 0:2] @ np.array([[c, s], [-s, c]])  # world (x, y) -> body frame
    state_cols, input_cols = _columns(n)
    fx = np.zeros((L.nx, L.nx))
    fu = np.zeros((L.nx, L.nu))
    fx[0, 2], fx[0, 3] = -v * s, c
    fx[1, 2], fx[1, 3] = v * c, s
    fx[2, 4] = 1.0
    fu[3, 0] = fu[4, 1] = 1.0
    fx[L.q, L.qd] = np.eye(n)
    fx[L.qd] = -sol[:, state_cols]
    fu[L.qd] = sol[:, input_cols]
    fu[L.qd, :2] *= -1.0
    xdot = np.empty(L.nx)
    xdot[0], xdot[1], xdot[2] = v * c, v * s, x[4]
    xdot[3], xdot[4] = u[0], u[1]
    xdot[L.q] = x[L.qd]
    xdot[L.qd] = qdd
    return xdot, fx, fu


@functools.cache
def _columns(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Columns of the solved block feeding the state (x, y, θ, v, ω, q, q̇) and the inputs."""
    nv = n + 3
    state = np.r_[0, 1, 2, nv, nv + 2, 3:nv, nv + 3 : 2 * nv]
    inputs = np.r_[2 * nv, 2 * nv + 2, 2 * nv + 3 : 2 * nv + 3 + n]
    return state, inputs


class _Sensitive:
    """A state ``x`` with its sensitivities ``x_x = ∂x/∂x₀`` and ``x_u = ∂x/∂u`` (None: the
    identity and zero of the initial state), closed under the operations of an RK4 step: the
    plant's RK4 step taken on it gives the step's exact Jacobians."""

    __slots__ = ("x", "x_u", "x_x")

    def __init__(self, x: np.ndarray, x_x: np.ndarray | None, x_u: np.ndarray | None) -> None:
        self.x, self.x_x, self.x_u = x, x_x, x_u

    def __add__(self, other: _Sensitive) -> _Sensitive:
        assert other.x_x is not None and other.x_u is not None
        x_x = np.eye(self.x.size) + other.x_x if self.x_x is None else self.x_x + other.x_x
        x_u = other.x_u if self.x_u is None else self.x_u + other.x_u
        return _Sensitive(self.x + other.x, x_x, x_u)

    def __rmul__(self, scale: float) -> _Sensitive:
        assert self.x_x is not None and self.x_u is not None
        return _Sensitive(scale * self.x, scale * self.x_x, scale * self.x_u)


def rk4_step_jacobians(
    plant: Plant, x: np.ndarray, u: np.ndarray, h: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One RK4 step ``x⁺ = F(x, u)`` of length ``h`` and its exact ``A = ∂F/∂x``, ``B = ∂F/∂u``
    (the plant's :func:`~mmtrack.sim.plant.rk4` on the state and its sensitivities; the
    same in compiled C when the plant has it)."""
    if plant.generated is not None:
        return plant.generated.jacobians(x, u, plant.parameters, h)

    def f(z: _Sensitive) -> _Sensitive:
        xdot, fx, fu = evaluate(plant, z.x, u)
        if z.x_x is None or z.x_u is None:  # the initial state: ∂x/∂x₀ = I, ∂x/∂u = 0
            return _Sensitive(xdot, fx, fu)
        return _Sensitive(xdot, fx @ z.x_x, fx @ z.x_u + fu)

    step = rk4(f, _Sensitive(x, None, None), h)
    assert step.x_x is not None and step.x_u is not None
    return step.x, step.x_x, step.x_u


def linearize_along(
    plant: Plant, X: np.ndarray, U: np.ndarray, dx0: np.ndarray, dU: np.ndarray, h: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, r)`` of the deviation model ``δx⁺ = A δx + B δu + r`` about the rollout from
    ``X[0] + dx0`` under the inputs ``U + dU`` (N, nu), instead of about the reference ``X``
    (N + 1, nx): N linearizations, each at the rolled-out state."""
    if plant.generated is not None:
        return plant.generated.linearize_along(X, U, dx0, dU, plant.parameters, h)
    N = len(U)
    A = np.empty((N, X.shape[1], X.shape[1]))
    B = np.empty((N, X.shape[1], U.shape[1]))
    r = np.empty((N, X.shape[1]))
    dx = dx0
    for i in range(N):
        x_next, A[i], B[i] = rk4_step_jacobians(plant, X[i] + dx, U[i] + dU[i], h)
        r[i] = state_difference(x_next, X[i + 1]) - A[i] @ dx - B[i] @ dU[i]
        dx = state_difference(x_next, X[i + 1])
    return A, B, r


class ReferenceLinearization:
    """The deviation model ``δx⁺ = A δx + B δu + r`` of every sample ``j < K`` of a reference
    ``X, U`` (K + 1, nx), (K + 1, nu) about it, each linearized once, when a horizon first
    needs it."""

    def __init__(self, plant: Plant, X: np.ndarray, U: np.ndarray, h: float) -> None:
        self.plant, self.X, self.U, self.h = plant, X, U, h
        K, nx, nu = len(X) - 1, X.shape[1], U.shape[1]
        self._A, self._B, self._r = np.empty((K, nx, nx)), np.empty((K, nx, nu)), np.empty((K, nx))
        self._done = np.zeros(K, dtype=bool)

    def stale(self) -> None:
        """The plant changed (a payload): linearize again as the horizons need."""
        self._done[:] = False

    def window(self, k: int, N: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, r)`` of samples ``k … k + N − 1`` (views, (N, …) each)."""
        for j in np.flatnonzero(~self._done[k : k + N]) + k:
            x_next, self._A[j], self._B[j] = rk4_step_jacobians(
                self.plant, self.X[j], self.U[j], self.h
            )
            self._r[j] = state_difference(x_next, self.X[j + 1])
            self._done[j] = True
        return self._A[k : k + N], self._B[k : k + N], self._r[k : k + N]

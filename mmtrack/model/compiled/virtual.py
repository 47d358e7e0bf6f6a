"""The same functions evaluated by CasADi's virtual machine: the fallback without a compiler.

The loops mirror ``driver.c`` operation for operation (its sums in their order, libm's
trigonometry), and CasADi's virtual machine evaluates the generated expressions in the
order the C does (compiled without contracting into fused multiply-adds), so the numbers
equal the compiled library's bit for bit (tested); only slower
(measured: a plant period 1.8 ms against 0.05 ms, a step's Jacobians 0.45 against 0.04 ms).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from mmtrack.model.compiled.functions import library_functions
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout


def _array(value: ca.DM) -> np.ndarray:
    return np.asarray(value, dtype=float)


class VirtualDynamics:
    """:class:`~mmtrack.model.compiled.library.CompiledDynamics`'s interface, in CasADi's VM."""

    def __init__(self, robot: RobotModel) -> None:
        self._f, self._step, self._step_jac = library_functions(robot)
        L = StateLayout(robot.n_arm)
        self.nx, self.nu = L.nx, L.nu

    def derivative(self, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        """``ẋ = f(x, u)``."""
        return _array(self._f(x, u, p)).ravel()

    def advance(
        self, x: np.ndarray, u: np.ndarray, p: np.ndarray, h: float, steps: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``steps`` RK4 steps under ``u`` held: final state, states and rates (steps, nx)."""
        states, rates = np.empty((steps, self.nx)), np.empty((steps, self.nx))
        x = np.asarray(x, dtype=float)
        for i in range(steps):
            states[i] = x
            x_next, xdot = self._step(x, u, p, h)
            rates[i], x = _array(xdot).ravel(), _array(x_next).ravel()
        return x, states, rates

    def jacobians(
        self, x: np.ndarray, u: np.ndarray, p: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One RK4 step and its exact Jacobians ``(x⁺, A, B)``."""
        x_next, A_T, B_T = self._step_jac(x, u, p, h)
        return _array(x_next).ravel(), _array(A_T).T.copy(), _array(B_T).T.copy()

    def linearize_along(
        self, X: np.ndarray, U: np.ndarray, dx0: np.ndarray, dU: np.ndarray, p: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, r)`` about the rollout from ``X[0] + dx0`` under ``U + dU``."""
        N = len(U)
        A, B, r = (
            np.empty((N, self.nx, self.nx)),
            np.empty((N, self.nx, self.nu)),
            np.empty((N, self.nx)),
        )
        dx = np.asarray(dx0, dtype=float)
        for i in range(N):
            x_next, A[i], B[i] = self.jacobians(X[i] + dx, U[i] + dU[i], p, h)
            d = x_next - X[i + 1]
            d[2] = math.atan2(math.sin(d[2]), math.cos(d[2]))  # libm, as the C
            # the C's sums, term by term from the left: a cumulative sum, not BLAS
            terms = np.concatenate((A[i] * dx, B[i] * dU[i]), axis=1)
            r[i] = d - np.cumsum(terms, axis=1)[:, -1]
            dx = d
        return A, B, r

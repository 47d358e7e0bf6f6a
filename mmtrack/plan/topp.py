"""The TOPP-RA problem of a plan (the only module that imports toppra): the path as toppra's
geometric path, every limit as one canonical linear constraint at the gridpoints, one solve.

Constraints along the path ``s`` (weighted chord length of the plan):

* first order (bounds on ``ṡ²``): arm joint velocities, base ``v`` and ``ω``,
  wheel speeds, tool speed relative to the arm base, and the slower bounds of
  the grasp/place windows;
* second order (``a(s) s̈ + b(s) ṡ² + c(s)`` bounded): arm joint accelerations,
  base ``v̇`` and ``ω̇``, and arm torques from the whole-body inverse dynamics
  with the base motion imposed (``a = M u``, ``b = RNEA(q, u, u') − g``,
  ``c = g``).
"""

from __future__ import annotations

import logging

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint

from mmtrack.errors import InfeasibleError
from mmtrack.model.limits import MotionSamples, WindowLimits, usage_series
from mmtrack.model.robot import RobotModel
from mmtrack.model.trajectory import Plan
from mmtrack.plan.path import PlanPath, path_rates
from mmtrack.plan.timing import Timing

logging.getLogger("toppra").setLevel(logging.ERROR)


class _PathAdapter(toppra.interpolator.AbstractGeometricPath):
    def __init__(self, path: PlanPath) -> None:
        self._path = path

    def __call__(self, path_positions, order=0):  # type: ignore[no-untyped-def]
        s = np.atleast_1d(path_positions)
        out = self._path(s, order)
        return out if np.ndim(path_positions) else out[0]

    @property
    def dof(self) -> int:
        return 3 + self._path.n_arm

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([0.0, self._path.length])


class _Precomputed(toppra.constraint.LinearConstraint):
    """Canonical linear constraint with coefficients computed by :class:`Coefficients`."""

    def __init__(self, a, b, c, g, xbound) -> None:  # type: ignore[no-untyped-def]
        super().__init__()
        self.identical = True
        # enforce at both ends of each segment: far less overshoot between gridpoints
        self.discretization_type = toppra.constraint.DiscretizationType.Interpolation
        self._a, self._b, self._c, self._xbound = a, b, c, xbound
        m = a.shape[1]
        self._F = np.vstack((np.eye(m), -np.eye(m)))
        self._g = np.concatenate((g, g))

    def compute_constraint_params(self, path, gridpoints):  # type: ignore[no-untyped-def]
        # the helper returns its two bound arguments in order, and toppra expects
        # (..., ubound, xbound): pass them in that order
        return toppra.constraint.canlinear_colloc_to_interpolate(
            self._a,
            self._b,
            self._c,
            self._F,
            self._g,
            None,
            self._xbound,
            gridpoints,
            identical=True,
        )


class Coefficients:
    """Constraint coefficients at the gridpoints, computed once per plan."""

    def __init__(
        self, robot: RobotModel, path: PlanPath, plan: Plan, s: np.ndarray, window: WindowLimits
    ) -> None:
        rates = path_rates(path, s)
        n = robot.n_arm
        rows = path.row_at(s)
        self.in_window = window_mask(plan, rows)
        # second order: arm acceleration (n), base v_dot, omega_dot, torques (n)
        a = np.zeros((s.size, 2 * n + 2))
        b = np.zeros_like(a)
        c = np.zeros_like(a)
        a[:, :n], b[:, :n] = rates.u[:, 3:], rates.du[:, 3:]
        a[:, n], b[:, n] = rates.u[:, 0], rates.du[:, 0]
        a[:, n + 1], b[:, n + 1] = rates.u[:, 2], rates.du[:, 2]
        # torques: tau = (M u) s_ddot + (RNEA(q, u, u') - g) s_dot^2 + g
        zero = np.zeros_like(rates.u)
        gravity = robot.arm.torques(rates.q, zero, zero)
        inertial = robot.arm.torques(rates.q, zero, rates.u)
        coupled = robot.arm.torques(rates.q, rates.u, rates.du)
        a[:, n + 2 :], b[:, n + 2 :], c[:, n + 2 :] = inertial - gravity, coupled - gravity, gravity
        # first order: the speed-limit usage of the motion at unit s-dot, from the one place
        # that knows every limit (the acceleration and torque entries are zero here)
        zeros = np.zeros_like(rates.u[:, 3:])
        unit = MotionSamples(
            v=rates.u[:, 0],
            omega=rates.u[:, 2],
            v_dot=np.zeros(s.size),
            omega_dot=np.zeros(s.size),
            qd=rates.u[:, 3:],
            tau=zeros,
            wheel_speed=np.column_stack(robot.wheel_speeds(rates.u[:, 0], rates.u[:, 2])),
            qdd=zeros,
            tool_speed=robot.arm.tool_speeds(rates.q, rates.u[:, 3:]),
            in_window=self.in_window,
        )
        series = usage_series(robot.limits, robot.joint_names, unit, window)
        worst = np.max(np.vstack(list(series.values())), axis=0)
        lim = robot.limits
        self.x_max = 1.0 / np.maximum(worst, 1e-12) ** 2
        self.a, self.b, self.c = a, b, c
        self.g = np.concatenate(
            (robot.qdd_max, [lim.base_v_dot, lim.base_omega_dot], robot.tau_max)
        )
        self.names = (
            [f"joint_acceleration:{j}" for j in robot.joint_names]
            + ["base_v_dot", "base_omega_dot"]
            + [f"joint_torque:{j}" for j in robot.joint_names]
        )

        # local shrink factors, lowered where the dense check finds overshoot
        self.row_scale = np.ones_like(a)
        self.x_scale = np.ones(s.size)

    def constraint(self) -> _Precomputed:
        """The constraint with the local shrink factors applied.

        ``(a u + b x + c) / σ ≤ g`` is ``a u + b x + c ≤ σ g``; velocity bounds
        enter as ``ṡ² ≤ σ_x x_max``.
        """
        xbound = np.column_stack((np.zeros_like(self.x_max), self.x_scale * self.x_max))
        r = self.row_scale
        return _Precomputed(self.a / r, self.b / r, self.c / r, self.g, xbound)

    def shrink(self, k: np.ndarray, name: str, factor: float) -> None:
        """Lower limit ``name`` around gridpoints ``k`` by ``factor`` (< 1)."""
        near = np.unique(np.clip(np.concatenate([k - 1, k, k + 1, k + 2]), 0, self.x_max.size - 1))
        if name in self.names:
            self.row_scale[near, self.names.index(name)] *= factor
        else:
            self.x_scale[near] *= factor**2

    def diagnose(self, k: int) -> str:
        """Name the constraint that makes gridpoint ``k`` infeasible even at rest."""
        g = self.g * self.row_scale[k]
        lo, hi = -np.inf, np.inf
        for j, name in enumerate(self.names):
            a, c = self.a[k, j], self.c[k, j]
            if abs(a) < 1e-12:
                if abs(c) > g[j]:
                    return f"{name} (needs {abs(c):.1f} at rest, limit {g[j]:.1f})"
                continue
            bounds = sorted(((-g[j] - c) / a, (g[j] - c) / a))
            lo, hi = max(lo, bounds[0]), min(hi, bounds[1])
            if lo > hi:
                return f"{name} together with the other acceleration/torque limits"
        return "the acceleration and torque limits along this stretch (path too sharp)"


def window_mask(plan: Plan, rows: np.ndarray) -> np.ndarray:
    mask = np.zeros(rows.size, dtype=bool)
    for window in (plan.grasp_window, plan.place_window):
        if window is not None:
            mask |= (rows >= window[0]) & (rows <= window[1])
    return mask


def solve(path: PlanPath, coeffs: Coefficients, grid: np.ndarray, plan: Plan) -> Timing:
    instance = toppra.algorithm.TOPPRA(
        [coeffs.constraint()],
        _PathAdapter(path),
        gridpoints=grid,
        parametrizer="ParametrizeConstAccel",
    )
    _sdd, sd, _, K = instance.compute_parameterization(0.0, 0.0, return_data=True)
    if sd is None:
        bad = np.flatnonzero(np.isnan(K).any(axis=1) | (K[:, 0] > K[:, 1] + 1e-9))
        k = int(bad[-1]) if bad.size else 0
        row = int(path.row_at(grid[k : k + 1])[0])
        when = f", plan time {plan.t[row]:.2f} s" if plan.t is not None else ""
        raise InfeasibleError(
            f"{plan.where(row)}: retiming infeasible near here{when} "
            f"(s = {grid[k]:.3f} of {path.length:.3f}): {coeffs.diagnose(k)}"
        )
    return Timing(grid, np.maximum(sd, 0.0))

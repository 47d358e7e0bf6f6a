"""The LTV-MPC solver: the tracking problem linearized, condensed with parametrized inputs,
one small dense QP per step.

The deviation from the reference over ``N`` control periods is predicted with the RK4
discretization of the model linearized along the reference (default: each reference
sample is linearized once, when it first enters the horizon, so a step costs one
linearization; tracking errors are small, so the reference is an accurate expansion
point) or along its own previous prediction (more accurate far from the reference, ``N``
linearizations per step). The input correction is ``δU = Φ θ`` with ``p`` basis functions
per channel, in acceleration coordinates (:func:`mmtrack.control.tables.input_map`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mmtrack.control.basis import input_basis, scalar_basis
from mmtrack.control.condense import SLACKS, LTVProblem
from mmtrack.control.condense_compiled import condenser
from mmtrack.control.config import MPCConfig
from mmtrack.control.input_bounds import InputBoundScreen
from mmtrack.control.input_rate import InputRateRows, input_rate_rows
from mmtrack.control.linearize import ReferenceLinearization, linearize_along
from mmtrack.control.problem import TrackingProblem
from mmtrack.control.qp import QPSolver
from mmtrack.control.solvers.base import FirstStage, Solution
from mmtrack.control.tables import input_cost, input_map
from mmtrack.model.state import state_difference
from mmtrack.sim.plant import Plant


class LTVQPSolver:
    """Condensed LTV QP on the controller's ``model`` (options: ``config``, the ``mpc:``
    section; ``basis = "identity"`` with ``basis_size = horizon`` is the ordinary,
    unparametrized LTV-MPC)."""

    def __init__(self, model: Plant, config: MPCConfig) -> None:
        self.model, self.config = model, config
        p = config.horizon if config.basis == "identity" else config.basis_size
        tracking = _Basis(config, model.layout.nu, p, config.knot_growth)
        avoiding = tracking
        if config.avoid_basis_size is not None:  # knots evenly spread (the hat basis)
            avoiding = _Basis(config, model.layout.nu, config.avoid_basis_size, 1.0)
        self.bases = {False: tracking, True: avoiding}  # by whether the horizon avoids an obstacle
        self.qp = QPSolver(config.solver)
        self.condense = condenser()  # compiled, or numpy (MMTRACK_BACKEND)
        self.name = "ltv_mpc" if config.basis != "identity" else "ltv_mpc_full"

    def reset(self, problem: TrackingProblem) -> None:
        L, N = self.model.layout, problem.horizon
        self.along = ReferenceLinearization(self.model, problem.X, problem.U, problem.dt)
        self.S = np.array([input_map(problem.robot, L, x) for x in problem.X])
        self.input_cost = input_cost(self.S, problem.R, problem.R_rate)
        for basis in set(self.bases.values()):  # one basis when not switching
            basis.rate = input_rate_rows(problem, basis.scalar, self.config, self.S)
        self.bounds = InputBoundScreen(problem.U, problem.u_max, self.config.constraint_screen, N)
        self._dX = np.zeros((N, L.nx))  # last predicted deviations
        self._dU = np.zeros((N, L.nu))  # last planned input deviations

    def model_changed(self) -> None:
        """The linearizations along the reference are stale."""
        self.along.stale()

    def follow(self, du: np.ndarray) -> None:
        self._dU[0] += du

    def _horizon_model(
        self, problem: TrackingProblem, k: int, dx0: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, r)`` of the horizon from ``k``: about the prediction where configured
        (and the rollout stays finite), else about the reference (cached)."""
        cfg, N = self.config, problem.horizon
        if cfg.linearize_about == "prediction" or (
            cfg.avoid_about_prediction and problem.avoiding(k)
        ):
            model = _about_prediction(self.model, problem, k, dx0, self._dU)
            if model is not None:
                return model
        return self.along.window(k, N)

    def _qp_problem(
        self,
        problem: TrackingProblem,
        k: int,
        dx0: np.ndarray,
        u_prev: np.ndarray,
        model: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> LTVProblem:
        """The horizon from ``k`` as an :class:`LTVProblem` in the basis coefficients."""
        cfg, L, N = self.config, self.model.layout, problem.horizon
        A, B, r = model
        shifted = np.vstack((self._dX[1:], self._dX[-1:]))  # last prediction, one stage on
        state_rows, state_lb, state_ub = problem.state_rows(k, shifted)
        tool_stage, tool_coeff, tool_lower = problem.tool_rows(k, shifted)
        U = problem.U[k : k + N]
        j = max(k - 1, 0)
        du_prev = u_prev - problem.U[j]  # the last applied input's deviation
        basis = self.bases[problem.avoiding(k)]
        ntheta = basis.Phi.shape[1]
        Phi = np.matmul(self.S[k : k + N], basis.Phi.reshape(N, L.nu, ntheta)).reshape(-1, ntheta)
        qp_problem = LTVProblem(
            A=A,
            B=B,
            r=r,
            Q=problem.Q[k + 1 : k + N + 1],
            R=problem.R,
            R_rate=problem.R_rate,
            w=problem.w,
            Phi=Phi,
            dx0=dx0,
            du_prev=du_prev,
            du_lb=-problem.u_max - U,
            du_ub=problem.u_max - U,
            state_rows=state_rows,
            state_lb=state_lb,
            state_ub=state_ub,
            slack_weight=cfg.slack_weight,
            slack_linear=cfg.slack_linear,
            x_target=problem.target_window(k),
            tool_stage=tool_stage,
            tool_coeff=tool_coeff,
            tool_lower=tool_lower,
            rate=None if basis.rate is None else basis.rate.rows(k, du_prev),
            Q_factor=None if problem.Q_factor is None else problem.Q_factor[k + 1 : k + N + 1],
            input_map=self.S[k : k + N],
            scalar=basis.scalar,
            input_cost=self.input_cost[k : k + N],
        )
        if problem.obstacles:
            stage, coeff, lower = problem.clearance_rows(k, shifted)
            qp_problem = dataclasses.replace(
                qp_problem, lin_stage=stage, lin_coeff=coeff, lin_lower=lower
            )
        return qp_problem

    def solve(
        self,
        problem: TrackingProblem,
        k: int,
        x: np.ndarray,
        u_prev: np.ndarray,
        disturbance: np.ndarray,
    ) -> Solution:
        N, nu = problem.horizon, self.model.layout.nu
        dx0 = state_difference(x, problem.X[k])
        A, B, r = self._horizon_model(problem, k, dx0)
        r = r + disturbance
        qp_problem = self._qp_problem(problem, k, dx0, u_prev, (A, B, r))
        condensed = self.condense(qp_problem)
        planned = problem.U[k : k + N] + np.vstack((self._dU[1:], self._dU[-1:]))
        result, du = self.bounds.solve(self.qp, qp_problem, condensed, planned, k)
        dX: np.ndarray | None = None
        if du is not None:
            dX = condensed.prediction.psi + condensed.prediction.Psi @ result.z[:-SLACKS]
            self._dU = du.reshape(N, nu)
            self._dX, dx1 = dX, dX[0]
        else:
            self._dU = np.vstack((self._dU[1:], np.zeros((1, nu))))  # shifted previous plan
            dx1 = A[0] @ dx0 + B[0] @ self._dU[0] + r[0]
        first = FirstStage(dx0, problem.X[k + 1], dx1, B[0])
        return Solution(
            problem.U[k] + self._dU[0],
            first.x_next(),
            dX,
            qp_problem.clearance,
            result.seconds,
            result.iterations,
            result.status,
            result.ok,
            first,
        )


class _Basis:
    """The input basis ``Φ`` (N nu, p nu) of ``p`` functions per channel (knot spacing growth
    ``growth`` for the hat basis), its one-channel ``scalar`` (N, p) and its rate rows
    (built per reference)."""

    def __init__(self, config: MPCConfig, nu: int, p: int, growth: float) -> None:
        N, pole = config.horizon, config.laguerre_pole
        self.scalar = scalar_basis(config.basis, N, p, pole, growth)
        self.Phi = input_basis(config.basis, N, p, nu, pole, growth)
        self.rate: InputRateRows | None = None


def _about_prediction(
    model: Plant, problem: TrackingProblem, k: int, dx0: np.ndarray, dU: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``(A, B, r)`` of the horizon from ``k`` about the rollout of the last plan ``dU``
    (one stage on) from ``dx0``; None where the rollout leaves the model's domain."""
    N = problem.horizon
    try:
        with np.errstate(all="ignore"):
            A, B, r = linearize_along(
                model,
                problem.X[k : k + N + 1],
                problem.U[k : k + N],
                dx0,
                np.vstack((dU[1:], dU[-1:])),
                problem.dt,
            )
    except np.linalg.LinAlgError:
        return None
    finite = np.isfinite(A).all() and np.isfinite(B).all() and np.isfinite(r).all()
    return (A, B, r) if finite else None

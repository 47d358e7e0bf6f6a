"""Nonlinear MPC by multiple shooting on the plant's model: what the LTV-MPC is measured against.

The tracking problem (:class:`mmtrack.control.problem.TrackingProblem`) with the
linearized prediction replaced by the nonlinear model: decision variables
``X_1 … X_N`` (states), ``U_0 … U_{N−1}`` (inputs, one per stage, no input
basis) and the two slacks of the soft constraints, subject to

    X_{i+1} = F(X_i, U_i) + d,   X_0 = x̂ (the measured state),

``F`` one RK4 step of one control period of ``ẋ = f(x, u)`` with ``q̈`` from the
CasADi articulated-body algorithm (:mod:`mmtrack.control.casadi_dynamics`) and ``d``
the same offset-free disturbance estimate. Stage costs, weights ``w_i``, input bounds
(hard), soft state bounds (one exact-penalty slack), the end-effector target shift and
the linearized obstacle-clearance rows (second slack, at most
``mpc.clearance_rows_per_stage`` per stage, the closest kept) are those of the LTV-MPC, so
the comparison isolates the prediction model and the input parametrization. The
cost on ``δx = X − X_ref`` uses the same end-effector weight ``CᵀWC`` (Gauss–Newton
form about the reference). Solved by IPOPT (exact Hessian) or CasADi's
``sqpmethod`` with a QP solver, warm-started with the previous solution shifted by
one stage (primal and dual).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from mmtrack.control.casadi_dynamics import CasadiArmDynamics
from mmtrack.control.config import MPCConfig
from mmtrack.control.problem import TrackingProblem
from mmtrack.control.qp import quiet_stdout
from mmtrack.control.solvers.base import Solution
from mmtrack.errors import SolverError
from mmtrack.model.state import state_difference
from mmtrack.sim.plant import Plant, rk4

NLP_SOLVERS = ("ipopt", "sqpmethod")
# statuses that mean converged although the solver does not flag success
CONVERGED = ("Solved_To_Acceptable_Level", "Search_Direction_Becomes_Too_Small")


@dataclass(frozen=True)
class NMPCConfig:
    """NMPC solver options (the problem itself is configured under ``mpc:``).

    Attributes
    ----------
    solver : ``ipopt`` (interior point) or ``sqpmethod`` (SQP with a QP solver)
    hessian : ``exact`` (Lagrangian Hessian, second derivatives of the dynamics) or
        ``gauss_newton`` (the cost's Hessian only: exact for the quadratic cost, drops the
        dynamics' curvature; cheap and positive semi-definite)
    qp_solver : QP solver of ``sqpmethod`` (a CasADi conic plugin: daqp, qrqp, osqp, …)
    max_iterations : NLP iterations per control step
    tolerance : NLP convergence tolerance
    """

    solver: str = "ipopt"
    hessian: str = "exact"
    qp_solver: str = "daqp"
    max_iterations: int = 50
    tolerance: float = 1e-6

    def __post_init__(self) -> None:
        if self.solver not in NLP_SOLVERS:
            raise ValueError(f"nmpc.solver must be one of {', '.join(NLP_SOLVERS)}")
        if self.hessian not in ("exact", "gauss_newton"):
            raise ValueError("nmpc.hessian must be 'exact' or 'gauss_newton'")
        if self.max_iterations < 1 or self.tolerance <= 0:
            raise ValueError("nmpc.max_iterations must be >= 1 and nmpc.tolerance > 0")


class NMPCSolver:
    """Multiple-shooting NMPC of the tracking problem on the controller's ``model``.

    Parameters
    ----------
    model
        The controller's model (its payload is in the NLP; rebuilt when it changes).
    config
        The MPC problem options (horizon, weights, margins); the input basis is ignored.
    nmpc
        Solver options.
    """

    def __init__(self, model: Plant, config: MPCConfig, nmpc: NMPCConfig | None = None) -> None:
        self.model, self.config = model, config
        self.nmpc = nmpc or NMPCConfig()
        self.name = "nmpc_ipopt" if self.nmpc.solver == "ipopt" else "nmpc_sqp"
        if self.nmpc.hessian == "gauss_newton":
            self.name += "_gn"
        self._solver: ca.Function | None = None
        self._built_for: tuple[float, tuple[float, float]] | None = None  # dt, payload
        self._problem: TrackingProblem | None = None

    def reset(self, problem: TrackingProblem) -> None:
        self._problem = problem
        self._build(problem)
        L = self.model.layout
        self._started = False
        self._lam_x0: np.ndarray | None = None
        self._lam_g0: np.ndarray | None = None
        self._solution = np.zeros((problem.horizon + 1, L.nx)), np.zeros((problem.horizon, L.nu))

    def model_changed(self) -> None:
        """The model carries another payload: the NLP is formulated anew."""
        assert self._problem is not None
        self._build(self._problem)

    def follow(self, du: np.ndarray) -> None:
        """Nothing to do: the next solve warm-starts from its own solution."""

    # -- the nonlinear program ---------------------------------------------
    def _discrete_model(self, dt: float) -> ca.Function:
        """``F(x, u)``: one RK4 step of one control period (the LTV-MPC's discretization)."""
        L = self.model.layout
        arm = CasadiArmDynamics(self.model.robot, self.model.pinocchio_model)
        x, u = ca.SX.sym("x", L.nx), ca.SX.sym("u", L.nu)

        def f(x: ca.SX) -> ca.SX:
            theta, v, omega = x[2], x[3], x[4]
            q, qd = x[L.q], x[L.qd]
            qdd = arm.forward(q, qd, ca.vertcat(v, omega, u[0], u[1]), u[L.tau])
            return ca.vertcat(v * ca.cos(theta), v * ca.sin(theta), omega, u[0], u[1], qd, qdd)

        return ca.Function("F", [x, u], [rk4(f, x, dt)])

    def _build(self, problem: TrackingProblem) -> None:
        """Formulate the NLP once per (period, payload); parameters carry the tables."""
        key = (problem.dt, self.model.payload)
        if self._built_for == key:
            return
        L, N = self.model.layout, problem.horizon
        rows = self.config.clearance_rows_per_stage
        X1 = ca.SX.sym("X", L.nx, N)  # X_1 … X_N; X_0 is the measured state (a parameter)
        U = ca.SX.sym("U", L.nu, N)
        eps = ca.SX.sym("eps", 2)  # slacks: state bounds, clearance
        p = _Parameters(L.nx, L.nu, N, rows)
        J, g = self._objective_and_constraints(problem, X1, U, eps, p)
        w = ca.vertcat(ca.vec(X1), ca.vec(U), eps)
        nlp = {"x": w, "p": p.vector, "f": J, "g": ca.vertcat(*g)}
        opts = self._solver_options()
        if self.nmpc.hessian == "gauss_newton":
            opts["hess_lag"] = self._gauss_newton_hessian(w, p.vector, J, g)
        try:
            self._solver = ca.nlpsol("nmpc", self.nmpc.solver, nlp, opts)
        except RuntimeError as exc:
            raise SolverError(f"cannot build the NMPC ({self.nmpc.solver}): {exc}") from exc
        u_max, nx = problem.u_max, L.nx
        self._lbw = np.concatenate((np.full(nx * N, -np.inf), np.tile(-u_max, N), np.zeros(2)))
        self._ubw = np.concatenate((np.full(nx * N, np.inf), np.tile(u_max, N), [np.inf] * 2))
        self._built_for = key

    def _objective_and_constraints(
        self, problem: TrackingProblem, X1: ca.SX, U: ca.SX, eps: ca.SX, p: _Parameters
    ) -> tuple[ca.SX, list[ca.SX]]:
        """The stage costs and the shooting, state-bound and clearance constraints (their
        bounds in ``self._lbg``, ``self._ubg``)."""
        cfg, nx, N, rows = self.config, self.model.layout.nx, problem.horizon, p.rows
        F = self._discrete_model(problem.dt)
        R, R_rate, b = ca.DM(problem.R), ca.DM(problem.R_rate), problem.bounded
        J = ca.SX(0)
        X = ca.horzcat(p.x0, X1)
        g: list[ca.SX] = []
        lbg: list[np.ndarray] = []
        ubg: list[np.ndarray] = []
        du_last = p.du_prev
        for i in range(N):
            dx = X[:, i + 1] - p.Xr[:, i + 1]
            e = dx - p.target[:, i]
            du = U[:, i] - p.Ur[:, i]
            rate = du - du_last
            Q = ca.reshape(p.Q[:, i], nx, nx)
            J += problem.w[i] * (e.T @ Q @ e + du.T @ R @ du + rate.T @ R_rate @ rate)
            du_last = du
            g.append(X[:, i + 1] - F(X[:, i], U[:, i]) - p.d)
            lbg.append(np.zeros(nx))
            ubg.append(np.zeros(nx))
            g += [X[b, i + 1] - eps[0], X[b, i + 1] + eps[0]]
            lbg += [np.full(b.size, -np.inf), problem.x_lo]
            ubg += [problem.x_hi, np.full(b.size, np.inf)]
            # clearance rows: coefficient · δx_{i+1} + ε ≥ lower (padding rows: 0 ≥ −1)
            g.append(ca.reshape(p.Cc[:, i], rows, nx) @ dx + eps[1] - p.Cl[:, i])
            lbg.append(np.zeros(rows))
            ubg.append(np.full(rows, np.inf))
        J += cfg.slack_weight * ca.sumsqr(eps) + cfg.slack_linear * ca.sum1(eps)
        self._lbg, self._ubg = np.concatenate(lbg), np.concatenate(ubg)
        return J, g

    def _gauss_newton_hessian(self, w: ca.SX, p: ca.SX, J: ca.SX, g: list[ca.SX]) -> ca.Function:
        """``σ ∇²J``: the Lagrangian Hessian without the constraints' curvature."""
        lam_f = ca.SX.sym("lam_f")
        lam_g = ca.SX.sym("lam_g", sum(gi.numel() for gi in g))
        H = lam_f * ca.hessian(J, w)[0]
        if self.nmpc.solver == "ipopt":  # IPOPT takes the upper triangle
            return ca.Function(
                "nlp_hess_l",
                [w, p, lam_f, lam_g],
                [ca.triu(H)],
                ["x", "p", "lam_f", "lam_g"],
                ["triu_hess_gamma_x_x"],
            )
        return ca.Function(
            "nlp_hess_l",
            [w, p, lam_f, lam_g],
            [H],
            ["x", "p", "lam_f", "lam_g"],
            ["hess_gamma_x_x"],
        )

    def _solver_options(self) -> dict:
        n = self.nmpc
        if n.solver == "ipopt":
            return {
                "print_time": False,
                "ipopt": {
                    "print_level": 0,
                    "sb": "yes",
                    "max_iter": n.max_iterations,
                    "tol": n.tolerance,
                    "warm_start_init_point": "yes",
                    "warm_start_bound_push": 1e-6,
                    "warm_start_mult_bound_push": 1e-6,
                    "mu_init": 1e-7,  # warm-started: start close to the central path
                },
            }
        return {
            "print_time": False,
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "max_iter": n.max_iterations,
            "tol_pr": n.tolerance,
            "tol_du": n.tolerance,
            "qpsol": n.qp_solver,
            "qpsol_options": {"error_on_fail": False, "print_iter": False, "print_header": False}
            if n.qp_solver == "qrqp"
            else {"error_on_fail": False},
            "error_on_fail": False,
        }

    # -- the step ----------------------------------------------------------
    def _clearance_parameters(
        self, problem: TrackingProblem, k: int, dX: np.ndarray
    ) -> tuple[np.ndarray, ...]:
        """Clearance rows about the previous prediction, the closest ``rows`` per stage.

        Returns the kept ``(stage, coefficient, lower)`` and the padded parameter blocks."""
        N, nx, rows = problem.horizon, self.model.layout.nx, self.config.clearance_rows_per_stage
        Cc, Cl = np.zeros((N, rows, nx)), np.full((N, rows), -1.0)
        if not problem.obstacles:
            return np.zeros(0, dtype=int), np.zeros((0, nx)), np.zeros(0), Cc, Cl
        stage, coeff, lower = problem.clearance_rows(k, dX)
        slot = np.arange(stage.size) - np.searchsorted(stage, stage)  # rank within its stage
        Cc[stage, slot], Cl[stage, slot] = coeff, lower
        return stage, coeff, lower, Cc, Cl

    @staticmethod
    def _shift(values: np.ndarray, block: int, tail: int = 0) -> np.ndarray:
        """``values`` laid out as stage blocks of ``block`` entries then ``tail`` entries,
        with the stage blocks moved one stage earlier (the last one repeated)."""
        out = values.copy()
        stages = values[: len(values) - tail].reshape(-1, block)
        out[: len(values) - tail] = np.vstack((stages[1:], stages[-1:])).ravel()
        return out

    def _guess(self, problem: TrackingProblem, k: int, x0: np.ndarray) -> tuple[np.ndarray, ...]:
        """The previous solution one stage on (the reference on the first step), from ``x0``."""
        N = problem.horizon
        X_prev, U_prev = self._solution
        if not self._started:
            X_guess, U_guess = problem.X[k : k + N + 1].copy(), problem.U[k : k + N].copy()
        else:
            X_guess = np.vstack((X_prev[1:], X_prev[-1:]))
            U_guess = np.vstack((U_prev[1:], U_prev[-1:]))
        X_guess[0] = x0
        return X_guess, U_guess

    def _warm_start(self) -> dict[str, np.ndarray]:
        """The previous multipliers shifted by one stage."""
        if self._lam_x0 is None or self._lam_g0 is None:
            return {}
        nx, nu, N = self.model.layout.nx, self.model.layout.nu, self.config.horizon
        assert self._problem is not None
        block = nx + 2 * self._problem.bounded.size + self.config.clearance_rows_per_stage
        lam_x0 = np.concatenate(
            (
                self._shift(self._lam_x0[: nx * N], nx),
                self._shift(self._lam_x0[nx * N :], nu, tail=2),
            )
        )
        return {"lam_x0": lam_x0, "lam_g0": self._shift(self._lam_g0, block)}

    def solve(
        self,
        problem: TrackingProblem,
        k: int,
        x: np.ndarray,
        u_prev: np.ndarray,
        disturbance: np.ndarray,
    ) -> Solution:
        L, N = self.model.layout, problem.horizon
        nx, nu = L.nx, L.nu
        x0 = problem.X[k] + state_difference(x, problem.X[k])
        Xr, Ur = problem.X[k : k + N + 1], problem.U[k : k + N]
        X_guess, U_guess = self._guess(problem, k, x0)
        stage, coeff, lower, Cc, Cl = self._clearance_parameters(problem, k, X_guess[1:] - Xr[1:])
        target = problem.target_window(k)
        p = np.concatenate(
            (
                x0,
                Xr.ravel(),
                Ur.ravel(),
                (np.zeros((N, nx)) if target is None else target).ravel(),
                problem.Q[k + 1 : k + N + 1].reshape(N, -1).ravel(),
                disturbance,
                u_prev - problem.U[max(k - 1, 0)],
                Cc.transpose(0, 2, 1).ravel(),
                Cl.ravel(),
            )
        )
        w0 = np.concatenate((X_guess[1:].ravel(), U_guess.ravel(), np.zeros(2)))
        args = {"x0": w0, "p": p, "lbx": self._lbw, "ubx": self._ubw}
        args |= {"lbg": self._lbg, "ubg": self._ubg} | self._warm_start()
        assert self._solver is not None
        tic = time.perf_counter()
        with quiet_stdout():
            try:
                sol = self._solver(**args)
            except RuntimeError as exc:
                raise SolverError(f"NMPC solver failed: {exc}") from exc
        seconds = time.perf_counter() - tic
        stats = self._solver.stats()
        status = str(stats["return_status"])
        ok = bool(stats["success"]) or status in CONVERGED
        z = np.asarray(sol["x"]).ravel()
        if ok and np.isfinite(z).all():
            X_sol = np.vstack((x0, z[: nx * N].reshape(N, nx)))
            U_sol = z[nx * N : nx * N + nu * N].reshape(N, nu)
            self._lam_x0 = np.asarray(sol["lam_x"]).ravel()
            self._lam_g0 = np.asarray(sol["lam_g"]).ravel()
        else:  # keep the shifted previous plan (counted as a failure)
            ok = False
            X_sol, U_sol = X_guess, U_guess
        self._started = True
        self._solution = X_sol, U_sol
        dX = X_sol[1:] - Xr[1:] if ok else None
        iterations = int(stats.get("iter_count", 0))
        return Solution(
            U_sol[0], X_sol[1], dX, (stage, coeff, lower), seconds, iterations, status, ok
        )


class _Parameters:
    """The NLP's parameters: measured state, reference window, tables, disturbance, rows."""

    def __init__(self, nx: int, nu: int, N: int, rows: int) -> None:
        self.rows = rows
        self.x0 = ca.SX.sym("x0", nx)
        self.Xr = ca.SX.sym("Xr", nx, N + 1)
        self.Ur = ca.SX.sym("Ur", nu, N)
        self.target = ca.SX.sym("target", nx, N)
        self.Q = ca.SX.sym("Q", nx * nx, N)
        self.d = ca.SX.sym("d", nx)
        self.du_prev = ca.SX.sym("du_prev", nu)
        self.Cc = ca.SX.sym("Cc", nx * rows, N)
        self.Cl = ca.SX.sym("Cl", rows, N)
        self.vector = ca.vertcat(
            self.x0,
            ca.vec(self.Xr),
            ca.vec(self.Ur),
            ca.vec(self.target),
            ca.vec(self.Q),
            self.d,
            self.du_prev,
            ca.vec(self.Cc),
            ca.vec(self.Cl),
        )

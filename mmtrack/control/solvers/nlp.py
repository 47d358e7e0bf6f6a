"""The multiple-shooting NLP of a tracking problem, for the NMPC solver.

Decision variables ``X_1 … X_N`` (states), ``U_0 … U_{N−1}`` (inputs) and the three slacks
of the soft constraints; the measured state, the reference window, the stage weights, the
disturbance, the clearance rows and the tool-speed rows are parameters, so the NLP is formulated once per
(control period, payload in the model) and solved every step.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from mmtrack.control.config import MPCConfig, NMPCConfig
from mmtrack.control.problem import TrackingProblem
from mmtrack.errors import SolverError
from mmtrack.interrupts import reraise_pending, responsive
from mmtrack.model.symbolic import CasadiArmDynamics
from mmtrack.sim.plant import Plant, rk4

SLACKS = 3  # state bounds, clearance rows, tool-speed row


def discrete_model(model: Plant, dt: float) -> ca.Function:
    """``F(x, u)``: one RK4 step of one control period of ``model`` (the LTV-MPC's
    discretization) in CasADi SX."""
    L = model.layout
    arm = CasadiArmDynamics(model.robot, model.pinocchio_model)
    x, u = ca.SX.sym("x", L.nx), ca.SX.sym("u", L.nu)

    def f(x: ca.SX) -> ca.SX:
        theta, v, omega = x[2], x[3], x[4]
        q, qd = x[L.q], x[L.qd]
        qdd = arm.forward(q, qd, ca.vertcat(v, omega, u[0], u[1]), u[L.tau])
        return ca.vertcat(v * ca.cos(theta), v * ca.sin(theta), omega, u[0], u[1], qd, qdd)

    return ca.Function("F", [x, u], [rk4(f, x, dt)])


class TrackingNLP:
    """The NLP of the tracking problem on ``model`` (its payload included), and the CasADi
    solver ``options`` name; ``solver``, ``lbw``, ``ubw``, ``lbg``, ``ubg`` once built."""

    def __init__(self, model: Plant, config: MPCConfig, options: NMPCConfig) -> None:
        self.model, self.config, self.nmpc = model, config, options
        self.solver: ca.Function | None = None
        self._built_for: tuple[float, tuple[float, float]] | None = None  # dt, payload

    def build(self, problem: TrackingProblem) -> None:
        """Formulate the NLP once per (period, payload); parameters carry the tables."""
        key = (problem.dt, self.model.payload)
        if self._built_for == key:
            return
        L, N = self.model.layout, problem.horizon
        rows = self.config.clearance_rows_per_stage
        X1 = ca.SX.sym("X", L.nx, N)  # X_1 … X_N; X_0 is the measured state (a parameter)
        U = ca.SX.sym("U", L.nu, N)
        eps = ca.SX.sym("eps", SLACKS)  # slacks: state bounds, clearance, tool speed
        p = NLPParameters(L.nx, L.nu, N, rows)
        J, g = self._objective_and_constraints(problem, X1, U, eps, p)
        w = ca.vertcat(ca.vec(X1), ca.vec(U), eps)
        nlp = {"x": w, "p": p.vector, "f": J, "g": ca.vertcat(*g)}
        opts = self._solver_options()
        if self.nmpc.hessian == "gauss_newton":
            opts["hess_lag"] = self._gauss_newton_hessian(w, p.vector, J, g)
        try:
            self.solver = responsive(lambda: ca.nlpsol("nmpc", self.nmpc.solver, nlp, opts))
        except RuntimeError as exc:
            reraise_pending()
            raise SolverError(f"cannot build the NMPC ({self.nmpc.solver}): {exc}") from exc
        u_max, nx = problem.u_max, L.nx
        self.lbw = np.concatenate((np.full(nx * N, -np.inf), np.tile(-u_max, N), np.zeros(SLACKS)))
        self.ubw = np.concatenate((np.full(nx * N, np.inf), np.tile(u_max, N), [np.inf] * SLACKS))
        self._built_for = key

    def _objective_and_constraints(
        self, problem: TrackingProblem, X1: ca.SX, U: ca.SX, eps: ca.SX, p: NLPParameters
    ) -> tuple[ca.SX, list[ca.SX]]:
        """The stage costs and the shooting, state-bound, clearance and tool-speed
        constraints (their bounds in ``lbg``, ``ubg``)."""
        cfg, nx, N, rows = self.config, self.model.layout.nx, problem.horizon, p.rows
        F = discrete_model(self.model, problem.dt)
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
            # the tool-speed row (control/tool_speed.py), the same form (padding: 0 ≥ −1)
            g.append(p.Tc[:, i].T @ dx + eps[2] - p.Tl[i])
            lbg.append(np.zeros(1))
            ubg.append(np.full(1, np.inf))
        J += cfg.slack_weight * ca.sumsqr(eps) + cfg.slack_linear * ca.sum1(eps)
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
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

    def _solver_options(self) -> dict[str, Any]:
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


class NLPParameters:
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
        self.Tc = ca.SX.sym("Tc", nx, N)
        self.Tl = ca.SX.sym("Tl", N)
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
            ca.vec(self.Tc),
            self.Tl,
        )

"""Nonlinear MPC by multiple shooting on the plant's model: what the LTV-MPC is measured against.

The tracking problem (:class:`mmtrack.control.problem.TrackingProblem`) with the
linearized prediction replaced by the nonlinear model: decision variables
``X_1 … X_N`` (states), ``U_0 … U_{N−1}`` (inputs, one per stage, no input
basis) and the two slacks of the soft constraints, subject to

    X_{i+1} = F(X_i, U_i) + d,   X_0 = x̂ (the measured state),

``F`` one RK4 step of one control period of ``ẋ = f(x, u)`` with ``q̈`` from the
CasADi articulated-body algorithm (:mod:`mmtrack.model.symbolic`) and ``d``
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
from typing import Any

import casadi as ca
import numpy as np

from mmtrack.control.config import MPCConfig, NMPCConfig
from mmtrack.control.problem import TrackingProblem
from mmtrack.control.qp import quiet_stdout
from mmtrack.control.solvers.base import Solution
from mmtrack.control.solvers.nlp import SLACKS, TrackingNLP
from mmtrack.errors import SolverError
from mmtrack.interrupts import reraise_pending, responsive
from mmtrack.model.state import state_difference
from mmtrack.sim.plant import Plant

# statuses that mean converged although the solver does not flag success
CONVERGED = ("Solved_To_Acceptable_Level", "Search_Direction_Becomes_Too_Small")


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
        self.nlp = TrackingNLP(model, config, self.nmpc)
        self._problem: TrackingProblem | None = None

    def reset(self, problem: TrackingProblem) -> None:
        self._problem = problem
        self.nlp.build(problem)
        L = self.model.layout
        self._started = False
        self._lam_x0: np.ndarray | None = None
        self._lam_g0: np.ndarray | None = None
        self._solution = np.zeros((problem.horizon + 1, L.nx)), np.zeros((problem.horizon, L.nu))

    def model_changed(self) -> None:
        """The model carries another payload: the NLP is formulated anew."""
        assert self._problem is not None
        self.nlp.build(self._problem)

    def follow(self, du: np.ndarray) -> None:
        """Nothing to do: the next solve warm-starts from its own solution."""

    # -- the step ----------------------------------------------------------
    def _guess(self, problem: TrackingProblem, k: int, x0: np.ndarray) -> tuple[np.ndarray, ...]:
        return shifted_guess(problem, k, x0, self._solution if self._started else None)

    def _warm_start(self) -> dict[str, np.ndarray]:
        """The previous multipliers shifted by one stage."""
        if self._lam_x0 is None or self._lam_g0 is None:
            return {}
        nx, nu, N = self.model.layout.nx, self.model.layout.nu, self.config.horizon
        assert self._problem is not None
        block = nx + 2 * self._problem.bounded.size + self.config.clearance_rows_per_stage + 1
        lam_x0 = np.concatenate(
            (
                _shift(self._lam_x0[: nx * N], nx),
                _shift(self._lam_x0[nx * N :], nu, tail=SLACKS),
            )
        )
        return {"lam_x0": lam_x0, "lam_g0": _shift(self._lam_g0, block)}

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
        Xr = problem.X[k : k + N + 1]
        X_guess, U_guess = self._guess(problem, k, x0)
        rows, p = nlp_parameters(
            problem, k, x0, X_guess, u_prev, disturbance, self.config.clearance_rows_per_stage
        )
        w0 = np.concatenate((X_guess[1:].ravel(), U_guess.ravel(), np.zeros(SLACKS)))
        nlp = self.nlp
        args = {"x0": w0, "p": p, "lbx": nlp.lbw, "ubx": nlp.ubw, "lbg": nlp.lbg, "ubg": nlp.ubg}
        args |= self._warm_start()
        assert nlp.solver is not None
        sol, seconds, stats = call_nlp_solver(nlp.solver, args, "NMPC solver")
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
        return Solution(U_sol[0], X_sol[1], dX, rows, seconds, iterations, status, ok)


def call_nlp_solver(
    solver: ca.Function, args: dict[str, np.ndarray], what: str
) -> tuple[dict[str, Any], float, dict[str, Any]]:
    """``solver(**args)`` with its banners kept off stdout: the solution, the seconds it took
    and the solver's statistics; CasADi's failure raised as a :class:`SolverError`."""
    tic = time.perf_counter()
    with quiet_stdout():
        try:
            solution = responsive(lambda: solver(**args))
        except RuntimeError as exc:
            reraise_pending()
            raise SolverError(f"{what} failed: {exc}") from exc
    reraise_pending()  # IPOPT stops at an interrupt and returns ("user requested stop")
    return solution, time.perf_counter() - tic, solver.stats()


def shifted_guess(
    problem: TrackingProblem,
    k: int,
    x0: np.ndarray,
    solution: tuple[np.ndarray, np.ndarray] | None,
) -> tuple[np.ndarray, np.ndarray]:
    """The previous ``solution`` (states, inputs) one stage on, or the reference from ``k``
    when there is none, starting at ``x0``."""
    N = problem.horizon
    if solution is None:
        X_guess, U_guess = problem.X[k : k + N + 1].copy(), problem.U[k : k + N].copy()
    else:
        X_prev, U_prev = solution
        X_guess = np.vstack((X_prev[1:], X_prev[-1:]))
        U_guess = np.vstack((U_prev[1:], U_prev[-1:]))
    X_guess[0] = x0
    return X_guess, U_guess


def nlp_parameters(
    problem: TrackingProblem,
    k: int,
    x0: np.ndarray,
    X_guess: np.ndarray,
    u_prev: np.ndarray,
    disturbance: np.ndarray,
    rows: int,
) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """The NLP's parameter vector for the horizon from ``k``, and the clearance rows
    ``(stage, coefficient, lower)`` in it."""
    N, nx = problem.horizon, problem.layout.nx
    Xr, Ur = problem.X[k : k + N + 1], problem.U[k : k + N]
    dX_guess = X_guess[1:] - Xr[1:]
    stage, coeff, lower, Cc, Cl = clearance_parameters(problem, k, dX_guess, rows)
    Tc, Tl = np.zeros((N, nx)), np.full(N, -1.0)  # padding: 0 ≥ −1
    tool_stage, tool_coeff, tool_lower = problem.tool_rows(k, dX_guess)
    Tc[tool_stage], Tl[tool_stage] = tool_coeff, tool_lower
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
            Tc.ravel(),
            Tl,
        )
    )
    return (stage, coeff, lower), p


def clearance_parameters(
    problem: TrackingProblem, k: int, dX: np.ndarray, rows: int
) -> tuple[np.ndarray, ...]:
    """Clearance rows about the previous prediction, the closest ``rows`` per stage.

    Returns the kept ``(stage, coefficient, lower)`` and the padded parameter blocks."""
    N, nx = problem.horizon, problem.layout.nx
    Cc, Cl = np.zeros((N, rows, nx)), np.full((N, rows), -1.0)
    if not problem.obstacles:
        return np.zeros(0, dtype=int), np.zeros((0, nx)), np.zeros(0), Cc, Cl
    stage, coeff, lower = problem.clearance_rows(k, dX)
    slot = np.arange(stage.size) - np.searchsorted(stage, stage)  # rank within its stage
    Cc[stage, slot], Cl[stage, slot] = coeff, lower
    return stage, coeff, lower, Cc, Cl


def _shift(values: np.ndarray, block: int, tail: int = 0) -> np.ndarray:
    """``values`` laid out as stage blocks of ``block`` entries then ``tail`` entries,
    with the stage blocks moved one stage earlier (the last one repeated)."""
    out = values.copy()
    stages = values[: len(values) - tail].reshape(-1, block)
    out[: len(values) - tail] = np.vstack((stages[1:], stages[-1:])).ravel()
    return out

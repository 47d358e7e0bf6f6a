"""The converged NMPC solved by FATROP, the interior-point method that exploits the stages.

FATROP (Vanroye et al. 2023, shipped in the CasADi wheel) factorizes its KKT systems by a
Riccati recursion over the stages, where IPOPT factorizes them as one sparse matrix. It
solves the stage-wise layout of the NMPC's NLP (:mod:`mmtrack.control.solvers.stage_nlp`)
to convergence every step (exact Hessian; FATROP takes no other), warm-started from the
previous solution shifted by one stage (primal: FATROP takes no multiplier guess).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from mmtrack.control.config import MPCConfig, NMPCConfig
from mmtrack.control.problem import TrackingProblem
from mmtrack.control.qp import quiet_stdout
from mmtrack.control.solvers.base import Solution
from mmtrack.control.solvers.nmpc import call_nlp_solver, nlp_parameters, shifted_guess
from mmtrack.control.solvers.stage_nlp import SLACKS, StageNLP
from mmtrack.errors import SolverError
from mmtrack.interrupts import reraise_pending, responsive
from mmtrack.model.state import state_difference
from mmtrack.sim.plant import Plant


class FatropSolver:
    """The stage-wise NLP of the tracking problem on ``model``, solved by FATROP."""

    def __init__(self, model: Plant, config: MPCConfig, nmpc: NMPCConfig | None = None) -> None:
        self.model, self.config = model, config
        self.nmpc = nmpc or NMPCConfig(solver="fatrop")
        self.name = "nmpc_fatrop"
        self._nlp: StageNLP | None = None
        self._solver: ca.Function | None = None
        self._built_for: tuple[float, tuple[float, float]] | None = None

    def _build(self, problem: TrackingProblem) -> None:
        key = (problem.dt, self.model.payload)
        if self._built_for == key:
            return
        nlp = StageNLP(self.model, self.config, problem)
        options: dict[str, Any] = {
            "structure_detection": "manual",
            **nlp.structure,
            "equality": (nlp.lbg == nlp.ubg).tolist(),
            "print_time": False,
            "error_on_fail": False,
            "fatrop": {
                "print_level": 0,
                "tol": self.nmpc.tolerance,
                "max_iter": self.nmpc.max_iterations,
                "mu_init": 1e-3,
            },
        }
        try:
            with quiet_stdout():
                self._solver = responsive(
                    lambda: ca.nlpsol("nmpc_fatrop", "fatrop", nlp.nlp, options)
                )
        except RuntimeError as exc:
            reraise_pending()
            raise SolverError(f"cannot build the FATROP NMPC: {exc}") from exc
        self._nlp, self._built_for = nlp, key

    @property
    def statistics(self) -> dict[str, float]:
        """FATROP's own account of the last solve (its times [s] and counts)."""
        if self._solver is None:
            return {}
        return {key: float(value) for key, value in self._solver.stats()["fatrop"].items()}

    def reset(self, problem: TrackingProblem) -> None:
        self._build(problem)
        self._solution: tuple[np.ndarray, np.ndarray] | None = None

    def model_changed(self) -> None:
        """The model carries another payload: the NLP is formulated anew (next solve)."""
        self._built_for = None

    def follow(self, du: np.ndarray) -> None:
        """Nothing to do: the next solve warm-starts from its own solution."""

    def _pack(
        self, problem: TrackingProblem, k: int, X: np.ndarray, U: np.ndarray, du_prev: np.ndarray
    ) -> np.ndarray:
        """The variables ``(z_0, v_0, …, z_N)`` of the states ``X`` and inputs ``U``."""
        N = problem.horizon
        dU = U - problem.U[k : k + N]
        lag = np.vstack((du_prev, dU))
        z = np.hstack((X, lag))
        v = np.hstack((U, np.zeros((N, SLACKS))))
        return np.concatenate(
            [*(np.concatenate(pair) for pair in zip(z[:-1], v, strict=True)), z[-1]]
        )

    def solve(
        self,
        problem: TrackingProblem,
        k: int,
        x: np.ndarray,
        u_prev: np.ndarray,
        disturbance: np.ndarray,
    ) -> Solution:
        self._build(problem)
        nlp, solver = self._nlp, self._solver
        assert nlp is not None and solver is not None
        N, nx, nu = problem.horizon, nlp.nx, nlp.nu
        x0 = problem.X[k] + state_difference(x, problem.X[k])
        X_guess, U_guess = shifted_guess(problem, k, x0, self._solution)
        rows, p = nlp_parameters(
            problem, k, x0, X_guess, u_prev, disturbance, self.config.clearance_rows_per_stage
        )
        du_prev = u_prev - problem.U[max(k - 1, 0)]
        w0 = self._pack(problem, k, X_guess, U_guess, du_prev)
        args = {"x0": w0, "p": p, "lbx": nlp.lbw, "ubx": nlp.ubw, "lbg": nlp.lbg, "ubg": nlp.ubg}
        sol, seconds, stats = call_nlp_solver(solver, args, "FATROP")
        status = str(stats.get("return_status", ""))
        w = np.asarray(sol["x"]).ravel()
        ok = bool(stats.get("success", False)) and bool(np.isfinite(w).all())
        stage = nlp.nz + nlp.nv
        if ok:
            X_sol = np.vstack([w[j * stage : j * stage + nx] for j in range(N + 1)])
            U_sol = np.vstack([w[j * stage + nlp.nz : j * stage + nlp.nz + nu] for j in range(N)])
        else:  # keep the shifted previous plan (counted as a failure)
            X_sol, U_sol = X_guess, U_guess
        self._solution = X_sol, U_sol
        Xr = problem.X[k : k + N + 1]
        dX = X_sol[1:] - Xr[1:] if ok else None
        iterations = int(stats.get("iter_count", 0))
        return Solution(U_sol[0], X_sol[1], dX, rows, seconds, iterations, status, ok)

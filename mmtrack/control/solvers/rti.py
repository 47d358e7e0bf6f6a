"""Real-time iteration (RTI) NMPC: one Gauss–Newton SQP step per control period.

The NLP is the NMPC's (:mod:`mmtrack.control.solvers.nlp`): multiple shooting on the
nonlinear RK4 model, the same stage costs, increasing weights, input bounds, soft state
bounds, clearance and tool-speed rows and disturbance estimate. Each period it is
linearized once about the previous solution shifted by one stage (Diehl et al. 2005), in
deviations from the reference ``δx = X − X_ref``, ``δu = U − U_ref``:

    δx_{i+1} = A_i δx_i + B_i δu_i + c_i,
    c_i = F(x̄_i, ū_i) ⊖ X_ref,i+1 + d − A_i δx̄_i − B_i δū_i,

``(A_i, B_i)`` the exact Jacobians of the RK4 step at the guess ``(x̄_i, ū_i)`` (compiled C
where available) and the cost's exact Hessian (it is quadratic: Gauss–Newton drops only
the dynamics' curvature). The QP keeps the stage structure so that HPIPM's Riccati
recursion solves it (:mod:`mmtrack.control.ocp_qp`): the previous input deviation is
lifted into the state, ``z_i = (δx_i, δu_{i−1})``, so that the input-rate cost is a stage
cost, and each stage has its own slacks (one for the state bounds, one for the clearance
rows, one for the tool-speed row, where there are such rows) as inputs, ``v_i = (δu_i, ε_i)``; the rows bounding ``x_{i+1}`` are written on ``(z_i, v_i)``
through the stage's dynamics. As in the LTV-MPC, only the states whose reference (or
guess) uses enough of their range are bounded (``mpc.constraint_screen``), and the
clearance and tool-speed rows are there only while they exist; the solver is built once
per row count.
"""

from __future__ import annotations

import numpy as np

from mmtrack.control.config import MPCConfig, NMPCConfig
from mmtrack.control.linearize import rk4_step_jacobians
from mmtrack.control.ocp_qp import OCPQP, HPIPMSolver, OCPDims
from mmtrack.control.problem import TrackingProblem
from mmtrack.control.solvers.base import FirstStage, Solution
from mmtrack.control.solvers.nmpc import clearance_parameters
from mmtrack.model.state import state_difference
from mmtrack.sim.plant import Plant


class RTISolver:
    """One SQP iteration per step of the NMPC's NLP, its QP solved by HPIPM.

    Parameters
    ----------
    model
        The controller's model (linearized every step: a payload change needs nothing).
    config
        The problem options (``mpc:``); the input basis is ignored (one input per stage).
    nmpc
        ``tolerance`` and ``max_iterations`` of the QP solver.
    """

    def __init__(self, model: Plant, config: MPCConfig, nmpc: NMPCConfig | None = None) -> None:
        self.model, self.config = model, config
        self.nmpc = nmpc or NMPCConfig(solver="rti", hessian="gauss_newton")
        self.name = "nmpc_rti"
        self._solvers: dict[tuple[int, int], HPIPMSolver] = {}

    def reset(self, problem: TrackingProblem) -> None:
        L, N = self.model.layout, problem.horizon
        self._started = False
        self._dX = np.zeros((N + 1, L.nx))  # the last solution, deviations from the reference
        self._dU = np.zeros((N, L.nu))

    def model_changed(self) -> None:
        """Nothing to do: every step linearizes the current model."""

    def follow(self, du: np.ndarray) -> None:
        self._dU[0] += du

    def start_from(self, dX: np.ndarray, dU: np.ndarray) -> None:
        """Linearize the next solve about this plan, ``(N + 1, nx)`` state and ``(N, nu)``
        input deviations from the reference at the next solve's sample (not shifted)."""
        self._dX, self._dU = np.vstack((dX[:1], dX[:-1])), np.vstack((dU[:1], dU[:-1]))
        self._dX[-1], self._dU[-1] = dX[-1], dU[-1]
        self._started = True

    def _solver(self, rows: _StageRows, N: int) -> HPIPMSolver:
        """HPIPM for the QPs with ``rows`` (built once per row and slack count)."""
        key = rows.count, rows.slacks
        if key not in self._solvers:
            L = self.model.layout
            dims = OCPDims(N, L.nx + L.nu, L.nu + rows.slacks, rows.count)
            self._solvers[key] = HPIPMSolver(dims, self.nmpc.tolerance, self.nmpc.max_iterations)
        return self._solvers[key]

    def _linearize(
        self, problem: TrackingProblem, k: int, dX: np.ndarray, dU: np.ndarray, d: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(A, B, c)`` of every stage about the guess ``(dX, dU)`` (deviations)."""
        L, N = self.model.layout, problem.horizon
        A, B, c = np.empty((N, L.nx, L.nx)), np.empty((N, L.nx, L.nu)), np.empty((N, L.nx))
        for i in range(N):
            x_next, A[i], B[i] = rk4_step_jacobians(
                self.model, problem.X[k + i] + dX[i], problem.U[k + i] + dU[i], problem.dt
            )
            c[i] = state_difference(x_next, problem.X[k + i + 1]) + d
        c -= np.einsum("nij,nj->ni", A, dX[:N]) + np.einsum("nij,nj->ni", B, dU)
        return A, B, c

    def _guess(self, dx0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The last solution one stage on (the reference on the first step), from ``dx0``."""
        if self._started:
            dX = np.vstack((self._dX[1:], self._dX[-1:]))
            dU = np.vstack((self._dU[1:], self._dU[-1:]))
        else:
            dX, dU = np.zeros_like(self._dX), np.zeros_like(self._dU)
        dX[0] = dx0
        return dX, dU

    def solve(
        self,
        problem: TrackingProblem,
        k: int,
        x: np.ndarray,
        u_prev: np.ndarray,
        disturbance: np.ndarray,
    ) -> Solution:
        L, N = self.model.layout, problem.horizon
        dx0 = state_difference(x, problem.X[k])
        dX_guess, dU_guess = self._guess(dx0)
        A, B, c = self._linearize(problem, k, dX_guess, dU_guess, disturbance)
        rows = _StageRows(problem, k, dX_guess[1:], self.config.clearance_rows_per_stage)
        du_prev = u_prev - problem.U[max(k - 1, 0)]
        qp = _lifted_qp(problem, k, (A, B, c), rows, np.concatenate((dx0, du_prev)))
        result = self._solver(rows, N).solve(qp)
        if result.ok:
            dX, dU = result.x[:, : L.nx], result.u[:, : L.nu]
        else:  # keep the shifted previous plan (counted as a failure)
            dX, dU = dX_guess, dU_guess
        self._started = True
        self._dX, self._dU = dX, dU
        first = FirstStage(dx0, problem.X[k + 1], A[0] @ dx0 + B[0] @ dU[0] + c[0], B[0])
        return Solution(
            problem.U[k] + dU[0],
            first.x_next(),
            dX[1:] if result.ok else None,
            rows.clearance,
            result.seconds,
            1,  # one SQP iteration a step
            result.status,
            result.ok,
            first,
        )


class _StageRows:
    """The rows bounding ``δx_{i+1}`` of every stage ``i``: ``G_i δx_{i+1} + E ε_i`` within
    ``[lower_i, upper_i]``, the same count in every stage (padded with rows always met)."""

    def __init__(self, problem: TrackingProblem, k: int, dX_guess: np.ndarray, per_stage: int):
        N, nx = problem.horizon, problem.layout.nx
        blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray, int, float]] = []
        index, lower, upper = problem.state_rows(k, dX_guess)
        if index.size:
            stage, state = index[:, 0], index[:, 1]
            slot = np.arange(stage.size) - np.searchsorted(stage, stage)  # rank in its stage
            G = np.zeros((N, int(slot.max()) + 1, nx))
            lo, hi = np.full(G.shape[:2], -np.inf), np.full(G.shape[:2], np.inf)
            G[stage, slot, state] = 1.0
            lo[stage, slot], hi[stage, slot] = lower, upper
            free = np.full(G.shape[:2], np.inf)
            blocks += [(G, -free, hi, 0, -1.0), (G, lo, free, 0, 1.0)]  # x − ε ≤ hi, x + ε ≥ lo
        self.clearance: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        if problem.obstacles:
            stage_c, coeff, low, Cc, Cl = clearance_parameters(problem, k, dX_guess, per_stage)
            self.clearance = stage_c, coeff, low
            blocks.append((Cc, Cl, np.full_like(Cl, np.inf), 1, 1.0))  # padding: 0 ≥ −1
        tool_stage, tool_coeff, tool_lower = problem.tool_rows(k, dX_guess)
        if tool_stage.size:
            Tc, Tl = np.zeros((N, 1, nx)), np.full((N, 1), -1.0)  # padding: 0 ≥ −1
            Tc[tool_stage, 0], Tl[tool_stage, 0] = tool_coeff, tool_lower
            blocks.append((Tc, Tl, np.full_like(Tl, np.inf), 2, 1.0))
        self.count = sum(block[0].shape[1] for block in blocks)
        kinds = sorted({block[3] for block in blocks})
        self.slacks = len(kinds)  # one per kind of row present
        self.G, self.E = np.zeros((N, self.count, nx)), np.zeros((self.count, self.slacks))
        self.lower, self.upper = np.zeros((N, self.count)), np.zeros((N, self.count))
        start = 0
        for G, lo, hi, slack, sign in blocks:
            block = slice(start, start + G.shape[1])
            self.G[:, block], self.lower[:, block], self.upper[:, block] = G, lo, hi
            self.E[block, kinds.index(slack)] = sign
            start = block.stop


def _lifted_qp(
    problem: TrackingProblem,
    k: int,
    model: tuple[np.ndarray, np.ndarray, np.ndarray],
    rows: _StageRows,
    z0: np.ndarray,
) -> OCPQP:
    """The stage-wise QP in ``z_i = (δx_i, δu_{i−1})``, ``v_i = (δu_i, ε_i)``."""
    A, B, c = model
    N, nx, nu = problem.horizon, problem.layout.nx, problem.layout.nu
    slacks = rows.slacks
    nz, nv, cfg = nx + nu, nu + slacks, problem.config
    w, R, R_rate = problem.w, problem.R, problem.R_rate
    Abar, Bbar = np.zeros((N, nz, nz)), np.zeros((N, nz, nv))
    Abar[:, :nx, :nx], Bbar[:, :nx, :nu], Bbar[:, nx:, :nu] = A, B, np.eye(nu)
    bbar = np.zeros((N, nz))
    bbar[:, :nx] = c
    # cost ½ wᵀ H w + gᵀ w, H twice the quadratic coefficients of the stage costs
    Qs = problem.Q[k + 1 : k + N + 1] * w[:, None, None]
    Q = np.zeros((N + 1, nz, nz))
    Q[1:, :nx, :nx] = 2.0 * Qs
    Q[:N, nx:, nx:] = 2.0 * w[:, None, None] * R_rate
    S = np.zeros((N, nv, nz))
    S[:, :nu, nx:] = -2.0 * w[:, None, None] * R_rate
    Rv = np.zeros((N, nv, nv))
    Rv[:, :nu, :nu] = 2.0 * w[:, None, None] * (R + R_rate)
    Rv[:, nu:, nu:] = 2.0 * cfg.slack_weight * np.eye(slacks)
    q = np.zeros((N + 1, nz))
    target = problem.target_window(k)
    if target is not None:
        q[1:, :nx] = -2.0 * np.einsum("nij,nj->ni", Qs, target)
    r = np.zeros((N, nv))
    r[:, nu:] = cfg.slack_linear
    # the rows on x_{i+1} = A δx_i + B δu_i + c_i, written on (z_i, v_i)
    G = rows.G
    C = np.zeros((N, rows.count, nz))
    C[:, :, :nx] = G @ A
    D = np.zeros((N, rows.count, nv))
    D[:, :, :nu] = G @ B
    D[:, :, nu:] = rows.E
    shift = np.einsum("nri,ni->nr", G, c)
    x_lb, x_ub = np.full((N + 1, nz), -np.inf), np.full((N + 1, nz), np.inf)
    x_lb[0] = x_ub[0] = z0
    U = problem.U[k : k + N]
    u_lb = np.concatenate((-problem.u_max - U, np.zeros((N, slacks))), axis=1)
    u_ub = np.concatenate((problem.u_max - U, np.full((N, slacks), np.inf)), axis=1)
    return OCPQP(
        Abar, Bbar, bbar, Q, S, Rv, q, r, C, D,
        rows.lower - shift, rows.upper - shift, x_lb, x_ub, u_lb, u_ub,
    )  # fmt: skip

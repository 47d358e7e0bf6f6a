"""The NMPC's NLP laid out stage by stage, for solvers that exploit the stage structure (FATROP).

The same problem as :class:`mmtrack.control.solvers.nlp.TrackingNLP` — model, stage costs,
increasing weights, input bounds, soft state bounds, clearance and tool-speed rows,
disturbance — with what couples stages made stage-wise, as the real-time iteration does
(:mod:`mmtrack.control.solvers.rti`):

- stage ``k``'s state is ``z_k = (X_k, U_{k−1})`` (the last input lifted, so that the
  input-rate cost is a stage cost), its control ``v_k = (U_k, ε_k)`` with its own slacks;
- the gap ``z_{k+1} − (F(X_k, U_k) + d, U_k)`` (FATROP takes this sign);
- the rows bounding ``X_{k+1}`` are written on ``F(X_k, U_k) + d`` (equal to it at every
  feasible point), so that they belong to stage ``k``; stage 0 also fixes ``z_0``.

With all slacks zero (every soft constraint met) its optimum is the NLP's.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from mmtrack.control.config import MPCConfig
from mmtrack.control.problem import TrackingProblem
from mmtrack.control.solvers.nlp import SLACKS, NLPParameters, discrete_model
from mmtrack.sim.plant import Plant


class StageNLP:
    """The stage-wise NLP of ``problem`` on ``model``: ``nlp`` (CasADi's dict), the bounds
    ``lbw, ubw, lbg, ubg``, the equality flags and the stage dimensions ``structure``."""

    def __init__(self, model: Plant, config: MPCConfig, problem: TrackingProblem) -> None:
        L, N = model.layout, problem.horizon
        self.nx, self.nu, self.N = L.nx, L.nu, N
        self.nz, self.nv = L.nx + L.nu, L.nu + SLACKS
        rows = config.clearance_rows_per_stage
        p = self.p = NLPParameters(L.nx, L.nu, N, rows)
        F = discrete_model(model, problem.dt)
        z = [ca.SX.sym(f"z{k}", self.nz) for k in range(N + 1)]  # (X_k, δU_{k−1})
        v = [ca.SX.sym(f"v{k}", self.nv) for k in range(N)]  # (U_k, ε_k)
        J = ca.SX(0)
        g: list[ca.SX] = []
        bounds: list[tuple[np.ndarray, np.ndarray]] = []
        ng: list[int] = []
        for k in range(N):
            X, du_lag, U, eps = z[k][: L.nx], z[k][L.nx :], v[k][: L.nu], v[k][L.nu :]
            du = U - p.Ur[:, k]
            x_next = F(X, U) + p.d
            J += self._stage_cost(problem, config, k, du, du_lag, eps, z[k + 1][: L.nx])
            g.append(z[k + 1] - ca.vertcat(x_next, du))
            bounds.append((np.zeros(self.nz), np.zeros(self.nz)))
            path, lower, upper = self._path_rows(problem, k, x_next, eps, rows)
            if k == 0:  # the measured state and the last applied input's deviation
                path = ca.vertcat(z[0] - ca.vertcat(p.x0, p.du_prev), path)
                lower = np.concatenate((np.zeros(self.nz), lower))
                upper = np.concatenate((np.zeros(self.nz), upper))
            g.append(path)
            bounds.append((lower, upper))
            ng.append(lower.size)
        w = [part for pair in zip(z[:-1], v, strict=True) for part in pair] + [z[N]]
        self.nlp = {"x": ca.vertcat(*w), "p": p.vector, "f": J, "g": ca.vertcat(*g)}
        self.lbg = np.concatenate([lo for lo, _ in bounds])
        self.ubg = np.concatenate([hi for _, hi in bounds])
        free = np.full(self.nz, np.inf)
        v_lo = np.concatenate((-problem.u_max, np.zeros(SLACKS)))
        v_hi = np.concatenate((problem.u_max, np.full(SLACKS, np.inf)))
        self.lbw = np.concatenate([*[np.concatenate((-free, v_lo))] * N, -free])
        self.ubw = np.concatenate([*[np.concatenate((free, v_hi))] * N, free])
        self.structure = {
            "N": N,
            "nx": [self.nz] * (N + 1),
            "nu": [self.nv] * N + [0],
            "ng": [*ng, 0],
        }

    def _stage_cost(
        self,
        problem: TrackingProblem,
        config: MPCConfig,
        k: int,
        du: ca.SX,
        du_lag: ca.SX,
        eps: ca.SX,
        X_next: ca.SX,
    ) -> ca.SX:
        """``w_k [eᵀ Q e + δuᵀ R δu + (δu − δu_{k−1})ᵀ R_Δ (…)]`` and the slacks' penalty."""
        p, nx = self.p, self.nx
        e = X_next - p.Xr[:, k + 1] - p.target[:, k]
        rate = du - du_lag
        Q = ca.reshape(p.Q[:, k], nx, nx)
        R, R_rate = ca.DM(problem.R), ca.DM(problem.R_rate)
        cost = problem.w[k] * (e.T @ Q @ e + du.T @ R @ du + rate.T @ R_rate @ rate)
        return cost + config.slack_weight * ca.sumsqr(eps) + config.slack_linear * ca.sum1(eps)

    def _path_rows(
        self, problem: TrackingProblem, k: int, x_next: ca.SX, eps: ca.SX, rows: int
    ) -> tuple[ca.SX, np.ndarray, np.ndarray]:
        """Soft state bounds, clearance and tool-speed rows on ``X_{k+1} = F + d``."""
        p, nx, b = self.p, self.nx, problem.bounded
        dx = x_next - p.Xr[:, k + 1]
        clearance = ca.reshape(p.Cc[:, k], rows, nx) @ dx + eps[1] - p.Cl[:, k]
        tool = p.Tc[:, k].T @ dx + eps[2] - p.Tl[k]
        g = ca.vertcat(x_next[b] - eps[0], x_next[b] + eps[0], clearance, tool)
        inf = np.full(b.size, np.inf)
        lower = np.concatenate((-inf, problem.x_lo, np.zeros(rows + 1)))
        upper = np.concatenate((problem.x_hi, inf, np.full(rows + 1, np.inf)))
        return g, lower, upper

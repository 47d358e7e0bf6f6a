"""Stage-wise QPs of optimal control, and HPIPM, the solver that exploits their structure.

``minimize Σ_k ½ x_kᵀ Q_k x_k + u_kᵀ S_k x_k + ½ u_kᵀ R_k u_k + q_kᵀ x_k + r_kᵀ u_k + ½ x_Nᵀ Q_N x_N + q_Nᵀ x_N``

subject to ``x_{k+1} = A_k x_k + B_k u_k + b_k``, ``lg_k ≤ C_k x_k + D_k u_k ≤ ug_k`` and
box bounds on every ``x_k``, ``u_k`` (``k = 0 … N−1``; stage ``N`` has a state only).

HPIPM (Frison & Diehl 2020) solves it by a Riccati recursion inside an interior-point
method: O(N) in the horizon where a condensed dense QP is O(N²)–O(N³). It is reached
through CasADi's ``hpipm`` conic plugin (the library ships in the CasADi wheel), the only
place mmtrack imports it: the QP's fixed block sparsity is laid out once, each solve
fills its values. Failures come back as ``ok = False``, never raised.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sp

from mmtrack.control.qp import quiet_stdout
from mmtrack.errors import SolverError
from mmtrack.interrupts import reraise_pending

INFINITY = 1e8
"""What HPIPM is given for an infinite bound (it takes finite numbers only)."""


@dataclass(frozen=True)
class OCPDims:
    """Stages ``N``; states ``nx``, inputs ``nu`` and general rows ``ng`` per stage."""

    N: int
    nx: int
    nu: int
    ng: int

    @property
    def variables(self) -> int:
        return (self.N + 1) * self.nx + self.N * self.nu

    @property
    def rows(self) -> int:
        return self.N * (self.nx + self.ng)


@dataclass(frozen=True)
class OCPQP:
    """The values of one stage-wise QP; shapes ``(N, …)`` per stage, ``(N + 1, …)`` for the
    state terms (the last one is stage ``N``'s)."""

    A: np.ndarray
    B: np.ndarray
    b: np.ndarray
    Q: np.ndarray
    S: np.ndarray
    R: np.ndarray
    q: np.ndarray
    r: np.ndarray
    C: np.ndarray
    D: np.ndarray
    lg: np.ndarray
    ug: np.ndarray
    x_lb: np.ndarray
    x_ub: np.ndarray
    u_lb: np.ndarray
    u_ub: np.ndarray


@dataclass(frozen=True)
class OCPResult:
    """States ``(N + 1, nx)`` and inputs ``(N, nu)`` of one solve, whether it is accepted,
    its status and its time [s]."""

    x: np.ndarray
    u: np.ndarray
    ok: bool
    status: str
    seconds: float


class HPIPMSolver:
    """HPIPM on the stage-wise QPs of ``dims``.

    Parameters
    ----------
    dims
        The QP's dimensions (fixed: the solver is built for them once).
    tolerance
        Residual tolerance (stationarity, equality, inequality, complementarity).
    max_iterations
        Interior-point iterations per solve.
    """

    def __init__(self, dims: OCPDims, tolerance: float = 1e-8, max_iterations: int = 50) -> None:
        self.dims, self.tolerance = dims, tolerance
        H_rows, H_cols = _hessian_pattern(dims)
        A_rows, A_cols = _constraint_pattern(dims)
        n, m = dims.variables, dims.rows
        self._H_sparsity, self._H_order = _sparsity(n, n, H_rows, H_cols)
        self._A_sparsity, self._A_order = _sparsity(m, n, A_rows, A_cols)
        stage = dims.nx + dims.nu
        self._x_index = (np.arange(dims.N + 1)[:, None] * stage + np.arange(dims.nx)).ravel()
        self._u_index = (np.arange(dims.N)[:, None] * stage + dims.nx + np.arange(dims.nu)).ravel()
        gap = np.arange(dims.N)[:, None] * (dims.nx + dims.ng)
        self._gap_rows = (gap + np.arange(dims.nx)).ravel()
        self._stage_rows = (gap + dims.nx + np.arange(dims.ng)).ravel()
        self._max_iterations = max_iterations
        self._fast = self._conic("speed", max_iterations)
        self._robust: _Buffers | None = None  # built on the first failure

    def _conic(self, mode: str, iterations: int) -> _Buffers:
        """HPIPM in ``mode`` (``speed``: fewer checks per iteration; ``robust``: more care
        near the boundary) with at most ``iterations`` iterations."""
        d, tolerance = self.dims, self.tolerance
        options: dict[str, Any] = {
            "N": d.N,
            "nx": [d.nx] * (d.N + 1),
            "nu": [d.nu] * d.N + [0],
            "ng": [d.ng] * d.N + [0],
            "inf": INFINITY,
            "error_on_fail": False,
            "hpipm": {
                "mode": mode,
                "iter_max": iterations,
                "res_g_max": tolerance,
                "res_b_max": tolerance,
                "res_d_max": tolerance,
                "res_m_max": tolerance,
            },
        }
        patterns = {"h": self._H_sparsity, "a": self._A_sparsity}
        try:
            with quiet_stdout():
                conic = ca.conic(f"ocp_qp_{mode}", "hpipm", patterns, options)
        except RuntimeError as exc:
            reraise_pending()
            raise SolverError(f"cannot build the HPIPM solver: {exc}") from exc
        return _Buffers(conic, self._H_sparsity, self._A_sparsity)

    def solve(self, qp: OCPQP) -> OCPResult:
        """Solve ``qp`` (no warm start: HPIPM's interior point starts from its own point)."""
        d = self.dims
        N = d.N
        H_values = np.concatenate(
            (
                qp.Q[:N].reshape(N, -1),
                qp.S.reshape(N, -1),
                qp.S.transpose(0, 2, 1).reshape(N, -1),
                qp.R.reshape(N, -1),
            ),
            axis=1,
        ).ravel()
        H_values = np.concatenate((H_values, qp.Q[N].ravel()))
        A_values = np.concatenate(
            (
                qp.A.reshape(N, -1),
                qp.B.reshape(N, -1),
                np.full((N, d.nx), -1.0),
                qp.C.reshape(N, -1),
                qp.D.reshape(N, -1),
            ),
            axis=1,
        ).ravel()
        g = np.empty(d.variables)
        g[self._x_index], g[self._u_index] = qp.q.ravel(), qp.r.ravel()
        lbx, ubx = np.empty(d.variables), np.empty(d.variables)
        lbx[self._x_index], ubx[self._x_index] = qp.x_lb.ravel(), qp.x_ub.ravel()
        lbx[self._u_index], ubx[self._u_index] = qp.u_lb.ravel(), qp.u_ub.ravel()
        lba, uba = np.empty(d.rows), np.empty(d.rows)
        lba[self._gap_rows] = uba[self._gap_rows] = -qp.b.ravel()  # A x + B u − x⁺ = −b
        lba[self._stage_rows], uba[self._stage_rows] = qp.lg.ravel(), qp.ug.ravel()
        values = self._fast.inputs
        values["h"][:] = H_values[self._H_order]
        values["a"][:] = A_values[self._A_order]
        values["g"][:] = g
        for name, bound in (("lbx", lbx), ("ubx", ubx), ("lba", lba), ("uba", uba)):
            np.clip(bound, -INFINITY, INFINITY, out=values[name])
        tic = time.perf_counter()
        result = self._attempt(qp, self._fast, "solved")
        if not result.ok:  # once more, carefully
            if self._robust is None:
                self._robust = self._conic("robust", 4 * self._max_iterations)
            for name, array in self._robust.inputs.items():
                array[:] = values[name]
            result = self._attempt(qp, self._robust, "solved in robust mode")
        return dataclasses.replace(result, seconds=time.perf_counter() - tic)

    def _attempt(self, qp: OCPQP, conic: _Buffers, solved: str) -> OCPResult:
        """One solve by ``conic`` of the values in its inputs, checked on ``qp``."""
        d = self.dims
        with quiet_stdout():
            w = conic.evaluate()
        x, u = w[self._x_index].reshape(d.N + 1, d.nx), w[self._u_index].reshape(d.N, d.nu)
        residual = _primal_residual(qp, x, u) if np.isfinite(w).all() else np.inf
        ok = residual <= self.tolerance * 100.0
        status = solved if ok else f"primal residual {residual:.2g}"
        return OCPResult(x, u, ok, status, 0.0)


def _primal_residual(qp: OCPQP, x: np.ndarray, u: np.ndarray) -> float:
    """The largest violation of the dynamics, the rows and the bounds at ``(x, u)``, relative
    to the size of the dynamics' offsets: the check of a solve (the conic's own status
    does not reach through the buffer)."""
    gap = np.einsum("nij,nj->ni", qp.A, x[:-1]) + np.einsum("nij,nj->ni", qp.B, u) + qp.b - x[1:]
    g = np.einsum("nij,nj->ni", qp.C, x[:-1]) + np.einsum("nij,nj->ni", qp.D, u)
    violations = (
        np.abs(gap).max(initial=0.0),
        (qp.lg - g).max(initial=0.0),
        (g - qp.ug).max(initial=0.0),
        (qp.x_lb - x).max(initial=0.0),
        (x - qp.x_ub).max(initial=0.0),
        (qp.u_lb - u).max(initial=0.0),
        (u - qp.u_ub).max(initial=0.0),
    )
    return float(max(violations)) / (1.0 + float(np.abs(qp.b).max(initial=0.0)))


def _block(rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the dense block ``rows × cols``, row-major."""
    r, c = np.meshgrid(rows, cols, indexing="ij")
    return r.ravel(), c.ravel()


def _hessian_pattern(d: OCPDims) -> tuple[np.ndarray, np.ndarray]:
    """Entries of the Hessian in the order :meth:`HPIPMSolver.solve` fills them: per stage
    ``Q``, ``S`` (input rows), ``Sᵀ``, ``R``, then ``Q_N``."""
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    stage = d.nx + d.nu
    for k in range(d.N):
        x = k * stage + np.arange(d.nx)
        u = k * stage + d.nx + np.arange(d.nu)
        for r, c in (_block(x, x), _block(u, x), _block(x, u), _block(u, u)):
            rows.append(r)
            cols.append(c)
    r, c = _block(d.N * stage + np.arange(d.nx), d.N * stage + np.arange(d.nx))
    return np.concatenate((*rows, r)), np.concatenate((*cols, c))


def _constraint_pattern(d: OCPDims) -> tuple[np.ndarray, np.ndarray]:
    """Entries of the constraint matrix in the order :meth:`HPIPMSolver.solve` fills them:
    per stage ``A``, ``B``, ``−I`` (the next state), ``C``, ``D``."""
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    stage = d.nx + d.nu
    for k in range(d.N):
        gap = k * (d.nx + d.ng) + np.arange(d.nx)
        general = k * (d.nx + d.ng) + d.nx + np.arange(d.ng)
        x = k * stage + np.arange(d.nx)
        u = k * stage + d.nx + np.arange(d.nu)
        following = (k + 1) * stage + np.arange(d.nx)
        blocks = (_block(gap, x), _block(gap, u), (gap, following), _block(general, x))
        for r, c in (*blocks, _block(general, u)):
            rows.append(r)
            cols.append(c)
    return np.concatenate(rows), np.concatenate(cols)


def _sparsity(
    n_rows: int, n_cols: int, rows: np.ndarray, cols: np.ndarray
) -> tuple[ca.Sparsity, np.ndarray]:
    """CasADi's compressed-column sparsity of the entries ``(rows, cols)`` and the order
    that takes values listed like the entries into it."""
    order = sp.csc_matrix(
        (np.arange(1, rows.size + 1, dtype=float), (rows, cols)), shape=(n_rows, n_cols)
    )
    order.sort_indices()
    sparsity = ca.Sparsity(n_rows, n_cols, order.indptr.tolist(), order.indices.tolist())
    return sparsity, order.data.astype(int) - 1


class _Buffers:
    """The conic called through CasADi's zero-copy buffers: the QP's values (the nonzeros of
    ``h`` and ``a``) written into numpy arrays it reads in place; converting ~10⁵ numbers
    to CasADi matrices each call costs more than HPIPM's Riccati recursion. (The conic
    wrapped in a function of those arrays: evaluated through its own buffer, the conic
    returns its first solution again.)"""

    NAMES = ("h", "a", "g", "lbx", "ubx", "lba", "uba")

    def __init__(self, conic: ca.Function, H: ca.Sparsity, A: ca.Sparsity) -> None:
        n, m = A.size2(), A.size1()
        sizes = (H.nnz(), A.nnz(), n, n, n, m, m)
        self.inputs = {name: np.zeros(size) for name, size in zip(self.NAMES, sizes, strict=True)}
        symbols = {
            name: ca.MX.sym(name, size) for name, size in zip(self.NAMES, sizes, strict=True)
        }
        given = symbols | {"h": ca.MX(H, symbols["h"]), "a": ca.MX(A, symbols["a"])}
        # every input and output given: the plugin reads and writes them unchecked
        zeros = {"x0": ca.MX.zeros(n), "lam_x0": ca.MX.zeros(n), "lam_a0": ca.MX.zeros(m)}
        solution = conic(**given, **zeros)
        outputs = [solution[name] for name in ("x", "cost", "lam_a", "lam_x")]
        function = ca.Function("ocp_qp_values", list(symbols.values()), outputs)
        self._buffer, self._evaluate = function.buffer()
        self.x = np.zeros(n)
        self._unused = (np.zeros(1), np.zeros(m), np.zeros(n))
        for i, values in enumerate(self.inputs.values()):
            self._buffer.set_arg(i, memoryview(values))  # type: ignore[call-arg, arg-type]
        for i, values in enumerate((self.x, *self._unused)):
            self._buffer.set_res(i, memoryview(values))  # type: ignore[call-arg, arg-type]

    def evaluate(self) -> np.ndarray:
        """Solve with the values in :attr:`inputs`: the primal solution."""
        self._evaluate()
        return self.x

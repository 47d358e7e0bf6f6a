"""Condensing an LTV tracking problem with parametrized inputs into one small dense QP.

Prediction over ``N`` stages, ``δx_{i+1} = A_i δx_i + B_i δu_i + r_i`` from the
measured ``δx_0``, with ``δU = Φ θ``. Stage ``i`` costs, scaled by ``w_i``
(non-decreasing; no terminal cost or constraint, Alamir 2018):

    w_i [ δx_{i+1}ᵀ Q_i δx_{i+1} + δu_iᵀ R δu_i + (δu_i − δu_{i−1})ᵀ R_Δ (δu_i − δu_{i−1}) ]

with ``δu_{−1}`` the deviation of the input applied last. Inputs are bounded
hard (``du_lb ≤ δu_i ≤ du_ub``); selected state entries are bounded softly
with a slack ``ε ≥ 0`` costing ``ρ ε² + ρ₁ ε``, and linear clearance rows, tool-speed
rows and two-sided input-rate rows (:mod:`mmtrack.control.input_rate`) each with a slack
of the same cost (so a clearance violation never relaxes a state bound). Decision vector
``z = (θ, ε_state, ε_clearance, ε_tool, ε_rate)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mmtrack.control.qp import QP

SLACKS = 4  # decision vector z = (θ, ε_state, ε_clearance, ε_tool, ε_rate)


@dataclass(frozen=True)
class LTVProblem:
    """One horizon of the LTV tracking problem (all arrays stage-major).

    Attributes
    ----------
    A, B, r : (N, nx, nx), (N, nx, nu), (N, nx) discrete model of the deviations
    Q : (N, nx, nx) weight of ``δx_{i+1}``
    R, R_rate : (nu, nu) input and input-rate weights
    w : (N,) stage weights
    Phi : (N nu, p nu) input basis
    dx0 : (nx,) initial deviation; du_prev : (nu,) last applied input deviation
    du_lb, du_ub : (N, nu) input deviation bounds
    state_rows : (k, 2) int array of (stage i, state index j) bounded softly on δx_{i+1}
    state_lb, state_ub : (k,) bounds of those entries (deviations)
    slack_weight, slack_linear : ρ and ρ₁
    x_target : (N, nx) desired deviations (the state cost is on ``δx_{i+1} − x_target_i``);
        None means zero (track the reference)
    lin_stage, lin_coeff, lin_lower : (k,), (k, nx), (k,) soft one-sided rows
        ``lin_coeff_r · δx_{lin_stage_r + 1} ≥ lin_lower_r`` (obstacle clearance), sharing the slack
    tool_stage, tool_coeff, tool_lower : the same for the tool speed (its own slack)
    rate : ``(coefficient (k, ntheta), lower (k,), upper (k,))`` soft two-sided rows on θ
        (the input rates, their own slack), or None
    Q_factor, input_map, scalar, input_cost : the structure the compiled kernel uses (all
        or none): (N, nx, nx) upper Cholesky factors ``U_i`` of ``Q_i = U_iᵀ U_i``;
        ``Φ_i = s_iᵀ ⊗ S_i`` with ``S`` (N, nu, nu) and ``s`` (N, p) (θ stacked by basis
        function); (N, 3, nu, nu) ``(S_iᵀ R S_i, S_iᵀ R_Δ S_i, S_iᵀ R_Δ S_{i−1})``
    """

    A: np.ndarray
    B: np.ndarray
    r: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    R_rate: np.ndarray
    w: np.ndarray
    Phi: np.ndarray
    dx0: np.ndarray
    du_prev: np.ndarray
    du_lb: np.ndarray
    du_ub: np.ndarray
    state_rows: np.ndarray
    state_lb: np.ndarray
    state_ub: np.ndarray
    slack_weight: float = 1e4
    slack_linear: float = 10.0
    x_target: np.ndarray | None = None
    lin_stage: np.ndarray | None = None
    lin_coeff: np.ndarray | None = None
    lin_lower: np.ndarray | None = None
    tool_stage: np.ndarray | None = None
    tool_coeff: np.ndarray | None = None
    tool_lower: np.ndarray | None = None
    rate: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    Q_factor: np.ndarray | None = None
    input_map: np.ndarray | None = None
    scalar: np.ndarray | None = None
    input_cost: np.ndarray | None = None

    @property
    def clearance(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The clearance rows ``(stage, coefficient, lower)``, None without obstacles."""
        if self.lin_stage is None or self.lin_coeff is None or self.lin_lower is None:
            return None
        return self.lin_stage, self.lin_coeff, self.lin_lower


@dataclass(frozen=True)
class Prediction:
    """``δx_{i+1} = psi_i + Psi_i θ`` for i = 0..N−1."""

    Psi: np.ndarray  # (N, nx, ntheta)
    psi: np.ndarray  # (N, nx)


@dataclass(frozen=True)
class Condensed:
    """One horizon condensed: its prediction and its cost in ``θ`` alone,
    ``θᵀ H θ + 2 fᵀ θ`` + constant (``H`` (ntheta, ntheta), ``f`` (ntheta,))."""

    prediction: Prediction
    H: np.ndarray
    f: np.ndarray

    def qp(self, prob: LTVProblem, input_rows: np.ndarray | None = None) -> QP:
        """The QP of ``prob`` (:func:`assemble`)."""
        return assemble(prob, self.prediction, self.H, self.f, input_rows)


def predict(prob: LTVProblem) -> Prediction:
    """Condensed prediction matrices by the forward recursion.

    ``[Ψ_{i+1} | ψ_{i+1}] = A_i [Ψ_i | ψ_i] + [B_i Φ_i | r_i]``, one product per stage.
    """
    N, nx, nu = prob.B.shape
    ntheta = prob.Phi.shape[1]
    drive = np.concatenate(
        (np.matmul(prob.B, prob.Phi.reshape(N, nu, ntheta)), prob.r[:, :, None]), axis=2
    )
    out = np.empty((N, nx, ntheta + 1))
    out[0] = drive[0]
    out[0, :, -1] += prob.A[0] @ prob.dx0
    for i in range(1, N):
        np.matmul(prob.A[i], out[i - 1], out=out[i])
        out[i] += drive[i]
    return Prediction(out[:, :, :ntheta], out[:, :, ntheta])


def cost(prob: LTVProblem, pred: Prediction) -> tuple[np.ndarray, np.ndarray]:
    """``(H_θ, f_θ)`` of the cost in ``θ`` alone, ``θᵀ H_θ θ + 2 f_θᵀ θ`` + constant (what
    ``condense.c`` computes in one call)."""
    N, nx, nu = prob.B.shape
    ntheta = prob.Phi.shape[1]
    w = prob.w
    # state cost: sum_i w_i (psi_i + Psi_i θ)ᵀ Q_i (psi_i + Psi_i θ), as 2-D BLAS products
    QPsi = np.matmul(prob.Q * w[:, None, None], pred.Psi).reshape(N * nx, ntheta)
    H_theta = pred.Psi.reshape(N * nx, ntheta).T @ QPsi
    psi = pred.psi if prob.x_target is None else pred.psi - prob.x_target
    f_theta = QPsi.T @ psi.ravel()
    # input effort and rate: sum_i w_i [δu_iᵀ R δu_i + (δu_i − δu_{i−1})ᵀ R_Δ (δu_i − δu_{i−1})]
    Phi3 = prob.Phi.reshape(N, nu, ntheta)
    DPhi3 = Phi3.copy()
    DPhi3[1:] -= Phi3[:-1]
    wR = np.matmul(prob.R * w[:, None, None], Phi3).reshape(N * nu, ntheta)
    wRr = np.matmul(prob.R_rate * w[:, None, None], DPhi3).reshape(N * nu, ntheta)
    H_theta += prob.Phi.T @ wR + DPhi3.reshape(N * nu, ntheta).T @ wRr
    f_theta -= wRr[:nu].T @ prob.du_prev
    return H_theta, f_theta


def condense(prob: LTVProblem, prediction: Prediction | None = None) -> QP:
    """Build the dense QP in ``z = (θ, ε_state, ε_clearance, ε_tool, ε_rate)``."""
    pred = prediction or predict(prob)
    return assemble(prob, pred, *cost(prob, pred))


def assemble(
    prob: LTVProblem,
    pred: Prediction,
    H_theta: np.ndarray,
    f_theta: np.ndarray,
    input_rows: np.ndarray | None = None,
) -> QP:
    """The QP of :func:`condense` from the prediction and the cost in ``θ``, with the hard
    input bounds of ``input_rows`` only (indices into the stacked ``δU``; None: all)."""
    nt = prob.Phi.shape[1]
    nz = nt + SLACKS
    H = np.zeros((nz, nz))
    H[:nt, :nt] = H_theta + H_theta.T  # twice the cost's symmetric part
    H[range(nt, nz), range(nt, nz)] = 2.0 * prob.slack_weight
    f = np.full(nz, prob.slack_linear)
    f[:nt] = 2.0 * f_theta
    # rows: hard input bounds (the kept stages' inputs); soft two-sided: state bounds (slack
    # column nt), input rates (nt + 3); soft one-sided: clearance (nt + 1), tool speed (nt + 2)
    keep = slice(None) if input_rows is None else input_rows
    Phi = prob.Phi[keep]
    stage, index = prob.state_rows[:, 0], prob.state_rows[:, 1]
    soft = [
        (slack, row_stage, coeff, lower)
        for slack, (row_stage, coeff, lower) in enumerate(
            (
                (prob.lin_stage, prob.lin_coeff, prob.lin_lower),
                (prob.tool_stage, prob.tool_coeff, prob.tool_lower),
            ),
            start=nt + 1,
        )
        if row_stage is not None and coeff is not None and lower is not None and len(row_stage)
    ]
    n_rate = 0 if prob.rate is None else len(prob.rate[1])
    m = len(Phi) + 2 * len(stage) + sum(len(row[1]) for row in soft) + 2 * n_rate
    A, lb, ub = np.zeros((m, nz)), np.full(m, -np.inf), np.full(m, np.inf)
    A[: len(Phi), :nt] = Phi
    lb[: len(Phi)], ub[: len(Phi)] = prob.du_lb.ravel()[keep], prob.du_ub.ravel()[keep]
    offset = pred.psi[stage, index]
    state = (pred.Psi[stage, index, :], prob.state_lb - offset, prob.state_ub - offset)
    row = _two_sided((A, lb, ub), len(Phi), state, nt)
    for slack, row_stage, coeff, lower in soft:
        rows = slice(row, row + len(row_stage))
        A[rows, :nt] = np.einsum("rx,rxt->rt", coeff, pred.Psi[row_stage])
        A[rows, slack] = 1.0
        lb[rows] = lower - np.einsum("rx,rx->r", coeff, pred.psi[row_stage])
        row = rows.stop
    if prob.rate is not None:
        _two_sided((A, lb, ub), row, prob.rate, nt + 3)
    z_lb = np.zeros(nz)
    z_lb[:nt] = -np.inf
    return QP(H, f, A, lb, ub, z_lb, np.full(nz, np.inf))


def _two_sided(
    qp_rows: tuple[np.ndarray, np.ndarray, np.ndarray],
    row: int,
    rows: tuple[np.ndarray, np.ndarray, np.ndarray],
    slack: int,
) -> int:
    """Write ``lower ≤ coeff θ ≤ upper``, softened by slack column ``slack``, as two one-sided
    rows each from row ``row`` of ``qp_rows = (A, lb, ub)``: ``coeff θ − ε ≤ upper`` and
    ``coeff θ + ε ≥ lower``; the next free row."""
    A, lb, ub = qp_rows
    coeff, lower, upper = rows
    n, nt = coeff.shape
    above, below = slice(row, row + n), slice(row + n, row + 2 * n)
    A[above, :nt] = A[below, :nt] = coeff
    A[above, slack], A[below, slack] = -1.0, 1.0
    ub[above], lb[below] = upper, lower
    return below.stop

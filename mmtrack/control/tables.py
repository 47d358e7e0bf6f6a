"""Tables the LTV-MPC (and the NMPC) build once per reference sample: stage weights and
the input map to acceleration coordinates."""

from __future__ import annotations

import numpy as np

from mmtrack.control.config import MPCWeights
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout, state_to_tangent


def stage_weight(
    robot: RobotModel, L: StateLayout, x: np.ndarray, W: MPCWeights, in_window: bool
) -> np.ndarray:
    """``Q`` (nx, nx) of the state deviation at reference state ``x``: the EE pose error
    through the EE Jacobian (× ``grasp_factor`` inside a grasp/place window) plus the
    state's own diagonal."""
    J = robot.ee_jacobian(x[:3], x[L.q])  # (6, 3 + n), base columns in the body frame
    C = J @ state_to_tangent(L, x)
    factor = W.grasp_factor if in_window else 1.0
    We = factor * np.diag([W.ee_position] * 3 + [W.ee_orientation] * 3)
    diag = np.concatenate(
        (
            [W.base_position] * 2,
            [W.base_heading],
            [W.base_twist] * 2,
            [W.joint_position] * L.n,
            [W.joint_velocity] * L.n,
        )
    )
    return C.T @ We @ C + np.diag(diag)


def input_map(robot: RobotModel, L: StateLayout, x: np.ndarray) -> np.ndarray:
    """``S`` (nu, nu): the input correction in acceleration coordinates, ``δu = S δũ``.

    ``δũ = (δv̇, δω̇, δq̈)`` with ``δτ = M_qq δq̈ + M_qb δa_b`` at reference state ``x``, so
    the decision variables all act like accelerations: this removes the spread of the
    arm's inertias from the QP without changing the problem (on the straight plan the
    Hessian's condition number drops from ~10¹² to ~5·10⁶ and DAQP's iteration-limit
    failures, 14 % of the steps in raw torques, disappear).
    """
    M = robot.mass_matrix(x[:3], x[L.q])
    S = np.eye(L.nu)
    S[2:, 2:] = M[3:, 3:]
    S[2:, 0] = M[3:, 0]
    S[2:, 1] = M[3:, 2]
    return S


def input_cost(S: np.ndarray, R: np.ndarray, R_rate: np.ndarray) -> np.ndarray:
    """``(S_jᵀ R S_j, S_jᵀ R_Δ S_j, S_jᵀ R_Δ S_{j−1})`` (K, 3, nu, nu) of the input maps ``S``
    (K, nu, nu) along a reference: the input weights in acceleration coordinates (the last
    zero at j = 0)."""
    ST = S.transpose(0, 2, 1)
    cost = np.zeros((len(S), 3, *R.shape))
    cost[:, 0], cost[:, 1] = ST @ R @ S, ST @ R_rate @ S
    cost[1:, 2] = ST[1:] @ R_rate @ S[:-1]
    return cost


def cholesky_factors(Q: np.ndarray) -> np.ndarray | None:
    """The upper Cholesky factors ``U`` (K, n, n) of the weights ``Q = UᵀU`` (K, n, n); None
    when some ``Q`` is only semi-definite (a zero weight)."""
    try:
        return np.linalg.cholesky(Q).transpose(0, 2, 1)
    except np.linalg.LinAlgError:
        return None

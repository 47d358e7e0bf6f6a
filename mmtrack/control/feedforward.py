"""The reference made consistent with the controller's zero-order hold, before tracking.

The reference's inputs ``U_j`` are its inverse dynamics at the samples. Held over a control
period (the zero-order hold every MPC here predicts with) they do not bring the model from
``X_j`` to ``X_{j+1}``: on the shipped plans the residual ``r_j = F(X_j, U_j) − X_{j+1}``
is ~1e-5 rad on the joints and ~1e-4 rad/s on their speeds, every period. An MPC whose
inputs are a few basis functions over its horizon cannot cancel a residual that changes
every period, and every MPC's input cost pulls it back towards the inconsistent ``U``: that
was the default's nominal tracking error (0.016–0.017 mm EE RMS, the NMPC's 0.0016–0.0019).

So once per reference the deviation model along it, ``δx_{j+1} = A_j δx_j + B_j δu_j + r_j``
(one RK4 step's exact Jacobians at every sample), is solved without constraints over the
whole reference for the input corrections that keep the model closest to it:

    min Σ_j δx_{j+1}ᵀ Q_{j+1} δx_{j+1} + δu_jᵀ (ε R) δu_j,   δx_0 = 0,

the tracking problem's own state weights, its input weight scaled by ``ε``
(``mpc.feedforward_effort``: small, the corrections are tiny), by the backward Riccati
recursion of a time-varying LQ problem with affine terms, then forward. The first input
is kept (the robot starts with it), and so is any the correction would take past the
actuator's bound (the retimed reference uses whole ranges). The MPCs expand
about ``(X + δX, U + δU)``: the best the held inputs can do along the reference. Long
references are solved in blocks (each with a look-ahead past its end that the next block
recomputes; the solution forgets its end within a few dozen periods), so memory does not
grow with the plan.
"""

from __future__ import annotations

import numpy as np

from mmtrack.control.linearize import rk4_step_jacobians
from mmtrack.model.state import state_difference
from mmtrack.sim.plant import Plant

BLOCK, LOOKAHEAD = 400, 100  # periods per block, and past its end
PIN, PIN_PASSES = 1e6, 4  # an input kept as planned: its weight × PIN; solves per block
MAX_CORRECTION = 0.1  # of an input's bound: a larger one is no hold inconsistency (kept as planned)


def affine_lq(
    A: np.ndarray, B: np.ndarray, r: np.ndarray, Q: np.ndarray, R: np.ndarray, x0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The minimizer of ``Σ_j x_{j+1}ᵀ Q_j x_{j+1} + u_jᵀ R_j u_j`` subject to
    ``x_{j+1} = A_j x_j + B_j u_j + r_j`` from ``x_0 = x0``: states (n + 1, nx) and inputs
    (n, nu). ``A, B, r, Q, R`` stage-major, (n, …); every ``R_j`` positive definite."""
    n, nx = r.shape
    nu = B.shape[2]
    P, p = np.zeros((nx, nx)), np.zeros(nx)  # cost-to-go x'Px + 2p'x after the last stage
    gain, offset = np.empty((n, nu, nx)), np.empty((n, nu))
    for j in range(n - 1, -1, -1):
        S, s = Q[j] + P, p
        SB = S @ B[j]
        G = R[j] + B[j].T @ SB
        solved = np.linalg.solve(G, np.column_stack((SB.T @ A[j], SB.T @ r[j] + B[j].T @ s)))
        gain[j], offset[j] = -solved[:, :nx], -solved[:, nx]
        closed = A[j] + B[j] @ gain[j]
        P = A[j].T @ S @ closed
        P = 0.5 * (P + P.T)
        p = A[j].T @ (S @ (B[j] @ offset[j] + r[j]) + s)
    X, U = np.empty((n + 1, nx)), np.empty((n, nu))
    X[0] = x0
    for j in range(n):
        U[j] = gain[j] @ X[j] + offset[j]
        X[j + 1] = A[j] @ X[j] + B[j] @ U[j] + r[j]
    return X, U


def consistent_reference(
    model: Plant,
    X: np.ndarray,
    U: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    dt: float,
    length: int | None = None,
    block: int = BLOCK,
    lookahead: int = LOOKAHEAD,
) -> tuple[np.ndarray, np.ndarray]:
    """``(X + δX, U + δU)`` of the reference ``X`` (n + 1, nx), ``U`` (n + 1, nu; the last
    one held) for ``model`` (its input bounds) with period ``dt`` [s], state weights ``Q``
    (n + 1, nx, nx) and diagonal input weight ``R`` (nu, nu): the problem above, solved in
    blocks. The first input is kept (the robot starts with it), and so is every input the
    correction would take past its bound (the reference uses the whole range there: the
    problem is solved again with that entry pinned, up to :data:`PIN_PASSES` times).
    ``length``: refine only the first ``length`` samples and hold their last correction
    after them (a reference extended at rest: the extension does not change the rest).
    A correction beyond :data:`MAX_CORRECTION` of an input's bound means the reference is
    not a motion the held inputs nearly follow (a jump, a cut in motion): then the
    reference is returned as planned."""
    n = min(len(X), length or len(X)) - 1
    dX, dU = np.zeros_like(X), np.zeros_like(U)
    for start in range(0, n, block):
        stop, end = min(n, start + block), min(n, start + block + lookahead)
        A, B, r = _linearize(model, X[start : end + 1], U[start:end], dt)
        weights = np.tile(R, (end - start, 1, 1))
        if start == 0:
            weights[0] += PIN * R
        for _ in range(PIN_PASSES):
            states, inputs = affine_lq(A, B, r, Q[start + 1 : end + 1], weights, dX[start])
            over = np.abs(U[start:end] + inputs) > model.u_max
            over &= np.diagonal(weights, axis1=1, axis2=2) < PIN * np.diag(R)
            if not over.any():
                break
            stage, channel = np.nonzero(over)
            weights[stage, channel, channel] += PIN * R[channel, channel]
        dX[start + 1 : stop + 1] = states[1 : stop - start + 1]
        dU[start:stop] = inputs[: stop - start]
    dX[n + 1 :], dU[n:] = dX[n], dU[n - 1]
    if (np.abs(dU) > MAX_CORRECTION * model.u_max).any():
        return X, U
    return X + dX, U + dU


def _linearize(
    model: Plant, X: np.ndarray, U: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, r)`` of one RK4 step at every sample ``(X_j, U_j)``, ``r_j`` its residual."""
    n, nx, nu = len(U), X.shape[1], U.shape[1]
    A, B, r = np.empty((n, nx, nx)), np.empty((n, nx, nu)), np.empty((n, nx))
    for j in range(n):
        x_next, A[j], B[j] = rk4_step_jacobians(model, X[j], U[j], dt)
        r[j] = state_difference(x_next, X[j + 1])
    return A, B, r

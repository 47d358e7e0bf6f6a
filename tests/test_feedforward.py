"""The zero-order-hold-consistent reference: the Riccati solution of the affine LQ problem
against the same problem solved densely, the blocks against one solve of the whole
reference, and what it is for (the held inputs reach the reference samples far more
closely; the default tracks the shipped plans as precisely as the NMPC)."""

import numpy as np
import pytest
import scipy.linalg

from mmtrack.control.config import MPCConfig
from mmtrack.control.feedforward import _linearize, affine_lq, consistent_reference
from mmtrack.control.problem import TrackingProblem
from mmtrack.sim.plant import Plant, PlantConfig


@pytest.mark.parametrize("seed", range(3))
def test_riccati_solution_is_the_dense_least_squares_one(seed):
    rng = np.random.default_rng(seed)
    n, nx, nu = 7, 4, 2
    A = np.eye(nx) + 0.3 * rng.standard_normal((n, nx, nx))
    B = rng.standard_normal((n, nx, nu))
    r, x0 = rng.standard_normal((n, nx)), rng.standard_normal(nx)
    L = rng.standard_normal((n, nx, nx))
    Q = np.einsum("jab,jcb->jac", L, L) + 0.1 * np.eye(nx)
    R = np.array([np.diag(rng.uniform(0.1, 1.0, nu)) for _ in range(n)])  # one per stage
    X, U = affine_lq(A, B, r, Q, R, x0)
    # dense: x_{j+1} = c_j + Σ_{i≤j} M_{j,i} u_i, cost Σ |x_{j+1}|²_Q + |u|²_R
    M, c = np.zeros((n, nx, n * nu)), np.zeros((n, nx))
    x, Mx = x0, np.zeros((nx, n * nu))
    for j in range(n):
        Mx = A[j] @ Mx
        Mx[:, j * nu : (j + 1) * nu] += B[j]
        x = A[j] @ x + r[j]
        M[j], c[j] = Mx, x
    H = sum(M[j].T @ Q[j] @ M[j] for j in range(n)) + scipy.linalg.block_diag(*R)
    g = sum(M[j].T @ Q[j] @ c[j] for j in range(n))
    u = np.linalg.solve(H, -g)
    np.testing.assert_allclose(U.ravel(), u, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(X[1:], c + M @ u, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(X[0], x0)


def _problem(robot, reference):
    return TrackingProblem(robot, reference, MPCConfig(), None)


def _cost(problem, X, U, R):
    dX, dU = X - problem.X[: len(X)], U - problem.U[: len(U)]
    return np.einsum("ja,jab,jb->", dX[1:], problem.Q[1 : len(X)], dX[1:]) + np.einsum(
        "ja,ab,jb->", dU[:-1], R, dU[:-1]
    )


def test_blocks_cost_about_one_solve_of_the_whole_reference(robot, straight_reference):
    """Short blocks (80 periods, 60 of look-ahead) against one solve of 300 periods: as
    consistent with the hold, at a cost within 10 % of the optimum (the arm's redundancy
    is weighted weakly, so the solution does not forget its end within a block)."""
    problem = _problem(robot, straight_reference)
    model = Plant(robot, PlantConfig(saturate=False))
    X, U, Q, R = problem.X[:301], problem.U[:301], problem.Q[:301], 0.01 * problem.R
    whole = consistent_reference(model, X, U, Q, R, problem.dt, block=1000)
    blocks = consistent_reference(model, X, U, Q, R, problem.dt, block=80, lookahead=60)
    optimum = _cost(problem, *whole, R)
    assert optimum <= _cost(problem, *blocks, R) <= 1.1 * optimum
    _, _, planned = _linearize(model, X, U[:-1], problem.dt)
    _, _, residual = _linearize(model, blocks[0], blocks[1][:-1], problem.dt)
    assert np.abs(residual).max() < 1e-3 * np.abs(planned).max()


def test_refined_reference_is_consistent_with_the_hold(robot, straight_reference):
    """Under its corrected held inputs the model goes from each refined sample to the next
    (to second order: ≥ 1000× closer than the inverse dynamics reach the planned samples)
    without an input past its bound,
    and the end-effector of the refined states stays within 0.01 mm of the planned one."""
    problem = _problem(robot, straight_reference)
    model = Plant(robot, PlantConfig(saturate=False))
    X, U = consistent_reference(
        model, problem.X, problem.U, problem.Q, 0.01 * problem.R, problem.dt
    )
    _, _, planned = _linearize(model, problem.X, problem.U[:-1], problem.dt)
    _, _, refined = _linearize(model, X, U[:-1], problem.dt)
    assert np.abs(refined).max() < 1e-3 * np.abs(planned).max()
    # the first input is kept; none is taken past its bound (the reference uses whole ranges)
    bound = np.maximum(model.u_max, np.abs(problem.U))
    assert np.all(np.abs(U) <= bound + 1e-6 * model.u_max)
    np.testing.assert_allclose(U[0], problem.U[0], rtol=0, atol=1e-6 * model.u_max.max())
    assert (np.abs(problem.U) >= 0.999 * model.u_max).any()  # the bounds were in play
    L = problem.layout
    ee = [robot.ee_pose(x[L.pose], x[L.q]).translation for x in (*X[::10], *problem.X[::10])]
    half = len(ee) // 2
    assert np.linalg.norm(np.array(ee[:half]) - np.array(ee[half:]), axis=1).max() < 1e-5


def test_default_tracks_the_nominal_plan_ten_times_closer(robot, straight_reference):
    """Closed loop, nominal, the default LTV-MPC: with the consistent reference the EE RMS
    is below 1 µm and ≥ 10× below its value with the planned inverse dynamics held."""
    from mmtrack.control.factory import ltv_mpc
    from mmtrack.report.statistics import summarize
    from mmtrack.sim.loop import simulate

    plant = Plant(robot, PlantConfig())
    rms = {}
    for effort in (0.01, None):
        controller = ltv_mpc(robot, MPCConfig(feedforward_effort=effort))
        run = simulate(robot, plant, straight_reference, controller)
        rms[effort] = summarize(robot, run).errors.ee_pos_rms_mm
    assert rms[0.01] < 1e-3 and rms[0.01] < 0.1 * rms[None], rms


def test_avoiding_basis_is_used_while_an_obstacle_is_near(robot, straight_reference):
    """``avoid_basis_size``: the QP's coefficients are p = 8 per channel until a known
    obstacle comes within the clearance activation of the horizon's reference, then 4; an
    obstacle known but far from the horizon changes nothing."""
    from mmtrack.control.solvers.ltv_qp import LTVQPSolver
    from mmtrack.model.collision import Obstacle

    config = MPCConfig(basis_size=8, knot_growth=1.3, avoid_basis_size=4)
    model = Plant(robot, PlantConfig(saturate=False))
    problem = TrackingProblem(robot, straight_reference, config, model)
    solver = LTVQPSolver(model, config)
    solver.reset(problem)
    nx, nu = model.layout.nx, model.layout.nu
    ahead = problem.X[config.horizon // 2, :2]
    sizes = []
    for obstacle in ((9.0, 9.0), (ahead[0], ahead[1] + 0.7), None):
        horizon = solver._horizon_model(problem, 0, np.zeros(nx))
        qp = solver._qp_problem(problem, 0, np.zeros(nx), problem.U[0], horizon)
        sizes.append(qp.Phi.shape[1] // nu)
        assert solver.solve(problem, 0, problem.X[0], problem.U[0], np.zeros(nx)).ok
        if obstacle is not None:
            problem.add_obstacle(Obstacle(position=(*obstacle, 0.5), radius=0.1))
    assert sizes == [8, 8, 4]
    with pytest.raises(ValueError, match="avoid_basis_size"):
        MPCConfig(avoid_basis_size=41)
    with pytest.raises(ValueError, match="avoid_basis_size"):
        MPCConfig(basis="identity", basis_size=40, avoid_basis_size=4)


def test_reference_cut_in_motion_is_refined_up_to_the_cut(robot, straight_reference):
    """A reference that ends in motion is held at rest past its end (a jump no held input
    follows): the refinement stops at the cut (the corrections stay small, the hold keeps
    the planned states), and a correction that large anywhere leaves the reference as
    planned."""
    from .test_simulate import truncated

    reference = truncated(straight_reference, 2.0)
    model = Plant(robot, PlantConfig(saturate=False))
    planned = _problem(robot, reference)
    refined = TrackingProblem(robot, reference, MPCConfig(), model)
    K = len(reference.t)
    assert np.abs(refined.U - planned.U).max(axis=0).max() < 0.01 * model.u_max.max()
    assert not np.array_equal(refined.U[:K], planned.U[:K])
    jump = planned.X.copy()
    jump[K:, 3] += 0.5  # the base speed jumps by 0.5 m/s after the cut
    X, U = consistent_reference(model, jump, planned.U, planned.Q, 0.01 * planned.R, planned.dt)
    np.testing.assert_array_equal(U, planned.U)
    np.testing.assert_array_equal(X, jump)

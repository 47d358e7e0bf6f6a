"""Real-time iteration: its stage-wise QP solved by HPIPM, and the SQP step's fixed point."""

import dataclasses

import numpy as np
import pytest

from mmtrack.control.config import MPCConfig, NMPCConfig
from mmtrack.control.factory import nmpc
from mmtrack.control.ocp_qp import OCPQP, HPIPMSolver, OCPDims
from mmtrack.control.qp import QP, QPSolver
from mmtrack.model.state import reference_trajectory

N = 6
RTI = NMPCConfig(solver="rti", hessian="gauss_newton", tolerance=1e-9)


def _random_qp(rng: np.random.Generator, d: OCPDims) -> OCPQP:
    N, nx, nu, ng = d.N, d.nx, d.nu, d.ng
    M = rng.standard_normal((N + 1, nx + nu, nx + nu))
    H = np.einsum("kij,klj->kil", M, M) / (nx + nu) + 0.1 * np.eye(nx + nu)
    x_lb, x_ub = np.full((N + 1, nx), -np.inf), np.full((N + 1, nx), np.inf)
    x_lb[0] = x_ub[0] = 0.3 * rng.standard_normal(nx)
    return OCPQP(
        A=np.eye(nx) + 0.1 * rng.standard_normal((N, nx, nx)),
        B=0.3 * rng.standard_normal((N, nx, nu)),
        b=0.1 * rng.standard_normal((N, nx)),
        Q=H[:, :nx, :nx],
        S=H[:N, nx:, :nx],
        R=H[:N, nx:, nx:],
        q=rng.standard_normal((N + 1, nx)),
        r=rng.standard_normal((N, nu)),
        C=rng.standard_normal((N, ng, nx)),
        D=rng.standard_normal((N, ng, nu)),
        lg=np.full((N, ng), -0.5),
        ug=np.full((N, ng), np.inf),
        x_lb=x_lb,
        x_ub=x_ub,
        u_lb=np.full((N, nu), -0.4),
        u_ub=np.full((N, nu), 0.4),
    )


def _dense(qp: OCPQP, d: OCPDims) -> tuple[QP, np.ndarray, np.ndarray]:
    """The same QP over w = (x_1 … x_N, u_0 … u_{N−1}) eliminating nothing: dynamics as
    equality rows; the indices of the states and inputs in w."""
    N, nx, nu = d.N, d.nx, d.nu
    xi = np.arange(N * nx).reshape(N, nx)
    ui = N * nx + np.arange(N * nu).reshape(N, nu)
    n = N * (nx + nu)
    H, f = np.zeros((n, n)), np.zeros(n)
    x0 = qp.x_lb[0]
    rows, lb, ub = [], [], []
    for k in range(N):
        u = ui[k]
        H[np.ix_(u, u)] += qp.R[k]
        f[u] += qp.r[k] + qp.S[k] @ x0 * (k == 0)
        if k:
            x = xi[k - 1]
            H[np.ix_(x, x)] += qp.Q[k]
            H[np.ix_(u, x)] += qp.S[k]
            H[np.ix_(x, u)] += qp.S[k].T
            f[x] += qp.q[k]
        gap = np.zeros((nx, n))  # A x_k + B u_k − x_{k+1} = −b
        gap[:, u], gap[:, xi[k]] = qp.B[k], -np.eye(nx)
        row = np.zeros((d.ng, n))
        row[:, u] = qp.D[k]
        const_gap, const_row = qp.b[k].copy(), np.zeros(d.ng)
        if k:
            gap[:, xi[k - 1]], row[:, xi[k - 1]] = qp.A[k], qp.C[k]
        else:
            const_gap += qp.A[0] @ x0
            const_row += qp.C[0] @ x0
        rows += [gap, row]
        lb += [-const_gap, qp.lg[k] - const_row]
        ub += [-const_gap, qp.ug[k] - const_row]
    H[np.ix_(xi[-1], xi[-1])] += qp.Q[N]
    f[xi[-1]] += qp.q[N]
    inf = np.full(N * nx, np.inf)
    dense = QP(
        H=H,
        f=f,
        A=np.vstack(rows),
        lb=np.concatenate(lb),
        ub=np.concatenate(ub),
        z_lb=np.concatenate((-inf, qp.u_lb.ravel())),
        z_ub=np.concatenate((inf, qp.u_ub.ravel())),
    )
    return dense, xi, ui


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hpipm_solves_the_stage_wise_qp_as_a_dense_solver_does(seed):
    d = OCPDims(N=5, nx=4, nu=3, ng=2)
    qp = _random_qp(np.random.default_rng(seed), d)
    result = HPIPMSolver(d, tolerance=1e-10).solve(qp)
    dense, xi, ui = _dense(qp, d)
    reference = QPSolver("daqp").solve(dense)
    assert result.ok and reference.ok
    np.testing.assert_allclose(result.x[1:], reference.z[xi], atol=1e-6)
    np.testing.assert_allclose(result.u, reference.z[ui], atol=1e-6)
    assert (np.abs(result.u) > 0.4 - 1e-6).any()  # some input bound active: a real test


def test_each_solve_reads_its_own_values():
    """The buffers are read anew every call (a stale first solution was once returned)."""
    d = OCPDims(N=5, nx=4, nu=3, ng=2)
    qp = _random_qp(np.random.default_rng(3), d)
    solver = HPIPMSolver(d)
    x_lb, x_ub = qp.x_lb.copy(), qp.x_ub.copy()
    x_lb[0] += 0.1
    x_ub[0] += 0.1
    moved = dataclasses.replace(qp, x_lb=x_lb, x_ub=x_ub)
    first, second, again = solver.solve(qp), solver.solve(moved), solver.solve(qp)
    np.testing.assert_allclose(second.x[0], x_lb[0])
    np.testing.assert_allclose(again.u, first.u, atol=1e-12)
    assert np.abs(second.u - first.u).max() > 1e-3
    fresh = HPIPMSolver(d).solve(moved)
    np.testing.assert_allclose(second.u, fresh.u, atol=1e-12)


def test_an_infeasible_qp_is_reported_not_returned_as_a_solution():
    d = OCPDims(N=5, nx=4, nu=3, ng=2)
    qp = _random_qp(np.random.default_rng(4), d)
    impossible = dataclasses.replace(qp, lg=np.full((d.N, d.ng), 1e3))  # rows out of reach
    result = HPIPMSolver(d, max_iterations=30).solve(impossible)
    assert not result.ok and "residual" in result.status


@pytest.fixture(scope="module")
def pair(robot, straight_reference):
    config = MPCConfig(horizon=N)
    built = {}
    for name, options in {
        "rti": RTI,
        "ipopt": NMPCConfig(hessian="gauss_newton", tolerance=1e-10),
    }.items():
        controller = nmpc(robot, config, options)
        controller.reset(straight_reference)
        built[name] = controller
    return built


def test_the_converged_nmpc_is_the_sqp_step_fixed_point(pair):
    """From the NLP's optimum the Gauss–Newton step is zero: the RTI linearized about the
    converged NMPC's solution returns it, while from the reference (its first step) it is
    one step away."""
    rti, ipopt = pair["rti"], pair["ipopt"]
    problem = ipopt.problem
    X, U = reference_trajectory(problem.reference)
    k = len(X) // 2
    x = X[k].copy()
    x[1] += 0.005  # 5 mm sideways and 5 mrad on the shoulder: a curved optimum
    x[6] += 0.005
    d = np.zeros(problem.layout.nx)
    optimum = ipopt.solver.solve(problem, k, x, U[k - 1], d)
    assert optimum.ok and optimum.dX is not None
    dU = np.array(ipopt.solver._solution[1]) - problem.U[k : k + N]
    dX = np.vstack((x - problem.X[k], optimum.dX))
    rti.solver.reset(rti.problem)
    first = rti.solver.solve(rti.problem, k, x, U[k - 1], d)
    rti.solver.start_from(dX, dU)
    fixed = rti.solver.solve(rti.problem, k, x, U[k - 1], d)
    scale = problem.u_max
    assert first.ok and fixed.ok
    # the cost is flat along some joint-speed directions (weight 0.1): solvers stopping at
    # their tolerances part there by ~1e-3 rad/s, the inputs by ~1e-5 of their range
    off_first = np.max(np.abs(first.u - optimum.u) / scale)
    off_fixed = np.max(np.abs(fixed.u - optimum.u) / scale)
    assert off_fixed < 5e-5 and off_first > 20 * off_fixed

"""Condensed MPC QP against known solutions: LQR/Riccati, p = N reduction, solver agreement."""

import numpy as np
import pytest

from mmtrack.control.basis import input_basis, scalar_basis
from mmtrack.control.condense import SLACKS, LTVProblem, condense
from mmtrack.control.qp import SOLVERS, QPSolver

NX, NU, N = 4, 2, 20


def lti(rng):
    A = np.eye(NX) + 0.1 * rng.normal(size=(NX, NX))
    B = 0.1 * rng.normal(size=(NX, NU))
    return A, B


def problem(
    A,
    B,
    Q,
    R,
    *,
    N=N,
    Phi=None,
    w=None,
    du_bound=np.inf,
    rows=None,
    slb=None,
    sub=None,
    R_rate=None,
    dx0=None,
    du_prev=None,
):
    rows = np.zeros((0, 2), dtype=int) if rows is None else rows
    return LTVProblem(
        A=np.repeat(A[None], N, 0),
        B=np.repeat(B[None], N, 0),
        r=np.zeros((N, NX)),
        Q=np.repeat(Q[None], N, 0),
        R=R,
        R_rate=np.zeros((NU, NU)) if R_rate is None else R_rate,
        w=np.ones(N) if w is None else w,
        Phi=np.eye(N * NU) if Phi is None else Phi,
        dx0=np.ones(NX) if dx0 is None else dx0,
        du_prev=np.zeros(NU) if du_prev is None else du_prev,
        du_lb=np.full((N, NU), -du_bound),
        du_ub=np.full((N, NU), du_bound),
        state_rows=rows,
        state_lb=np.zeros(len(rows)) if slb is None else slb,
        state_ub=np.zeros(len(rows)) if sub is None else sub,
    )


def riccati_first_gain(A, B, Q, R, N):
    """Finite-horizon LQR with stage cost on x_1..x_N and u_0..u_{N-1} (no terminal cost)."""
    P = Q.copy()  # weight of x_N
    for _ in range(N - 1):  # down to P_1
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        P = Q + A.T @ P @ (A - B @ K)
    return np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)


def test_unconstrained_lti_matches_riccati():
    rng = np.random.default_rng(0)
    A, B = lti(rng)
    Q, R = np.diag(rng.uniform(1, 3, NX)), np.diag(rng.uniform(0.1, 1, NU))
    x0 = rng.normal(size=NX)
    qp = condense(problem(A, B, Q, R, dx0=x0))
    z = np.linalg.solve(qp.H, -qp.f)  # unconstrained optimum
    u0 = z[:NU]
    np.testing.assert_allclose(u0, -riccati_first_gain(A, B, Q, R, N) @ x0, rtol=1e-9, atol=1e-12)
    result = QPSolver("daqp").solve(qp)
    assert result.ok
    np.testing.assert_allclose(result.z[:NU], u0, rtol=1e-7, atol=1e-9)


def test_identity_basis_equals_full_linear_basis():
    rng = np.random.default_rng(1)
    A, B = lti(rng)
    Q, R = np.eye(NX), 0.1 * np.eye(NU)
    kwargs = dict(
        du_bound=0.5,
        rows=np.array([[5, 0], [10, 1]]),
        slb=np.array([-0.1, -0.1]),
        sub=np.array([0.1, 0.1]),
        R_rate=0.05 * np.eye(NU),
        du_prev=np.array([0.2, -0.1]),
    )
    full = condense(problem(A, B, Q, R, Phi=input_basis("identity", N, N, NU), **kwargs))
    knots = condense(problem(A, B, Q, R, Phi=input_basis("linear", N, N, NU), **kwargs))
    np.testing.assert_allclose(full.H, knots.H, atol=1e-12)
    np.testing.assert_allclose(full.f, knots.f, atol=1e-12)
    solver = QPSolver("daqp")
    np.testing.assert_allclose(solver.solve(full).z, solver.solve(knots).z, atol=1e-9)


def test_parametrized_solution_is_the_restricted_optimum():
    rng = np.random.default_rng(2)
    A, B = lti(rng)
    Q, R = np.eye(NX), 0.1 * np.eye(NU)
    Phi = input_basis("linear", N, 4, NU)
    qp = condense(problem(A, B, Q, R, Phi=Phi))
    theta = np.linalg.solve(qp.H, -qp.f)[:-SLACKS]

    # the same cost evaluated by brute-force simulation is minimal at theta
    def cost(th):
        x, J, dU = np.ones(NX), 0.0, Phi @ th
        for i in range(N):
            u = dU[i * NU : (i + 1) * NU]
            x = A @ x + B @ u
            J += x @ Q @ x + u @ R @ u
        return J

    base = cost(theta)
    for k in range(theta.size):
        d = np.zeros_like(theta)
        d[k] = 1e-4
        assert cost(theta + d) >= base - 1e-12 and cost(theta - d) >= base - 1e-12


def test_increasing_weights_stabilize_short_horizon():
    """Open-loop unstable plant, horizon 2, expensive input: with constant weights the
    receding-horizon loop is unstable (spectral radius 1.13), with the geometric profile
    w_i = 3^i (no terminal cost) it is stable (0.90)."""
    A = np.array([[1.66, 0.417], [-1.102, 1.026]])
    B = np.array([[0.684], [1.004]])
    Q, R = np.diag([0.955, 0.5]), np.array([[4.31]])

    def closed_loop_radius(w):
        Nh = len(w)
        Abig = np.zeros((Nh, 2, 2)) + A
        prob = LTVProblem(
            Abig,
            np.zeros((Nh, 2, 1)) + B,
            np.zeros((Nh, 2)),
            np.zeros((Nh, 2, 2)) + Q,
            R,
            np.zeros((1, 1)),
            np.asarray(w),
            np.eye(Nh),
            np.zeros(2),
            np.zeros(1),
            np.full((Nh, 1), -np.inf),
            np.full((Nh, 1), np.inf),
            np.zeros((0, 2), int),
            np.zeros(0),
            np.zeros(0),
        )
        K = []
        for j in range(2):
            e = np.zeros(2)
            e[j] = 1.0
            qp = condense(LTVProblem(**{**prob.__dict__, "dx0": e}))
            K.append(np.linalg.solve(qp.H, -qp.f)[0])
        return max(abs(np.linalg.eigvals(A + B @ np.array([K]))))  # u = K x

    assert closed_loop_radius(np.ones(2)) == pytest.approx(1.126, abs=2e-3)
    assert closed_loop_radius(3.0 ** np.arange(2)) == pytest.approx(0.899, abs=2e-3)


@pytest.mark.parametrize("kind", ["linear", "bspline", "laguerre"])
def test_bases_have_full_rank(kind):
    Phi = scalar_basis(kind, 40, 5)
    assert np.linalg.matrix_rank(Phi) == 5


@pytest.mark.parametrize("growth", [1.0, 1.3, 2.0])
def test_linear_knots_interpolate_and_grow(growth):
    """Hat functions on knots 0 = s_0 < … < s_{p−1} = N − 1 with s_{j+1} − s_j ∝ growth^j:
    a partition of unity that reproduces linear inputs exactly at those knots."""
    N, p = 40, 6
    Phi = scalar_basis("linear", N, p, knot_growth=growth)
    np.testing.assert_allclose(Phi.sum(axis=1), 1.0, atol=1e-12)
    knots = np.concatenate(([0.0], np.cumsum(growth ** np.arange(p - 1))))
    knots *= (N - 1) / knots[-1]
    np.testing.assert_allclose(Phi @ knots, np.arange(N), atol=1e-9)


def random_mpc_qp(rng, p=4):
    skew = rng.normal(size=(NX, NX))
    A = np.eye(NX) + 0.1 * (skew - skew.T) - 0.05 * np.eye(NX)  # lightly damped, like our plant
    B = 0.1 * rng.normal(size=(NX, NU))
    Q, R = np.eye(NX), 0.1 * np.eye(NU)
    rows = np.array([[i, j] for i in range(0, N, 2) for j in range(2)])
    return condense(
        problem(
            A,
            B,
            Q,
            R,
            Phi=input_basis("linear", N, p, NU),
            du_bound=0.3,
            rows=rows,
            slb=np.full(len(rows), -0.2),
            sub=np.full(len(rows), 0.2),
            dx0=rng.normal(size=NX),
        )
    )


@pytest.mark.parametrize("name", SOLVERS)
def test_solvers_agree_with_tight_reference(name):
    solver = QPSolver(name)
    reference = QPSolver("qpoases")
    rng = np.random.default_rng(5)
    for _ in range(5):
        qp = random_mpc_qp(rng)
        ref = reference.solve(qp)
        got = solver.solve(qp)
        assert ref.ok and got.ok, got.status

        def cost(z, qp=qp):
            return 0.5 * z @ qp.H @ z + qp.f @ z

        assert cost(got.z) <= cost(ref.z) + 1e-5 * max(1.0, abs(cost(ref.z)))
        Az = qp.A @ got.z
        assert np.all(Az <= qp.ub + 1e-5) and np.all(Az >= qp.lb - 1e-5)
        np.testing.assert_allclose(got.z[:NU], ref.z[:NU], atol=1e-4)

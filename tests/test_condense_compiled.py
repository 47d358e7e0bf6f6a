"""The compiled condensing kernel against the numpy condensing it replaces: the same
prediction and QP to rounding on every basis, with and without targets and extra rows;
chosen by ``MMTRACK_BACKEND``, numpy after a notice when it cannot be built."""

import numpy as np
import pytest

from mmtrack.control import condense_compiled
from mmtrack.control.basis import input_basis, scalar_basis
from mmtrack.control.condense import LTVProblem
from mmtrack.control.tables import input_cost
from mmtrack.errors import ConfigError
from mmtrack.model import compiled

NX, NU, N = 17, 8, 40


def random_problem(rng, kind="linear", p=4, growth=1.3, target=True, extra_rows=True):
    """A horizon shaped like the UR5's: input map mixing the channels, Q = CᵀC + diag."""
    size = N if kind == "identity" else p
    basis = input_basis(kind, N, size, NU, knot_growth=growth)
    M, Mr = rng.normal(size=(2, NU, NU))
    S = np.eye(NU) + 0.3 * rng.normal(size=(N, NU, NU))
    Phi = np.matmul(S, basis.reshape(N, NU, -1)).reshape(N * NU, -1)
    C = rng.normal(size=(N, 6, NX))
    Q = C.transpose(0, 2, 1) @ C + np.eye(NX)
    A = np.eye(NX) + 0.05 * rng.normal(size=(N, NX, NX))
    A[:, :3, 5:] = 0.0  # zeros like the base rows of the plant's Jacobian
    rows = np.array([[i, j] for i in range(0, N, 3) for j in (3, 9)])
    kwargs = {}
    if extra_rows:
        stage = rng.integers(0, N, 12)
        kwargs = {
            "lin_stage": stage,
            "lin_coeff": rng.normal(size=(12, NX)),
            "lin_lower": rng.normal(size=12),
            "tool_stage": stage[:5],
            "tool_coeff": rng.normal(size=(5, NX)),
            "tool_lower": rng.normal(size=5),
            "rate": (rng.normal(size=(6, Phi.shape[1])), -np.ones(6), np.ones(6)),
        }
    R, R_rate = M @ M.T + 0.1 * np.eye(NU), Mr @ Mr.T + 0.1 * np.eye(NU)  # any SPD weights
    return LTVProblem(
        A=A,
        B=rng.normal(size=(N, NX, NU)),
        r=1e-3 * rng.normal(size=(N, NX)),
        Q=Q,
        R=R,
        R_rate=R_rate,
        w=1.08 ** np.arange(N),
        Phi=Phi,
        dx0=rng.normal(size=NX),
        du_prev=rng.normal(size=NU),
        du_lb=-np.ones((N, NU)),
        du_ub=np.ones((N, NU)),
        state_rows=rows,
        state_lb=-np.ones(len(rows)),
        state_ub=np.ones(len(rows)),
        x_target=rng.normal(size=(N, NX)) if target else None,
        Q_factor=np.linalg.cholesky(Q).transpose(0, 2, 1),
        input_map=S,
        scalar=scalar_basis(kind, N, size, knot_growth=growth),
        input_cost=input_cost(S, R, R_rate),
        **kwargs,
    )


def assert_same(ours, theirs, prob):
    pred_a, qp_a, pred_b, qp_b = ours.prediction, ours.qp(prob), theirs.prediction, theirs.qp(prob)
    for a, b in (
        (pred_a.Psi, pred_b.Psi),
        (pred_a.psi, pred_b.psi),
        (qp_a.H, qp_b.H),
        (qp_a.f, qp_b.f),
        (qp_a.A, qp_b.A),
    ):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
    for a, b in ((qp_a.lb, qp_b.lb), (qp_a.ub, qp_b.ub), (qp_a.z_lb, qp_b.z_lb)):
        finite = np.isfinite(b)
        np.testing.assert_array_equal(finite, np.isfinite(a))
        np.testing.assert_allclose(a[finite], b[finite], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    ("kind", "p", "growth"),
    [
        ("linear", 4, 1.0),
        ("linear", 4, 1.3),
        ("linear", 7, 2.0),
        ("linear", 1, 1.0),
        ("bspline", 6, 1.0),
        ("laguerre", 5, 1.0),
        ("identity", N, 1.0),
    ],
)
def test_kernel_gives_the_numpy_qp(kind, p, growth, monkeypatch):
    kernel = condense_compiled.condenser()
    assert isinstance(kernel, condense_compiled.CompiledCondenser)
    numpy_condense = condense_compiled.numpy_condense
    rng = np.random.default_rng(p)
    for target, extra in ((True, True), (False, False)):
        prob = random_problem(rng, kind, p, growth, target, extra)
        with monkeypatch.context() as m:  # the kernel itself, not a hand-over to numpy
            m.setattr(condense_compiled, "numpy_condense", None)
            ours = kernel(prob)
        assert_same(ours, numpy_condense(prob), prob)


def test_kernel_on_a_smaller_arm_and_horizon():
    """Other sizes than the UR5's (nx = 11, nu = 5, N = 13: no multiple of the 8-column
    blocks), the same numbers."""
    rng = np.random.default_rng(7)
    nx, nu, n = 11, 5, 13
    Phi = input_basis("linear", n, 3, nu)
    S = np.repeat(np.eye(nu)[None], n, 0)
    prob = LTVProblem(
        A=np.eye(nx) + 0.1 * rng.normal(size=(n, nx, nx)),
        B=rng.normal(size=(n, nx, nu)),
        r=rng.normal(size=(n, nx)),
        Q=np.repeat(np.eye(nx)[None], n, 0),
        R=np.eye(nu),
        R_rate=0.1 * np.eye(nu),
        w=np.ones(n),
        Phi=Phi,
        dx0=rng.normal(size=nx),
        du_prev=rng.normal(size=nu),
        du_lb=-np.ones((n, nu)),
        du_ub=np.ones((n, nu)),
        state_rows=np.zeros((0, 2), dtype=int),
        state_lb=np.zeros(0),
        state_ub=np.zeros(0),
        Q_factor=np.repeat(np.eye(nx)[None], n, 0),
        input_map=S,
        scalar=scalar_basis("linear", n, 3),
        input_cost=input_cost(S, np.eye(nu), 0.1 * np.eye(nu)),
    )
    kernel, fallback = condense_compiled.condenser(), condense_compiled.numpy_condense
    assert_same(kernel(prob), fallback(prob), prob)


def test_without_the_structure_numpy_condenses():
    """A Q without Cholesky factor (a zero weight) or a Φ without its Kronecker form: the
    kernel hands the problem to numpy."""
    prob = random_problem(np.random.default_rng(1))
    kernel = condense_compiled.condenser()
    for missing in ("Q_factor", "input_map", "scalar", "input_cost"):
        bare = LTVProblem(**{**prob.__dict__, missing: None})
        assert_same(kernel(bare), condense_compiled.numpy_condense(prob), prob)


def test_backend_choice(monkeypatch, tmp_path, capsys):
    for backend in ("casadi", "pinocchio"):
        monkeypatch.setenv("MMTRACK_BACKEND", backend)
        assert condense_compiled.condenser() is condense_compiled.numpy_condense
    monkeypatch.setenv("MMTRACK_BACKEND", "auto")
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setenv("MMTRACK_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(condense_compiled, "_load", condense_compiled._load.__wrapped__)
    compiled.notice.cache_clear()
    assert condense_compiled.condenser() is condense_compiled.numpy_condense
    assert condense_compiled.condenser() is condense_compiled.numpy_condense
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"mmtrack: no C compiler found (/nonexistent/cc); {compiled.FALLBACK}"]
    monkeypatch.setenv("MMTRACK_BACKEND", "compiled")
    with pytest.raises(ConfigError, match="MMTRACK_BACKEND=compiled, but no C compiler"):
        condense_compiled.condenser()
    assert not any(tmp_path.iterdir())

"""The NMPC: optimum at the reference, agreement with the LTV-MPC near it, Hessian variants."""

import numpy as np
import pytest
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.control.config import MPCConfig, NMPCConfig
from mmtrack.control.factory import ltv_mpc, nmpc
from mmtrack.control.solvers.nmpc import clearance_parameters
from mmtrack.model.collision import Obstacle
from mmtrack.model.state import reference_trajectory
from mmtrack.model.symbolic import CasadiArmDynamics
from mmtrack.sim.plant import Plant
from tests.strict import strict_json

from .conftest import ROOT

N = 5
runner = CliRunner()
SOLVERS = {
    "ipopt": NMPCConfig(),
    "ipopt_gn": NMPCConfig(hessian="gauss_newton"),
    "sqp_gn": NMPCConfig(solver="sqpmethod", hessian="gauss_newton", qp_solver="daqp"),
    "fatrop": NMPCConfig(solver="fatrop"),  # the stage-wise layout of the same NLP
}


@pytest.fixture(scope="module")
def reference(straight_reference):
    return straight_reference


@pytest.fixture(scope="module")
def controllers(robot, reference):
    built = {}
    for name, cfg in SOLVERS.items():
        c = nmpc(robot, MPCConfig(horizon=N), cfg)
        c.reset(reference)
        built[name] = c
    return built


def _fresh(controller, reference):
    controller.reset(reference)  # the NLP is kept; warm start and estimates are cleared
    return controller


@pytest.fixture(scope="module")
def ltv_full(robot, reference):
    ltv = ltv_mpc(robot, MPCConfig(horizon=N, basis="identity", basis_size=N))
    ltv.reset(reference)
    return ltv


@pytest.mark.parametrize("name", SOLVERS)
def test_on_the_reference_every_solver_matches_the_ltv_mpc(controllers, ltv_full, reference, name):
    """On the reference the deviations stay tiny (the plan is not exactly a trajectory of the
    discrete model: the LTV-MPC's residual r), so linear and nonlinear optima coincide."""
    c = _fresh(controllers[name], reference)
    X, U = reference_trajectory(reference)
    k = len(X) // 2
    out = c.step(k, X[k], U[k - 1])
    assert out.ok, out.status
    expected = _fresh(ltv_full, reference).step(k, X[k], U[k - 1]).u
    assert np.max(np.abs(out.u - expected) / c.problem.u_max) < 5e-3


def test_agrees_with_the_ltv_mpc_near_the_reference(controllers, ltv_full, reference):
    """Same problem, p = N: the NMPC and the LTV-MPC differ only by the linearization
    error, second order in the deviation."""
    ltv = _fresh(ltv_full, reference)
    X, U = reference_trajectory(reference)
    k = len(X) // 2
    x = X[k].copy()
    x[1] += 2e-3  # 2 mm sideways
    x[7] += 2e-3  # and 2 mrad on a joint
    du_ltv = ltv.step(k, x, U[k - 1]).u - U[k]
    c = _fresh(controllers["ipopt"], reference)
    du_nmpc = c.step(k, x, U[k - 1]).u - U[k]
    assert np.linalg.norm(du_ltv) > 1e-2  # the deviation does call for a correction
    assert np.linalg.norm(du_nmpc - du_ltv) <= 0.02 * np.linalg.norm(du_ltv)


def test_every_converged_solver_reaches_the_same_optimum(controllers, reference):
    """Exact and Gauss–Newton Hessians, IPOPT, SQP and FATROP (its stage-wise layout with a
    slack per stage: the same optimum while every soft constraint holds)."""
    X, U = reference_trajectory(reference)
    k = len(X) // 3
    x = X[k].copy()
    x[0] -= 0.02
    x[2] += 0.03
    x[8] -= 0.05
    outputs = [_fresh(controllers[n], reference).step(k, x, U[k - 1]) for n in SOLVERS]
    assert all(o.ok for o in outputs), [o.status for o in outputs]
    exact = outputs[0].u
    for other in outputs[1:]:
        assert np.max(np.abs(other.u - exact) / np.abs(exact).clip(1.0)) < 1e-3


def test_closed_loop_recovers_from_an_offset(robot, controllers, reference):
    c = _fresh(controllers["ipopt_gn"], reference)
    plant = Plant(robot)
    L = plant.layout
    X, U = reference_trajectory(reference)
    k0 = len(X) // 4
    x = X[k0].copy()
    x[0] -= 0.02  # behind along the path
    x[8] += 0.02  # and off on the elbow
    u_prev = U[k0 - 1]
    tool: list[float] = []
    for k in range(k0, k0 + 40):
        out = c.step(k, x, u_prev)
        assert out.ok, out.status
        u = plant.saturate(out.u)
        assert np.all(np.abs(u) <= plant.u_max + 1e-9)
        x = plant.advance(x, u, reference.dt)
        tool.append(float(robot.arm.tool_speeds(x[None, L.q], x[None, L.qd])[0]))
        u_prev = u
    # a 0.1 s horizon weighs the EE over the base: the base is slow to catch up; the elbow
    # recovers only as fast as the tool speed allows (the reference moves the tool at 97.5 %
    # of its limit here): 0.68 of its offset is left after 0.8 s (0.23 without the row)
    assert abs(x[0] - X[k0 + 40][0]) < 0.9 * 0.02
    assert abs(x[8] - X[k0 + 40][8]) < 0.8 * 0.02
    # the first period ends at 109 % (the offset elbow moved the Jacobian): it brakes after
    assert max(tool[1:]) <= robot.limits.tool_speed


def test_clearance_rows_keep_the_closest_pairs_per_stage(robot, controllers, reference):
    c = _fresh(controllers["ipopt_gn"], reference)
    X, _ = reference_trajectory(reference)
    k = len(X) // 2
    centre = X[k + 2, :2] + [0.0, 0.55]  # beside the base, within the activation distance
    c.add_obstacle(Obstacle(shape="sphere", position=(*centre, 0.4), radius=0.1))
    dX = np.zeros((N, c.model.layout.nx))
    rows = c.config.clearance_rows_per_stage
    stage, coeff, lower, Cc, Cl = clearance_parameters(c.problem, k, dX, rows)
    all_stage, _, all_lower = c.problem.clearance.rows(k, N, dX)
    assert len(all_stage) > len(stage) > 0  # some rows had to be dropped
    for i in range(N):
        mine = np.sort(all_lower[all_stage == i])[::-1][:rows]
        kept = np.sort(lower[stage == i])[::-1]
        np.testing.assert_allclose(kept, mine)
        padding = Cl[i] == -1.0
        assert np.all(Cc[i][padding] == 0.0)
    assert coeff.shape == (len(stage), c.model.layout.nx)


def test_payload_enters_the_model(robot):
    plant = Plant(robot)
    plant.set_payload(3.0, 0.05)
    dynamics = CasadiArmDynamics(robot, plant.pinocchio_model)
    rng = np.random.default_rng(3)
    x = np.concatenate((np.zeros(3), rng.normal(size=2), rng.uniform(-2, 2, 6), rng.normal(size=6)))
    u = np.concatenate((rng.normal(size=2), rng.uniform(-5, 5, 6)))
    got = np.array(dynamics.forward(x[5:11], x[11:17], np.r_[x[3], x[4], u[:2]], u[2:])).ravel()
    np.testing.assert_allclose(got, plant.arm_acceleration(x, u), atol=1e-9, rtol=1e-9)
    unloaded = CasadiArmDynamics(robot)
    other = np.array(unloaded.forward(x[5:11], x[11:17], np.r_[x[3], x[4], u[:2]], u[2:])).ravel()
    assert np.abs(other - got).max() > 1e-3


def test_config_is_checked():
    with pytest.raises(ValueError, match=r"nmpc\.solver"):
        NMPCConfig(solver="snopt")
    with pytest.raises(ValueError, match=r"nmpc\.hessian"):
        NMPCConfig(hessian="bfgs")
    with pytest.raises(ValueError, match="basis_size"):
        MPCConfig(horizon=3, basis_size=4)


def test_simulate_cli_with_the_nmpc(tmp_path):
    out = tmp_path / "run.h5"
    plan = str(ROOT / "trajectories" / "straight_pass.csv")
    args = ["simulate", plan, "-o", str(out), "--json", "-q", "--controller", "nmpc_gn"]
    # a 3-stage (60 ms) NMPC keeps CI short but holds the base loosely: with the default
    # 2 % feedback margin and its state bounds 1.5 % inside the limits it tracks to 0.1 mm;
    # a reference at 100 % of the base speed (feedback_margin=0) is beyond those bounds
    # and this short horizon loses the base (2.3 m; the default LTV-MPC: 0.2 mm).
    result = runner.invoke(app, [*args, "--set", "mpc.horizon=3"])
    assert result.exit_code == 0, result.output
    summary = strict_json(result.stdout)
    assert summary["controller"] == "nmpc_ipopt_gn"
    assert summary["solver"]["failures"] == 0
    assert summary["errors"]["ee_pos_max_mm"] < 5.0

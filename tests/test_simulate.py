"""Closed-loop tracking on the shipped plans: the targets of the simulate issue, and the CLI."""

import dataclasses

import numpy as np
import pytest
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.control.config import MPCConfig
from mmtrack.control.factory import ltv_mpc
from mmtrack.io.hdf5 import read_run
from mmtrack.model.limits import is_planning_limit
from mmtrack.model.state import StateLayout, reference_trajectory
from mmtrack.model.trajectory import Reference
from mmtrack.report.statistics import summarize
from mmtrack.sim.loop import InitialOffset, simulate
from mmtrack.sim.plant import Plant
from tests.strict import strict_json

from .conftest import TRAJECTORIES

runner = CliRunner()


def truncated(ref: Reference, seconds: float) -> Reference:
    """The first ``seconds`` of ``ref`` (it ends in motion: the run gets no tail)."""
    return ref.rows(np.arange(int(seconds / ref.dt) + 1))


@pytest.mark.parametrize("name", ["straight_pass.yaml", "curved_pass.yaml", "pick_and_place.yaml"])
def test_nominal_tracking_targets(robot, shipped_reference, name):
    ref = shipped_reference(name)
    run = simulate(robot, Plant(robot), ref, ltv_mpc(robot))
    stats = summarize(robot, run)
    assert stats.errors.ee_pos_rms_mm <= 0.1  # measured 0.02 mm on the jerk-limited plans
    assert stats.errors.ee_pos_max_mm <= 0.5
    assert stats.grasp is not None and stats.grasp.ee_pos_max_mm <= 0.1
    assert stats.solver.failures == 0
    assert stats.violations == []  # every hardware limit, from the 1 kHz states
    hardware = [u.peak_pct for n, u in stats.limits.items() if not is_planning_limit(n)]
    assert max(hardware) <= 100.0 + 1e-9
    assert stats.limits["tool_speed"].peak_pct <= 99.5  # the reference leaves 2 %
    # the planning limits the feedback exceeds: joint accelerations on top of a reference at
    # 100 % of them; the jerk stays within its limits (jerk-limited reference, rate rows)
    assert {n.split(":")[0] for n in stats.planning_exceeded} <= {"joint_acceleration"}
    assert stats.limits["base_v_ddot"].peak_pct <= 100.0
    # the commands are as smooth as the reference's feed-forward (no chatter)
    _, U = reference_trajectory(ref)
    feed_forward = np.sqrt(np.mean((np.diff(U[:, 0]) / ref.dt) ** 2))
    assert stats.command_rate_rms["base_v_dot"] == pytest.approx(feed_forward, rel=0.1)
    accel = [u.peak_pct for n, u in stats.limits.items() if n.startswith("joint_accel")]
    assert max(accel) <= 125.0
    # the run ends with the robot at rest on the target (the settle phase)
    L = StateLayout(robot.n_arm)
    assert np.abs(run.state[-1, L.twist]).max() < 0.01
    assert np.abs(run.state[-1, L.qd]).max() < 0.02
    assert stats.phases["settle"].ee_pos_max_mm < 1.0


def test_recovers_from_initial_offset_within_limits(robot, shipped_reference):
    ref = shipped_reference("straight_pass.yaml")
    run = simulate(
        robot, Plant(robot), ref, ltv_mpc(robot), InitialOffset(0.05, 0.0, np.radians(5))
    )
    err = run.errors[:, 0]
    assert err[0] > 0.05  # the arm starts far off
    late = run.t[np.flatnonzero(err > 5e-3)[-1]]
    assert late <= 2.0
    stats = summarize(robot, run)
    assert stats.violations == []
    assert stats.limits["tool_speed"].peak_pct <= 100.0


def test_prediction_linearization_and_smooth_basis_track(robot, shipped_reference):
    ref = truncated(shipped_reference("straight_pass.yaml"), 2.0)
    for cfg in (
        MPCConfig(linearize_about="prediction"),
        MPCConfig(basis="bspline", basis_size=5),
        MPCConfig(basis="laguerre", basis_size=4),
    ):
        run = simulate(robot, Plant(robot), ref, ltv_mpc(robot, cfg), InitialOffset(0.02, 0, 0))
        assert summarize(robot, run).errors.ee_pos_rms_mm < 15, cfg  # 20 mm at start
        settled = (run.t > 0.6) & (run.t < 1.1)  # before the horizon sees the truncated end
        assert run.errors[settled, 0].max() < 2e-3, cfg


def test_solver_failure_falls_back_and_is_counted(robot, shipped_reference):
    ref = truncated(shipped_reference("straight_pass.yaml"), 2.0)
    ctrl = ltv_mpc(robot)
    calls = {"n": 0}
    solve = ctrl.solver.qp.solve

    def flaky(qp):
        calls["n"] += 1
        result = solve(qp)
        return dataclasses.replace(result, ok=False) if calls["n"] % 3 == 0 else result

    ctrl.solver.qp.solve = flaky
    run = simulate(robot, Plant(robot), ref, ctrl)
    assert summarize(robot, run).solver.failures == calls["n"] // 3
    settled = run.t < 1.1  # before the horizon sees the truncated end
    assert run.errors[settled, 0].max() < 2e-3  # one in three solves lost, tracking holds


def test_simulate_cli_run_file(tmp_path):
    out = tmp_path / "run.h5"
    plan = str(TRAJECTORIES / "straight_pass.csv")
    result = runner.invoke(
        app, ["simulate", plan, "-o", str(out), "--json", "-q", "--set", "mpc.horizon=30"]
    )
    assert result.exit_code == 0, result.output
    summary = strict_json(result.stdout)
    assert summary["output"] == str(out)
    ref, data, meta = read_run(out)
    assert meta["kind"] == "run" and meta["config"]["mpc"]["horizon"] == 30
    assert data["state"].shape == (ref.t.size, 17)
    assert data["torque_cmd"].shape == (ref.t.size, 6)
    assert np.all(np.abs(data["torque_cmd"]) <= np.array([150, 150, 150, 28, 28, 28]) + 1e-9)
    assert summary["errors"]["ee_pos_max_mm"] < 5.0


def test_plan_then_simulate_through_stdin(tmp_path):
    planned = runner.invoke(
        app, ["plan", str(TRAJECTORIES / "straight_pass.yaml"), "-o", "-", "-q"]
    )
    assert planned.exit_code == 0
    result = runner.invoke(app, ["simulate", "-", "--json", "-q"], input=planned.stdout_bytes)
    assert result.exit_code == 0, result.output
    assert strict_json(result.stdout)["steps"] > 100


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["--initial-offset", "0.05,0"], 2, "DX,DY,DTHETA"),
        (["--set", "mpc.horizn=10"], 3, "unknown config key 'mpc.horizn'"),
        (["--set", "mpc.weight_growth=0.9"], 3, "non-decreasing"),
        (["--set", "mpc.solver=cplex"], 3, "unknown QP solver"),
        (["--controller", "nope"], 2, "neither a shipped controller"),
    ],
)
def test_simulate_cli_errors(args, code, message):
    result = runner.invoke(app, ["simulate", str(TRAJECTORIES / "straight_pass.yaml"), *args])
    assert result.exit_code == code, result.output
    assert message in result.stderr and "Traceback" not in result.output

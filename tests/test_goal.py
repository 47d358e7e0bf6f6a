"""The run's end (the tail past the reference, the goal outcome) and the signed errors."""

import numpy as np
import pinocchio as pin
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.control.factory import ltv_mpc
from mmtrack.model.state import StateLayout
from mmtrack.model.trajectory import PHASES, REST_RATES
from mmtrack.report.statistics import summarize
from mmtrack.sim.goal import GoalConfig
from mmtrack.sim.loop import InitialOffset, simulate
from mmtrack.sim.plant import Plant
from tests.strict import strict_json

from .conftest import ROOT, TRAJECTORIES

runner = CliRunner()
TAIL = PHASES.index("tail")


def at_rest_reference(reference, seconds):
    """``seconds`` of the reference's first pose, held at rest."""
    return reference.rows(np.array([0])).held(round(seconds / reference.dt))


def test_held_reference_holds_the_final_pose_at_rest(straight_reference):
    ref = straight_reference
    longer = ref.held(25)
    K = len(ref.t)
    assert len(longer.t) == K + 25
    np.testing.assert_allclose(np.diff(longer.t), ref.dt, rtol=0, atol=1e-12)
    assert (longer.phase[K:] == TAIL).all() and (longer.phase[:K] == ref.phase).all()
    for name in REST_RATES:
        assert not getattr(longer, name)[K:].any(), name
    np.testing.assert_array_equal(longer.base[K:], np.repeat(ref.base[-1:], 25, axis=0))
    np.testing.assert_array_equal(longer.ee[K:], np.repeat(ref.ee[-1:], 25, axis=0))
    np.testing.assert_array_equal(longer.tau[K:], np.repeat(ref.tau[-1:], 25, axis=0))
    assert ref.held(0) is ref


def test_tail_runs_until_the_robot_has_settled(robot, straight_reference):
    """A 0.4 s reference the robot cannot settle on from a 5 cm, 5° offset: the loop goes
    on past its end, the tail is its own phase, and the goal is reached within tolerance."""
    ref = at_rest_reference(straight_reference, 0.4)
    offset = InitialOffset(0.05, 0.0, np.radians(5))
    run = simulate(robot, Plant(robot), ref, ltv_mpc(robot), offset)
    stats = summarize(robot, run)
    goal, cfg = stats.goal, GoalConfig()
    assert goal.reached is True and goal.reason == ""
    assert 0.0 < goal.tail_s < cfg.max_tail
    assert len(run.t) > len(ref.t) and (run.reference.phase[len(ref.t) :] == TAIL).all()
    assert "tail" in stats.phases
    L, x = StateLayout(robot.n_arm), run.state[-1]
    dwell = round(cfg.dwell / ref.dt)
    assert (run.errors[-dwell:, 0] <= cfg.ee_tolerance).all()  # settled for the dwell
    assert np.abs(x[L.qd]).max() <= cfg.joint_speed_tolerance
    assert goal.final_ee_pos_mm <= 1e3 * cfg.ee_tolerance
    assert run.events[-1] == {"event": "goal_reached", "t": float(run.t[-1])}
    # without a tail the same run ends with the reference, the goal not reached
    short = simulate(robot, Plant(robot), ref, ltv_mpc(robot), offset, goal=GoalConfig(max_tail=0))
    assert len(short.t) == len(ref.t)
    assert summarize(robot, short).goal.reached is False
    np.testing.assert_array_equal(short.state, run.state[: len(ref.t)])  # the tail only adds


def test_nominal_run_needs_no_tail(robot, straight_reference):
    run = simulate(robot, Plant(robot), straight_reference, ltv_mpc(robot))
    goal = summarize(robot, run).goal
    assert goal.reached is True and goal.tail_s == 0.0
    assert len(run.t) == len(straight_reference.t)


def test_signed_errors_match_the_magnitudes_and_the_frames(robot, straight_reference):
    ref = straight_reference
    assert abs(ref.base[0, 2]) < 1e-12  # the plan starts heading along +x
    run = simulate(robot, Plant(robot), ref, ltv_mpc(robot), InitialOffset(0.03, -0.02, 0.05))
    s, e = run.tracking, run.errors
    np.testing.assert_allclose(np.linalg.norm(s.ee_error_world, axis=1), e[:, 0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(s.ee_error_tool, axis=1), e[:, 0], atol=1e-12)
    np.testing.assert_allclose(
        np.linalg.norm(s.ee_rotation_error_tool, axis=1), e[:, 1], atol=1e-12
    )
    np.testing.assert_allclose(
        np.linalg.norm(s.base_error_track[:, :2], axis=1), e[:, 2], atol=1e-12
    )
    np.testing.assert_allclose(np.abs(s.base_error_track[:, 2]), e[:, 3], atol=1e-12)
    np.testing.assert_allclose(s.base_error_track[0], [0.03, -0.02, 0.05], atol=1e-12)
    L = StateLayout(robot.n_arm)
    for k in (0, len(run.t) // 2, len(run.t) - 1):
        x, target = run.state[k], run.reference.ee[k]
        m = robot.ee_pose(x[L.pose], x[L.q])
        np.testing.assert_allclose(s.ee_pose[k, :3], m.translation, atol=1e-12)
        quaternion = pin.Quaternion(s.ee_pose[k, 6], *s.ee_pose[k, 3:6])
        np.testing.assert_allclose(quaternion.matrix(), m.rotation, atol=1e-12)
        R_ref = pin.Quaternion(target[6], *target[3:6]).matrix()
        np.testing.assert_allclose(R_ref @ s.ee_error_tool[k], s.ee_error_world[k], atol=1e-12)
        heading = ref.base[k, 2]
        along = np.cos(heading) * (x[0] - ref.base[k, 0]) + np.sin(heading) * (
            x[1] - ref.base[k, 1]
        )
        assert abs(along - s.base_error_track[k, 0]) < 1e-12


def test_obstacle_run_summary_reports_outcome_and_tail(tmp_path):
    """The obstacle run's summary carries clearance, collisions and the goal outcome, the
    tail is its own phase, and the signed errors are in the errors export."""
    out = tmp_path / "obstacle.h5"
    # the controller alone (it stops beside the post): the replanner's stop is tested in
    # tests/test_replan.py
    args = ("--set", "goal.max_tail=1.5", "--set", "replan.enabled=false")
    assert simulate_cli(out, "--scenario", "obstacle_path", *args) == 0
    summary = summary_of(out)
    scenario, goal = summary["scenario"], summary["goal"]
    assert scenario["name"] == "obstacle_path" and scenario["min_clearance_mm"] > 90
    assert scenario["collision_count"] == 0
    assert goal["reached"] is False and 0 < goal["tail_s"] <= 1.5
    assert goal["final_ee_pos_mm"] > 100 and "tail" in summary["phases"]
    errors = runner.invoke(app, ["export", str(out), "--what", "errors", "--format", "json"])
    names = {"base_error_track_along", "ee_error_tool_x", "ee_pose_x", "ee_reference_pose_x"}
    assert names <= set(strict_json(errors.stdout)["errors"]["columns"])


def test_the_readme_gate_passes_nominal_and_fails_a_collision(tmp_path):
    """The README's ``jq -e`` gate, evaluated here as jq would: true on the nominal run,
    false on the classical pair driving through the post."""
    readme = (ROOT / "README.md").read_text()
    assert f"GATE='{GATE}'" in readme
    nominal, collision = tmp_path / "nominal.h5", tmp_path / "collision.h5"
    assert simulate_cli(nominal) == 0
    args = ("--controller", "classical", "--scenario", "obstacle_path")
    assert simulate_cli(collision, *args) == 0
    passed, failed = summary_of(nominal), summary_of(collision)
    assert failed["scenario"]["collision_count"] > 0
    assert gate(passed) is True and gate(failed) is False


GATE = (
    ".scenario.collision_count == 0 and .scenario.grasp_success != false and .goal.reached "
    "and .violation_count == 0"
)


def gate(summary):
    """:data:`GATE` as jq evaluates it (``!= false`` lets a plan without a grasp pass)."""
    s = summary["scenario"]
    return (
        s["collision_count"] == 0
        and s["grasp_success"] is not False
        and summary["goal"]["reached"] is True
        and summary["violation_count"] == 0
    )


def simulate_cli(out, *args):
    plan = str(TRAJECTORIES / "straight_pass.yaml")
    return runner.invoke(app, ["simulate", plan, "-o", str(out), "-q", *args]).exit_code


def summary_of(run_file):
    return strict_json(runner.invoke(app, ["export", str(run_file), "--what", "summary"]).stdout)


def test_max_steps_cuts_a_run_exactly_like_the_start_of_the_whole_one(robot, straight_reference):
    ref = straight_reference
    whole = simulate(robot, Plant(robot), ref, ltv_mpc(robot))
    cut = simulate(robot, Plant(robot), ref, ltv_mpc(robot), goal=GoalConfig(max_steps=30))
    assert len(cut.t) == 30
    np.testing.assert_array_equal(cut.state, whole.state[:30])
    np.testing.assert_array_equal(cut.command, whole.command[:30])
    assert cut.events[-1]["reason"] == "cut after 30 steps"

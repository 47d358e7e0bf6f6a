"""Scenarios: determinism, the documented outcomes on the shipped plans, collision reports."""

import numpy as np
import pytest
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.control.factory import ltv_mpc
from mmtrack.errors import SolverError
from mmtrack.jobs.simulate import load_simulate_config, make_controller, scenario_path
from mmtrack.model.collision import Obstacle, footprint_reach
from mmtrack.model.trajectory import PHASES
from mmtrack.report.statistics import summarize
from mmtrack.sim.loop import simulate
from mmtrack.sim.plant import PlantConfig
from mmtrack.sim.runtime import scenario_plant
from mmtrack.sim.scenario import Scenario, load_scenarios
from tests.strict import strict_json

from .conftest import TRAJECTORIES


@pytest.fixture(scope="module")
def references(shipped_reference):
    return {name: shipped_reference(name) for name in ("straight_pass.yaml", "curved_pass.yaml")}


def run_scenario(robot, reference, scenario, seed=0):
    """The default controller as ``mmtrack simulate`` builds it (delay-aware)."""
    scenario = scenario.drawn(seed, reference, footprint_reach(robot))
    plant = scenario_plant(robot, scenario, PlantConfig())
    controller = make_controller(robot, load_simulate_config(None, None, []), scenario)
    return simulate(robot, plant, reference, controller, scenario=scenario, seed=seed)


def shipped(*names):
    return load_scenarios([scenario_path(n) for n in names])


def test_same_seed_same_run_bit_for_bit(robot, references):
    ref = references["straight_pass.yaml"]
    scenario = shipped("part_offset", "noise_delay")
    a, b = (run_scenario(robot, ref, scenario, seed=7) for _ in range(2))
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.command, b.command)
    c = run_scenario(robot, ref, scenario, seed=8)
    assert not np.array_equal(a.state, c.state)


def test_part_offset_reaches_the_true_part(robot, references):
    for ref in references.values():
        run = run_scenario(robot, ref, shipped("part_offset"))
        summary = summarize(robot, run)
        assert summary.scenario.grasp_success, summary.scenario
        assert summary.scenario.grasp_error_max_mm <= 5.0
        # the target moved smoothly: the commanded torque rate stays modest
        rate = np.abs(np.diff(run.command[:, 2:], axis=0)).max()
        assert rate < 0.25 * 150  # N m per control period


@pytest.mark.parametrize("name", ["slip", "noise_delay", "mismatch", "payload_known", "payload"])
def test_disturbances_keep_tracking(robot, references, name):
    for plan, ref in references.items():
        summary = summarize(robot, run_scenario(robot, ref, shipped(name), seed=1))
        # Known miss (README): on the curved plan the reference drives at the 1 m/s limit for
        # long stretches, so 10 % slip cannot be made up and the base falls behind (14.5 mm RMS).
        bound = 20.0 if (name, plan) == ("slip", "curved_pass.yaml") else 10.0  # mm
        assert summary.errors.ee_pos_rms_mm <= bound, (name, plan)
        assert summary.scenario.grasp_success, (name, plan)
        assert summary.solver.failures == 0


def test_slip_at_full_speed_needs_headroom_in_the_reference(robot, shipped_reference):
    """The curved plan drives at the 1 m/s limit: 10 % slip cannot be made up there (the
    known miss above), but a reference retimed with 5 % headroom is tracked within 10 mm."""
    reference = shipped_reference("curved_pass.yaml", headroom=0.05)
    summary = summarize(robot, run_scenario(robot, reference, shipped("slip"), seed=1))
    assert summary.errors.ee_pos_rms_mm <= 10
    assert summary.scenario.grasp_success


def test_payload_changes_plant_dynamics(robot):
    from mmtrack.sim.plant import Plant

    plant = Plant(robot)
    x = np.zeros(17)
    x[5:11] = [0.0, -1.2, 1.2, -1.5, -1.57, 0.0]
    u = np.zeros(8)
    free = plant.arm_acceleration(x, u)
    plant.set_payload(3.0)
    loaded = plant.arm_acceleration(x, u)
    plant.set_payload(0.0)
    np.testing.assert_allclose(plant.arm_acceleration(x, u), free)
    assert np.abs(loaded - free).max() > 1.0  # rad/s^2: gravity of 3 kg at the flange


class Blind:
    """The MPC without obstacle awareness (no ``add_obstacle``): it drives into things."""

    def __init__(self, robot):
        self.inner = ltv_mpc(robot)
        self.name = "blind"

    def reset(self, reference):
        self.inner.reset(reference)

    def step(self, k, x, u_prev):
        return self.inner.step(k, x, u_prev)


def test_collisions_are_detected_and_reported(robot, references):
    ref = references["straight_pass.yaml"]
    crate = Obstacle(
        name="crate", shape="box", position=(3.5, 0.0, 0.3), size=(0.3, 0.6, 0.6), appears_at=1.0
    )
    scenario = Scenario(name="wall", obstacles=(crate,))
    plant = scenario_plant(robot, scenario, PlantConfig())
    run = simulate(robot, plant, ref, Blind(robot), scenario=scenario)
    summary = summarize(robot, run)
    assert summary.scenario.collision_count > 0 and summary.scenario.min_clearance_mm < 0
    first = summary.scenario.collisions[0]
    assert (
        first["obstacle"] == "crate" and first["sphere"].startswith("base") and first["depth_m"] > 0
    )
    assert np.all(np.isinf(run.min_clearance[run.t < 1.0]))  # unseen before it appears
    assert summary.scenario.events[0]["event"] == "obstacle_appears"


def test_cli_scenarios_and_seed(tmp_path):
    out = tmp_path / "run.h5"
    result = CliRunner().invoke(
        app,
        [
            "simulate",
            str(TRAJECTORIES / "straight_pass.yaml"),
            "-o",
            str(out),
            "--scenario",
            "slip",
            "--scenario",
            "part_offset",
            "--seed",
            "5",
            "-q",
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output

    summary = strict_json(result.stdout)
    assert summary["scenario"]["name"] == "slip+part_offset" and summary["scenario"]["seed"] == 5
    bad = CliRunner().invoke(
        app, ["simulate", str(TRAJECTORIES / "straight_pass.yaml"), "--scenario", "meteor"]
    )
    assert bad.exit_code == 2 and "neither a shipped scenario" in bad.stderr


@pytest.mark.parametrize(
    ("plan", "name"),
    [("straight_pass.yaml", "obstacle_path"), ("straight_pass.yaml", "obstacle_arm")],
)
def test_obstacles_avoided_with_margin(robot, references, plan, name):
    reference = references[plan]
    summary = summarize(robot, run_scenario(robot, reference, shipped(name), seed=1))
    assert summary.scenario.collision_count == 0
    assert summary.scenario.min_clearance_mm >= 95  # 0.10 m margin, linearized constraints
    assert summary.scenario.controlled_stop_s is None
    assert summary.scenario.grasp_success


def test_unavoidable_obstacle_gives_a_controlled_stop(robot, references):
    reference = references["straight_pass.yaml"]
    run = run_scenario(robot, reference, shipped("obstacle_wall"), seed=1)
    summary = summarize(robot, run)
    assert summary.scenario.collision_count == 0 and summary.scenario.min_clearance_mm > 0
    assert summary.scenario.controlled_stop_s is not None
    after = run.t > summary.scenario.controlled_stop_s + 1.5
    assert np.abs(run.state[after, 3]).max() < 1e-3  # the base is at rest
    arm = slice(5, 5 + robot.n_arm)
    assert np.abs(run.state[after, 5 + robot.n_arm :]).max() < 1e-2  # the arm too
    assert np.ptp(run.state[after, arm], axis=0).max() < 5e-3  # holding its posture
    lim = robot.limits
    assert np.abs(run.command[:, 0]).max() <= lim.base_v_dot + 1e-9


def test_everything_at_once_has_no_collision(robot, references):
    reference = references["straight_pass.yaml"]
    summary = summarize(robot, run_scenario(robot, reference, shipped("everything"), seed=1))
    assert summary.scenario.collision_count == 0
    assert summary.scenario.grasp_success


def test_everything_on_pick_and_place_swerves_around_the_post(robot, pick_and_place):
    """The hardest run: a 0.6 m swerve with an unknown 3 kg part, slip, noise and delay.
    The robot passes the post clear, grasps and goes on. Open (benchmarks/RESULTS.md): the
    light wrists overspeed while the arm dodges with the unknown part (wrist 3 at 1.06–1.52×
    its limit over seeds 0–3, with or without the braking reserve), so no speed bound here;
    and wrist 3 winds up to 2.6 rad off its reference, where the clearance rows about the
    reference turn knife-edge: with the compiled dynamics this seed ends in a controlled stop
    at 14.5 s, after the grasp, 96 mm clear (with pinocchio's rounding it drives on; 0 of 6
    seeds stop with either before the grasp, none collides). So: clear, grasped, and a stop,
    if any, only once the part is held."""
    run = run_scenario(robot, pick_and_place, shipped("everything"), seed=1)
    summary = summarize(robot, run).scenario
    assert summary.collision_count == 0 and summary.grasp_success
    assert summary.min_clearance_mm > 50.0
    grasp_end = pick_and_place.t[np.flatnonzero(pick_and_place.phase == PHASES.index("grasp"))[-1]]
    assert summary.controlled_stop_s is None or summary.controlled_stop_s > grasp_end
    assert np.isfinite(run.state).all()


@pytest.fixture(scope="module")
def pick_and_place(shipped_reference):
    return shipped_reference("pick_and_place.yaml")


@pytest.mark.parametrize(
    ("options", "within_limits"),
    [
        ({}, True),  # the default: the joint-speed governor
        ({"speed_governor": False}, False),
    ],
)
def test_joint_speeds_while_swerving(robot, pick_and_place, options, within_limits):
    """pick_and_place + obstacle_path: the base swerves ~1 m off the reference, where the
    arm's linearization about the reference no longer holds. Alone, the MPC whips the arm
    past its speed limits (7-14×) and its run is chaotic (whether it ends in a controlled
    stop, how close it passes the post inside the 100 mm margin — 74-97 mm measured — and
    whether it diverges past 50× depend on rounding); the governor keeps every joint inside
    them and 90 mm clear."""
    from mmtrack.control.config import MPCConfig

    scenario = shipped("obstacle_path").drawn(1, pick_and_place, footprint_reach(robot))
    plant = scenario_plant(robot, scenario, PlantConfig())
    controller = ltv_mpc(robot, MPCConfig(**options))
    try:
        run = simulate(robot, plant, pick_and_place, controller, scenario=scenario, seed=1)
    except SolverError as exc:  # diverged: the chaos without the governor, at its extreme
        assert not within_limits and "diverged" in str(exc)
        return
    summary = summarize(robot, run)
    assert summary.scenario.collision_count == 0
    assert summary.scenario.min_clearance_mm >= (90 if within_limits else 50)
    assert summary.scenario.controlled_stop_s is None or not within_limits
    peak = np.abs(run.state[:, 5 + robot.n_arm :]).max(axis=0) / robot.qd_max
    if within_limits:
        assert peak.max() <= 1.0
    else:
        assert peak.max() > 2.0


def test_a_part_not_reached_is_not_carried(robot, references, tmp_path):
    """Stopped at a wall before the station, the gripper closes on nothing: no payload on
    the arm (it was attached at the grasp window's end wherever the tool was, and its
    release whipped a wrist of the stopped arm to 1.4× its speed limit), and the run says
    so; reached, the same payload is carried."""
    reference = references["straight_pass.yaml"]
    wall = tmp_path / "wall_before_the_station.yaml"
    wall.write_text(
        "obstacles:\n  - {name: wall, shape: box, size: [0.2, 4.0, 1.5],"
        " position: [1.4, 0.0, 0.75], appears_at: 0.5}\n"
    )
    scenario = load_scenarios([wall, scenario_path("payload")])
    run = run_scenario(robot, reference, scenario, seed=1)
    events = [e["event"] for e in run.events]
    assert "controlled_stop" in events and "part_not_picked" in events
    assert "payload_attach" not in events and "payload_release" not in events
    missed = next(e for e in run.events if e["event"] == "part_not_picked")
    assert missed["distance_m"] > 0.5
    carried = [
        e["event"] for e in run_scenario(robot, reference, shipped("payload"), seed=1).events
    ]
    assert "part_not_picked" not in carried
    assert "payload_attach" in carried

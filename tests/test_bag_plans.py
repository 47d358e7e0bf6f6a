"""Plans read from ROS 2 bags: a shipped plan written as a DisplayTrajectory bag, or as a
JointTrajectory + nav_msgs/Path bag, imports to the same plan and retimes to the same
reference; a bag as a planner records it (no mmtrack options) imports with the gripper
given on the command line; bad bags get a clear error and exit 3."""

import math

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rosbags.highlevel import AnyReader
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.errors import InputError
from mmtrack.io.rosbag import TYPESTORE, T, duration, header, write_bag, yaw_quaternion
from mmtrack.plan.bag import BagImportConfig, GripperSpec, read_bag_plan, write_plan_bag
from mmtrack.plan.files import read_plan_file
from mmtrack.plan.validate import build_plan

from .conftest import TRAJECTORIES

runner = CliRunner()


def shipped(robot, name):
    return build_plan(read_plan_file(TRAJECTORIES / f"{name}.yaml"), robot)


def same_plan(a, b):
    assert np.allclose(a.base, b.base, atol=1e-12, rtol=0)
    assert np.array_equal(a.q, b.q)
    assert np.array_equal(a.gripper, b.gripper)
    assert (a.grasp_window, a.place_window, a.phase) == (b.grasp_window, b.place_window, b.phase)
    assert (a.part, a.stations, a.notes) == (b.part, b.stations, b.notes)


@pytest.mark.parametrize("layout", ["display", "path"])
@pytest.mark.parametrize("name", ["pick_and_place", "curved_pass"])
def test_plan_bag_imports_to_the_same_plan(robot, tmp_path, name, layout):
    plan = shipped(robot, name)
    folder = tmp_path / "bag"
    write_plan_bag(plan, folder, layout, robot.name)
    same_plan(build_plan(read_bag_plan(folder, BagImportConfig()), robot), plan)


def test_bag_is_what_rosbags_reads_as_a_display_trajectory(robot, tmp_path):
    """Read back with rosbags alone (types from the bag's own definitions)."""
    plan = shipped(robot, "straight_pass")
    folder = tmp_path / "bag"
    write_plan_bag(plan, folder, "display", robot.name)
    with AnyReader([folder]) as reader:  # no default typestore: the bag carries the types
        [connection] = [c for c in reader.connections if c.topic == "/display_planned_path"]
        assert connection.msgtype == "moveit_msgs/msg/DisplayTrajectory"
        [(_, _, raw)] = list(reader.messages(connections=[connection]))
        message = reader.deserialize(raw, connection.msgtype)
    [trajectory] = message.trajectory
    assert message.model_id == "smb_ur5"
    assert trajectory.joint_trajectory.joint_names[:6] == list(robot.joint_names)
    points = trajectory.joint_trajectory.points
    assert len(points) == plan.n_rows
    assert np.array_equal(np.array([p.positions[:6] for p in points]), plan.q)
    base = trajectory.multi_dof_joint_trajectory.points
    last = base[-1].transforms[0]
    yaw = 2 * math.atan2(last.rotation.z, last.rotation.w)
    assert (last.translation.x, last.translation.y) == tuple(plan.base[-1, :2])
    assert math.isclose(yaw, plan.base[-1, 2], abs_tol=1e-12)


def test_cli_plan_from_a_bag_gives_the_same_reference(tmp_path):
    """``mmtrack plan BAG`` and ``mmtrack plan PLAN.yaml``: identical references."""
    from mmtrack.model.robot import load_robot

    robot = load_robot("smb_ur5")
    folder = tmp_path / "straight_pass_display"
    write_plan_bag(shipped(robot, "straight_pass"), folder, "display", robot.name)
    outputs = []
    for source in (folder, TRAJECTORIES / "straight_pass.yaml"):
        out = tmp_path / f"{len(outputs)}.h5"
        result = runner.invoke(app, ["plan", str(source), "-o", str(out), "-q"])
        assert result.exit_code == 0, result.output
        outputs.append(out)
    with h5py.File(outputs[0]) as a, h5py.File(outputs[1]) as b:
        for key in b["reference"]:
            assert np.array_equal(a["reference"][key][:], b["reference"][key][:]), key
        assert a.attrs["source"] == str(folder)


def recorded_bag(robot, tmp_path, name="pick_and_place"):
    """A JointTrajectory + Path bag as a planner records it: no mmtrack options."""
    plan = shipped(robot, name)
    folder = tmp_path / "recorded"
    write_plan_bag(plan, folder, "path", robot.name, with_options=False)
    return plan, folder


def test_recorded_bag_needs_the_gripper_and_takes_it_from_the_options(robot, tmp_path):
    plan, folder = recorded_bag(robot, tmp_path)
    result = runner.invoke(app, ["plan", str(folder)])
    assert result.exit_code == 3
    assert "bag.gripper" in result.output and "Traceback" not in result.output
    t = plan.t - plan.t[0]
    closed = np.flatnonzero(plan.gripper)
    close, open_ = (t[closed[0]] + t[closed[0] - 1]) / 2, (t[closed[-1]] + t[closed[-1] + 1]) / 2
    cfg = BagImportConfig(gripper=GripperSpec(close_at=close, open_at=open_))
    imported = build_plan(read_bag_plan(folder, cfg), robot)
    assert np.array_equal(imported.gripper, plan.gripper)
    assert np.array_equal(imported.q, plan.q)
    result = runner.invoke(
        app,
        ["plan", str(folder), "--topic", "/arm_trajectory", "--json", "-q",
         "--set", f"bag.gripper.close_at={close}", "--set", f"bag.gripper.open_at={open_}"],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    options = tmp_path / "options.yaml"
    options.write_text(f"gripper: {{close_at: {close}, open_at: {open_}}}\npart: {{mass: 0.7}}\n")
    with_file = build_plan(read_bag_plan(folder, BagImportConfig(options=str(options))), robot)
    assert with_file.part is not None and with_file.part.mass == 0.7


def _joint_trajectory(joints, q, t):
    empty = np.zeros(0)
    points = [
        T["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=np.asarray(row, float), velocities=empty, accelerations=empty,
            effort=empty, time_from_start=duration(tk),
        )
        for row, tk in zip(q, t)
    ]  # fmt: skip
    return T["trajectory_msgs/msg/JointTrajectory"](
        header=header(0.0), joint_names=list(joints), points=points
    )


def _path_bag(folder, joints, q, t, base, stamps, gripper=None):
    """A JointTrajectory + Path bag written here with rosbags' types, independently of
    mmtrack's plan writer; ``gripper`` = (joint names, positions): a JointTrajectory of
    its own on ``/gripper`` at the times ``t``."""
    trajectory = _joint_trajectory(joints, q, t)
    P = T["geometry_msgs/msg/Point"]
    poses = [
        T["geometry_msgs/msg/PoseStamped"](
            header=header(s, "map"),
            pose=T["geometry_msgs/msg/Pose"](position=P(x=x, y=y, z=0.0), orientation=yaw_quaternion(th)),
        )
        for (x, y, th), s in zip(base, stamps)
    ]  # fmt: skip
    path = T["nav_msgs/msg/Path"](header=header(0.0, "map"), poses=poses)
    topics = {"/plan": "trajectory_msgs/msg/JointTrajectory", "/path": "nav_msgs/msg/Path"}
    messages = [("/plan", 0.0, trajectory), ("/path", 0.0, path)]
    if gripper is not None:
        topics["/gripper"] = "trajectory_msgs/msg/JointTrajectory"
        messages.append(("/gripper", 0.0, _joint_trajectory(gripper[0], gripper[1], t)))
    write_bag(folder, topics, messages)


@pytest.mark.parametrize("joints", [["finger_joint"], ["finger_joint", "finger_mimic"]])
def test_a_gripper_on_a_topic_of_its_own(robot, tmp_path, joints):
    """A planner's bag: the arm on /plan, the base on /path, the gripper's JointTrajectory
    on /gripper; ``bag.gripper.topic`` reads where it closes and opens."""
    plan = shipped(robot, "pick_and_place")
    t = plan.t - plan.t[0]
    fingers = np.repeat(0.8 * plan.gripper[:, None], len(joints), axis=1)
    folder = tmp_path / "bag"
    _path_bag(folder, robot.joint_names, plan.q, t, plan.base, t, (joints, fingers))
    spec = GripperSpec(topic="/gripper", joint="finger_joint", closed_above=0.4)
    imported = build_plan(
        read_bag_plan(folder, BagImportConfig(topic="/plan", gripper=spec)), robot
    )
    assert np.array_equal(imported.gripper, plan.gripper)
    assert np.array_equal(imported.q, plan.q)
    args = ["plan", str(folder), "--topic", "/plan", "-o", str(tmp_path / "r.h5"), "-q", "--force",
            "--set", "bag.gripper.topic=/gripper"]  # fmt: skip
    result = runner.invoke(app, args)
    if len(joints) == 1:  # its one joint
        assert result.exit_code == 0, result.output
    else:
        assert result.exit_code == 3 and "finger_joint, finger_mimic" in result.stderr
    result = runner.invoke(app, [*args[:-1], "bag.gripper.topic=/nothing"])
    assert result.exit_code == 3 and "no JointTrajectory topic" in result.stderr


def test_untimed_path_pairs_by_index_and_a_timed_one_is_interpolated(robot, tmp_path):
    q = np.tile([0.0, -2.0, 1.9, -1.47, -1.5708, 0.0], (5, 1))
    q[:, 0] = np.linspace(0, 0.2, 5)
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    base = [(0.1 * k, 0.0, 0.0) for k in range(5)]
    gripper = BagImportConfig(gripper=GripperSpec(close_at=100.0))
    _path_bag(tmp_path / "untimed", robot.joint_names, q, t, base, [0.0] * 5)
    raw = read_bag_plan(tmp_path / "untimed", gripper)
    assert raw.columns["x"] == [b[0] for b in base]
    # a timed path at half the rate: the base at the joint times is interpolated
    _path_bag(tmp_path / "timed", robot.joint_names, q, t, base[::2], [0.0, 2.0, 4.0])
    raw = read_bag_plan(tmp_path / "timed", gripper)
    assert np.allclose(raw.columns["x"], [b[0] for b in base], atol=1e-12)
    _path_bag(tmp_path / "short", robot.joint_names, q, t, base[:3], [0.0] * 3)
    with pytest.raises(InputError, match="one pose per joint point"):
        read_bag_plan(tmp_path / "short", gripper)


def test_bad_bags_are_clear_errors(robot, tmp_path):
    _, folder = recorded_bag(robot, tmp_path)
    result = runner.invoke(app, ["plan", str(folder), "--topic", "/base_path"])
    assert result.exit_code == 3 and "nav_msgs/msg/Path, not one of" in result.output
    result = runner.invoke(app, ["plan", str(folder), "--topic", "/nope"])
    assert result.exit_code == 3 and "no plan topic /nope" in result.output
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 8}\n")
    result = runner.invoke(app, ["plan", str(broken)])
    assert result.exit_code == 3 and "cannot read the bag" in result.output
    assert "Traceback" not in result.output
    # a bag with no plan (mmtrack's run bag has JointTrajectory set-points but no Path)
    no_path = tmp_path / "no_path"
    write_bag(no_path, {"/arm": "trajectory_msgs/msg/JointTrajectory"}, [("/arm", 0.0, T["trajectory_msgs/msg/JointTrajectory"](header=header(0.0), joint_names=[], points=[]))])  # fmt: skip
    result = runner.invoke(app, ["plan", str(no_path), "--set", "bag.gripper.close_at=1"])
    assert result.exit_code == 3 and "Traceback" not in result.output


@settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    rows=st.integers(2, 12),
    step=st.floats(0.01, 0.2),
    turn=st.floats(-0.3, 0.3),
    spacing=st.floats(0.05, 1.0),
)
def test_property_display_bag_round_trip(robot, tmp_path_factory, rows, step, turn, spacing):
    """Any valid forward-driving plan written as a DisplayTrajectory bag imports to itself."""
    from mmtrack.model.trajectory import Plan

    theta = np.cumsum(np.full(rows, turn / rows))
    xy = np.cumsum(step * np.column_stack([np.cos(theta), np.sin(theta)]), axis=0)
    q = np.tile([0.0, -2.0, 1.9, -1.47, -1.5708, 0.0], (rows, 1))
    q[:, 0] = np.linspace(0.0, 0.1, rows)
    plan = Plan(
        base=np.column_stack([xy, theta]), q=q, gripper=np.zeros(rows, dtype=np.int8),
        joint_names=robot.joint_names, phase=("approach",) * rows, t=spacing * np.arange(rows),
    )  # fmt: skip
    folder = tmp_path_factory.mktemp("prop") / "bag"
    write_plan_bag(plan, folder, "display")
    raw = read_bag_plan(folder, BagImportConfig())
    assert np.allclose(raw.columns["t"], plan.t, atol=1e-9, rtol=0)
    assert np.allclose(np.column_stack([raw.columns[c] for c in ("x", "y")]), xy, atol=1e-12)
    assert np.allclose(raw.columns["theta"], theta, atol=1e-12)
    assert np.array_equal(np.column_stack([raw.columns[n] for n in robot.joint_names]), q)


def test_typestore_knows_moveit_messages():
    for name in ("DisplayTrajectory", "RobotTrajectory", "RobotState", "CollisionObject"):
        assert f"moveit_msgs/msg/{name}" in TYPESTORE.types


def test_plan_bag_decodes_with_the_mcap_libraries(robot, tmp_path):
    from .test_rosbag import decode_with_mcap

    plan = shipped(robot, "straight_pass")
    write_plan_bag(plan, tmp_path / "bag", "display", robot.name)
    [(_, message)] = decode_with_mcap(tmp_path / "bag")["/display_planned_path"]
    points = message.trajectory[0].joint_trajectory.points
    assert np.array_equal(np.array([p.positions[:6] for p in points]), plan.q)


def test_malformed_plan_options_are_a_clear_error(robot, tmp_path):
    from mmtrack.plan.bag import OPTIONS_TOPIC, OPTIONS_TYPE

    _, folder = recorded_bag(robot, tmp_path)
    broken = tmp_path / "broken_options"
    with AnyReader([folder]) as reader:
        messages = [
            (c.topic, stamp * 1e-9, reader.deserialize(raw, c.msgtype))
            for c, stamp, raw in reader.messages()
        ]
        topics = {c.topic: c.msgtype for c in reader.connections}
    topics[OPTIONS_TOPIC] = OPTIONS_TYPE
    messages.append((OPTIONS_TOPIC, 0.0, T[OPTIONS_TYPE](data="gripper: [unclosed")))
    write_bag(broken, topics, messages)
    result = runner.invoke(app, ["plan", str(broken)])
    assert result.exit_code == 3, result.output
    assert "not valid YAML" in result.output and "Traceback" not in result.output


def test_a_bare_robot_trajectory_message_imports_too(robot, tmp_path):
    """A moveit_msgs/RobotTrajectory on its own topic (what a planning pipeline records)."""
    from mmtrack.plan.bag import GRIPPER_JOINT

    plan = shipped(robot, "straight_pass")
    display = tmp_path / "display"
    write_plan_bag(plan, display, "display", robot.name, with_options=False)
    with AnyReader([display]) as reader:
        [(connection, _, raw)] = list(reader.messages())
        message = reader.deserialize(raw, connection.msgtype)
    bare = tmp_path / "bare"
    topic, msgtype = "/planned_trajectory", "moveit_msgs/msg/RobotTrajectory"
    write_bag(bare, {topic: msgtype}, [(topic, 0.0, message.trajectory[0])])
    cfg = BagImportConfig(gripper=GripperSpec(joint=GRIPPER_JOINT))
    imported = build_plan(read_bag_plan(bare, cfg), robot)
    assert np.array_equal(imported.q, plan.q) and np.array_equal(imported.gripper, plan.gripper)
    np.testing.assert_allclose(imported.base, plan.base, rtol=0, atol=1e-12)

"""MoveIt trajectories (RobotTrajectory / DisplayTrajectory as ros2 prints them) import to the
same plan as the equivalent mmtrack plan file, with the same checks and messages."""

import math

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.errors import InputError
from mmtrack.plan.files import parse_plan_text, read_plan_file
from mmtrack.plan.moveit import _base_pose
from mmtrack.plan.validate import build_plan
from tests.strict import strict_json

from .conftest import TRAJECTORIES

runner = CliRunner()


class _NoAliases(yaml.SafeDumper):
    def ignore_aliases(self, data):  # as ros2 prints: no anchors (mmtrack refuses them)
        return True


def dump(doc):
    return yaml.dump(doc, Dumper=_NoAliases)


def _stamp(t):
    sec = math.floor(t)
    return {"sec": sec, "nanosec": round((t - sec) * 1e9)}


def moveit_document(robot, split=None):
    """straight_pass as a DisplayTrajectory: the arm + a finger joint, the planar base."""
    raw = read_plan_file(TRAJECTORIES / "straight_pass.yaml")
    plan = build_plan(raw, robot)
    t = plan.t if plan.t is not None else 0.1 * np.arange(len(plan.base))
    names = [*robot.joint_names, "finger_joint"]
    arm, base = [], []
    for k in range(len(plan.base)):
        x, y, theta = plan.base[k]
        arm.append(
            {
                "positions": [*map(float, plan.q[k]), 0.8 * float(plan.gripper[k])],
                "velocities": [],
                "accelerations": [],
                "effort": [],
                "time_from_start": _stamp(t[k]),
            }
        )
        base.append({"transforms": [{"translation": {"x": float(x), "y": float(y), "z": 0.0},
                                     "rotation": {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2), "w": math.cos(theta / 2)}}],
                     "velocities": [], "accelerations": [], "time_from_start": _stamp(t[k])})  # fmt: skip

    def trajectory(a, b):
        return {"joint_trajectory": {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "world"},
                                     "joint_names": names, "points": a},
                "multi_dof_joint_trajectory": {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "world"},
                                               "joint_names": ["virtual_joint"], "points": b}}  # fmt: skip

    extra = {k: v for k, v in raw.metadata.items() if k != "joint_names"}
    extra["gripper"] = {"joint": "finger_joint", "closed_above": 0.4}
    extra["grasp_window"] = list(plan.grasp_window)  # the file's phases give it there
    if split is None:
        return {
            "model_id": "smb_ur5",
            "trajectory": [trajectory(arm, base)],
            "mmtrack": extra,
        }, plan
    # two segments, times restarting at 0 in the second (as MoveIt writes them)
    t0 = t[split - 1]
    second_arm = [
        {**p, "time_from_start": _stamp(t[split + i] - t0)} for i, p in enumerate(arm[split:])
    ]
    second_base = [
        {**p, "time_from_start": _stamp(t[split + i] - t0)} for i, p in enumerate(base[split:])
    ]
    doc = {
        "trajectory": [trajectory(arm[:split], base[:split]), trajectory(second_arm, second_base)],
        "mmtrack": extra,
    }
    return doc, plan


@pytest.mark.parametrize("split", [None, 40])
def test_moveit_yaml_gives_the_same_plan(robot, split):
    doc, expected = moveit_document(robot, split)
    plan = build_plan(parse_plan_text(dump(doc), "yaml", "moveit.yaml"), robot)
    np.testing.assert_allclose(plan.base, expected.base, atol=1e-9)
    np.testing.assert_allclose(plan.q, expected.q, atol=1e-12)
    np.testing.assert_array_equal(plan.gripper, expected.gripper)
    assert plan.grasp_window == expected.grasp_window and plan.joint_names == expected.joint_names


def test_moveit_errors_name_the_place(robot):
    doc, _ = moveit_document(robot)
    no_gripper = {k: v for k, v in doc.items() if k != "mmtrack"}
    with pytest.raises(InputError, match="carries no gripper"):
        parse_plan_text(dump(no_gripper), "yaml", "m.yaml")
    short = yaml.safe_load(yaml.safe_dump(doc))
    short["trajectory"][0]["multi_dof_joint_trajectory"]["points"].pop()
    with pytest.raises(
        InputError, match=r"m.yaml: trajectory 0: \d+ joint points but \d+ base points"
    ):
        parse_plan_text(dump(short), "yaml", "m.yaml")
    bad = yaml.safe_load(yaml.safe_dump(doc))
    bad["trajectory"][0]["multi_dof_joint_trajectory"]["points"][3]["transforms"] = []
    with pytest.raises(InputError, match="point 3: transforms must hold one transform"):
        parse_plan_text(dump(bad), "yaml", "m.yaml")
    wrong = yaml.safe_load(yaml.safe_dump(doc))
    wrong["trajectory"][0]["joint_trajectory"]["joint_names"][0] = "shoulder_twist"
    with pytest.raises(InputError, match="shoulder"):
        build_plan(parse_plan_text(dump(wrong), "yaml", "m.yaml"), robot)


def test_moveit_plan_through_the_cli(robot, tmp_path):
    doc, _ = moveit_document(robot)
    path = tmp_path / "display_trajectory.yaml"
    path.write_text(dump(doc))
    result = runner.invoke(app, ["plan", str(path), "-o", str(tmp_path / "ref.h5"), "-q", "--json"])
    assert result.exit_code == 0, result.output
    reference = runner.invoke(
        app, ["plan", str(TRAJECTORIES / "straight_pass.yaml"), "--json", "-q"]
    )

    assert strict_json(result.stdout)["duration_s"] == pytest.approx(
        strict_json(reference.stdout)["duration_s"], rel=1e-6
    )


@given(st.floats(-math.pi + 1e-9, math.pi), st.floats(-50, 50), st.floats(-50, 50))
def test_base_pose_from_a_transform(theta, x, y):
    point = {
        "transforms": [
            {
                "translation": {"x": x, "y": y, "z": 0.0},
                "rotation": {
                    "x": 0.0,
                    "y": 0.0,
                    "z": math.sin(theta / 2),
                    "w": math.cos(theta / 2),
                },
            }
        ]
    }
    bx, by, btheta = _base_pose(point, "p")
    assert (bx, by) == (x, y)
    assert math.isclose(math.remainder(btheta - theta, 2 * math.pi), 0.0, abs_tol=1e-9)


def test_moveit_messages_as_ros2_topic_echo_prints_them(robot, tmp_path, caplog):
    doc, expected = moveit_document(robot)
    once = dump(doc) + "---\n"  # ros2 topic echo --once: the message, then a separator
    plan = build_plan(parse_plan_text(once, "yaml", "echo.yaml"), robot)
    np.testing.assert_allclose(plan.base, expected.base, atol=1e-9)
    # a stream of messages: the last is planned, and the user is told which
    first = yaml.safe_load(dump(doc))
    first["trajectory"][0]["joint_trajectory"]["points"] = first["trajectory"][0][
        "joint_trajectory"
    ]["points"][:5]
    stream = dump(first) + "---\n" + once
    with caplog.at_level("WARNING", logger="mmtrack"):
        plan = build_plan(parse_plan_text(stream, "yaml", "echo.yaml"), robot)
    np.testing.assert_allclose(plan.base, expected.base, atol=1e-9)
    assert "2 MoveIt messages in the stream; planning the last (message 2)" in caplog.text
    path = tmp_path / "echo.yaml"
    path.write_text(stream)
    result = runner.invoke(app, ["plan", str(path)])
    assert result.exit_code == 0, result.output
    assert "warning: " in result.stderr and "planning the last" in result.stderr
    # a stream of plans that are not MoveIt messages: refused, as before
    plain = (TRAJECTORIES / "straight_pass.yaml").read_text()
    with pytest.raises(InputError, match="2 YAML documents separated by '---'"):
        parse_plan_text(plain + "---\n" + plain, "yaml", "two.yaml")


def test_a_moveit_file_takes_the_gripper_and_options_from_the_command_line(robot, tmp_path):
    """The same ``bag.gripper`` and ``bag.options`` as a bag: one way for every MoveIt input;
    a plan file that is not MoveIt refuses them."""
    doc, expected = moveit_document(robot)
    mmtrack = doc.pop("mmtrack")
    part = mmtrack.pop("part", None)
    options = tmp_path / "options.yaml"
    options.write_text(dump({k: v for k, v in mmtrack.items() if k != "gripper"}))
    path = tmp_path / "display.yaml"
    path.write_text(dump(doc))
    gripper = ["--set", "bag.gripper.joint=finger_joint", "--set", "bag.gripper.closed_above=0.4"]
    args = ["plan", str(path), *gripper, "--set", f"bag.options={options}", "--json", "-q"]
    result = runner.invoke(app, [*args, "-o", str(tmp_path / "r.h5")])
    assert result.exit_code == 0, result.output
    summary = strict_json(result.stdout)
    assert summary["rows"] == len(expected.base)
    from mmtrack.plan.bag import BagImportConfig, GripperSpec, given_options

    cfg = BagImportConfig(
        gripper=GripperSpec(joint="finger_joint", closed_above=0.4), options=str(options)
    )
    plan = build_plan(read_plan_file(path, None, given_options(cfg)), robot)
    np.testing.assert_array_equal(plan.gripper, expected.gripper)
    assert plan.grasp_window == expected.grasp_window
    assert part is None or plan.part is not None
    result = runner.invoke(app, ["plan", str(path), "--set", "bag.gripper.topic=/g", "-o", "-"])
    assert result.exit_code == 3 and "a gripper topic is read from a bag" in result.stderr
    csv = tmp_path / "plan.csv"
    csv.write_text("t,x,y,theta\n0,0,0,0\n1,1,0,0\n")
    result = runner.invoke(app, ["plan", str(csv), *gripper, "-o", str(tmp_path / "c.h5")])
    assert result.exit_code == 3 and "for MoveIt trajectories and bags" in result.stderr


def test_moveit_gripper_hint_is_balanced(robot):
    doc, _ = moveit_document(robot)
    no_gripper = {k: v for k, v in doc.items() if k != "mmtrack"}
    with pytest.raises(InputError) as caught:
        parse_plan_text(dump(no_gripper), "yaml", "m.yaml")
    message = str(caught.value)
    assert message.count("{") == message.count("}")
    assert "{gripper: {joint: NAME, closed_above: VALUE}}" in message

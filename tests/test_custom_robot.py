"""A user's own robot YAML + URDF (here a 7-DoF arm) works end to end."""

import re

import numpy as np
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.model.robot import load_robot
from mmtrack.plan.files import parse_plan_text
from mmtrack.plan.retime import retime
from mmtrack.plan.validate import build_plan
from tests.strict import strict_json

from .conftest import ROOT

ROBOTS = ROOT / "mmtrack" / "configs" / "robots"


def make_7dof(tmp_path):
    """UR5 with an extra revolute joint between the wrist and the flange."""
    urdf = (ROBOTS / "ur5.urdf").read_text()
    urdf = urdf.replace(
        '<joint name="tool0_fixed_joint" type="fixed">\n    <parent link="wrist_3_link"/>',
        '<joint name="extra_joint" type="revolute">\n    <parent link="wrist_3_link"/>\n'
        '    <child link="extra_link"/>\n    <origin xyz="0 0 0.05" rpy="0 0 0"/>\n'
        '    <axis xyz="1 0 0"/>\n    <limit lower="-3" upper="3" velocity="2" effort="10"/>\n'
        '  </joint>\n  <link name="extra_link">\n    <inertial>\n      <mass value="0.3"/>\n'
        '      <origin xyz="0 0 0.02" rpy="0 0 0"/>\n'
        '      <inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/>\n'
        "    </inertial>\n  </link>\n"
        '  <joint name="tool0_fixed_joint" type="fixed">\n    <parent link="extra_link"/>',
    )
    (tmp_path / "arm7.urdf").write_text(urdf)
    yaml_text = (ROBOTS / "smb_ur5.yaml").read_text()
    yaml_text = yaml_text.replace("name: smb_ur5", "name: smb_arm7").replace(
        "urdf: ur5.urdf", "urdf: arm7.urdf"
    )

    def add_value(match, value):
        return match.group(0).replace("]", f", {value}]", 1)

    for key, value in (
        ("joint_velocity", "2.0"),
        ("joint_acceleration", "6.0"),
        ("joint_jerk", "60.0"),
        ("joint_torque", "10.0"),
        ("transport", "0.0"),
    ):
        yaml_text = re.sub(rf"{key}: \[[^\]]*\]", lambda m, v=value: add_value(m, v), yaml_text)
    (tmp_path / "arm7.yaml").write_text(yaml_text)
    return tmp_path / "arm7.yaml"


def test_seven_dof_robot_plans_and_retimes(tmp_path):
    path = make_7dof(tmp_path)
    robot = load_robot(path)
    assert robot.n_arm == 7 and robot.joint_names[-1] == "extra_joint"
    q = "0.0,-2.0,1.9,-1.47,-1.5708,0.0"
    text = "x,y,theta,q1,q2,q3,q4,q5,q6,q7,gripper\n" + "\n".join(
        f"{0.05 * i},0,0,{q},{0.1 * i},0" for i in range(20)
    )
    plan = build_plan(parse_plan_text(text, "csv", "seven.csv"), robot)
    ref = retime(robot, plan).reference
    assert ref.q.shape[1] == 7
    assert np.all(np.abs(ref.qd[:, 6]) <= 2.0 * (1 + 1e-9))
    result = CliRunner().invoke(app, ["generate", "--robot", str(path), "--shape", "straight"])
    assert result.exit_code == 0, result.output
    gen = tmp_path / "gen.yaml"
    gen.write_text(result.stdout)
    result = CliRunner().invoke(app, ["plan", str(gen), "--robot", str(path), "--json", "-q"])
    assert result.exit_code == 0, result.output
    assert strict_json(result.stdout)["robot"] == "smb_arm7"


def test_limit_arrays_must_match_arm(tmp_path):
    path = make_7dof(tmp_path)
    path.write_text(path.read_text().replace(", 10.0]", "]"))
    result = CliRunner().invoke(app, ["plan", "x.csv", "--robot", str(path)])
    assert result.exit_code == 3
    assert "limits.joint_torque: expected 7 values" in result.stderr

"""Plan import: validation messages, round trips, and a property test."""

import contextlib
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mmtrack.errors import InputError, MmtrackError
from mmtrack.plan.files import format_plan, parse_plan_text, read_plan_file
from mmtrack.plan.validate import build_plan

from .conftest import TRAJECTORIES

HEADER = "t,x,y,theta,q1,q2,q3,q4,q5,q6,gripper"
Q = "0.0,-2.0,1.9,-1.47,-1.5708,0.0"


def csv_plan(rows):
    return HEADER + "\n" + "\n".join(rows) + "\n"


GOOD = [f"0,0,0,0,{Q},0", f"1,0.1,0,0,{Q},0", f"2,0.2,0,0,{Q},0"]


def load(text, robot, fmt="csv"):
    return build_plan(parse_plan_text(text, fmt, "p.csv"), robot)


def test_minimal_csv_plan(robot):
    plan = load(csv_plan(GOOD), robot)
    assert plan.n_rows == 3 and plan.grasp_window is None
    np.testing.assert_allclose(plan.base[:, 0], [0, 0.1, 0.2])


@pytest.mark.parametrize(
    ("rows", "message"),
    [
        ([f"0,0,0,0,{Q},0"], "at least 2 points"),
        (
            [f"0,0,0,0,{Q},0", f"1,nan,0,0,{Q},0"],
            "line 3, column 'x': value nan is not a finite number",
        ),
        ([f"0,0,0,0,{Q},0", f"0,0.1,0,0,{Q},0"], "line 3, column 't': time 0.0 not after"),
        ([f"0,0,0,0,{Q},0", f"1,0,0,0,{Q},0"], "line 3: duplicate of the previous point"),
        ([f"0,0,0,0,{Q},0", f"1,0.1,0,0,{Q},2"], "column 'gripper': '2' is not 0 or 1"),
        ([f"0,0,0,0,{Q},0", f"1,0.1,0.1,0,{Q},0"], "sideways"),
        ([f"0,0,0,0,{Q},0", f"1,0.1,0,2.5,{Q},0"], "heading jumps"),
        ([f"0,0,0,0,{Q},0", f"1,-0.1,0,0,{Q},0"], "backwards"),
        ([f"0,0,0,0,{Q},1", f"1,0.1,0,0,{Q},1"], "outside the plan"),
        (["0,0,0,0,0,-2,1.9,-1.47,7.0,0,0", f"1,0.1,0,0,{Q},0"], "column 'q5': 7.0000 rad outside"),
        ([f"0,0,0,0,{Q},0", f"1,0.1,0,0,{Q}"], "line 3: 10 values for 11 columns"),
    ],
)
def test_validation_messages(robot, rows, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load(csv_plan(rows), robot)


def test_heading_wraps_silently(robot):
    # pi - 0.001 then -pi + 0.0005 is a 1.5 mrad left turn, not a 2 pi jump
    rows = [
        f"0,0,0,{math.pi - 0.001},{Q},0",
        f"1,-0.1,0.0,{math.pi - 0.001},{Q},0",
        f"2,-0.2,0.0,{-math.pi + 0.0005},{Q},0",
    ]
    plan = load(csv_plan(rows), robot)
    assert np.abs(np.diff(plan.base[:, 2])).max() < 0.01


def test_unknown_and_missing_columns(robot):
    with pytest.raises(InputError, match="unknown column 'elbow'"):
        load("x,y,theta,q1,q2,q3,q4,q5,q6,gripper,elbow\n", robot)
    with pytest.raises(InputError, match="missing joint column 'q6'"):
        load("x,y,theta,q1,q2,q3,q4,q5,gripper\n0,0,0,0,0,0,0,0,0\n1,0,0,0,0,0,0,0,0\n", robot)
    with pytest.raises(InputError, match="missing column 'gripper'"):
        load("x,y,theta,q1,q2,q3,q4,q5,q6\n", robot)


def test_urdf_joint_names_accepted(robot):
    names = ",".join(robot.joint_names)
    text = f"x,y,theta,{names},gripper\n0,0,0,{Q},0\n0.1,0,0,{Q},0\n"
    assert load(text, robot).n_rows == 2


def test_part_defaults_to_ee_at_grasp(robot, straight_plan):
    text = format_plan(straight_plan, "csv")  # CSV carries no part: the default applies
    plan = load(text, robot)
    close = int(np.flatnonzero(np.diff(plan.gripper) == 1)[0]) + 1
    ee = robot.ee_pose(plan.base[close], plan.q[close]).translation
    np.testing.assert_allclose(plan.part.pose.position, ee, atol=1e-9)
    assert plan.grasp_window == straight_plan.grasp_window


@pytest.mark.parametrize("fmt", ["csv", "yaml", "json"])
def test_round_trip(robot, straight_plan, fmt):
    again = load(format_plan(straight_plan, fmt), robot, fmt)
    np.testing.assert_array_equal(again.base, straight_plan.base)
    np.testing.assert_array_equal(again.q, straight_plan.q)
    np.testing.assert_array_equal(again.gripper, straight_plan.gripper)
    assert again.phase == straight_plan.phase
    assert again.grasp_window == straight_plan.grasp_window
    if fmt != "csv":
        assert again.part == straight_plan.part
        assert again.stations == straight_plan.stations
        twice = load(format_plan(again, fmt), robot, fmt)
        assert format_plan(twice, fmt) == format_plan(again, fmt)


def test_points_form_with_q_lists(robot):
    text = """
joint_names: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]
notes: two points
points:
  - {x: 0.0, y: 0.0, theta: 0.0, q: [0.0, -2.0, 1.9, -1.47, -1.5708, 0.0], gripper: 0}
  - {x: 0.1, y: 0.0, theta: 0.0, q: [0.0, -2.0, 1.9, -1.47, -1.5708, 0.1], gripper: 0}
"""
    plan = load(text, robot, "yaml")
    assert plan.notes == "two points" and plan.q[1, 5] == 0.1


@pytest.mark.parametrize("path", sorted(TRAJECTORIES.glob("*.*")))
def test_shipped_plans_import(robot, path):
    plan = build_plan(read_plan_file(path), robot)
    assert plan.grasp_window is not None and plan.part is not None


cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-5, 5),
    st.text(max_size=4),
    st.sampled_from(["", "nan", "inf", "1e400", "0", "1"]),
)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(rows=st.lists(st.lists(cells, min_size=0, max_size=12), max_size=6))
def test_csv_importer_only_raises_our_errors(robot, rows):
    text = HEADER + "\n" + "\n".join(",".join(str(c) for c in row) for row in rows)
    with contextlib.suppress(MmtrackError):
        load(text, robot)


yaml_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.floats(), st.integers(), st.text(max_size=5)),
    lambda children: st.one_of(
        st.lists(children, max_size=4),
        st.dictionaries(
            st.sampled_from(
                [
                    "points",
                    "columns",
                    "x",
                    "y",
                    "theta",
                    "q",
                    "gripper",
                    "t",
                    "part",
                    "position",
                    "stations",
                    "notes",
                    "joint_names",
                    "grasp_window",
                    "allow_reverse",
                ]
            ),
            children,
            max_size=5,
        ),
    ),
    max_leaves=20,
)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=yaml_values)
def test_json_importer_only_raises_our_errors(robot, data):
    import json

    with contextlib.suppress(MmtrackError):
        load(json.dumps(data), robot, "json")

"""Values a parser allows but mmtrack must refuse, each with its documented exit code and
nothing written: numbers and keys YAML allows, work implied by a value, values accepted
silently before, damaged HDF5 attributes, a file quoted from elsewhere, a closed stderr."""

import shutil
import subprocess
import sys

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.model.robot import robot_config_path

from .conftest import TRAJECTORIES

runner = CliRunner()
PLAN = str(TRAJECTORIES / "straight_pass.yaml")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("mpc:\n  horizon: " + "9" * 400 + "\n", "integer of 400 digits out of range"),
        ("mpc:\n  obstacle_margin: " + "9" * 400 + "\n", "integer of 400 digits out of range"),
        ("mpc:\n  horizon: " + "9" * 5000 + "\n", "integer of 5000 digits out of range"),
        ("mpc:\n  horizon: 0x" + "f" * 17 + "\n", "out of range"),
        ("? [a, b]: 1\n", "line 1, column 3: a mapping key must be text"),
        ("1: x\n", "line 1, column 1: a mapping key must be text"),
        ("mpc: {weights: {ee_position: -1.0}}\n", "greater than or equal to 0"),
        ("mpc: {slack_weight: -5.0}\n", "greater than 0"),
    ],
)
def test_numbers_and_keys_yaml_allows_are_bad_input(tmp_path, text, message):
    config = tmp_path / "c.yaml"
    config.write_text(text)
    out = tmp_path / "run.h5"
    result = runner.invoke(app, ["simulate", PLAN, "--config", str(config), "-o", str(out)])
    assert result.exit_code == 3, result.output
    assert message in result.stderr.replace("\n", ""), result.stderr
    assert "Traceback" not in result.output and not out.exists()


def test_a_file_named_as_a_robot_is_never_quoted(tmp_path):
    """A robot file that is not YAML (a secrets file named by mistake): the error says
    where and what, not what the file says."""
    secret = tmp_path / "secrets.env"
    secret.write_text("API_TOKEN=hunter2: x: y\n")
    for args in (["--robot", str(secret)], ["--config", str(tmp_path / "c.yaml")]):
        (tmp_path / "c.yaml").write_text(f"robot: {secret}\n")
        result = runner.invoke(app, ["plan", PLAN, *args, "-o", str(tmp_path / "r.h5")])
        assert result.exit_code == 3, result.output
        assert "line 1, column" in result.stderr and "hunter2" not in result.output


def test_an_initial_offset_beyond_a_tracking_error_is_a_usage_error(tmp_path):
    out = tmp_path / "run.h5"
    for offset in ("1e300,0,0", "0,6,0", "0,0,4"):
        result = runner.invoke(app, ["simulate", PLAN, "--initial-offset", offset, "-o", str(out)])
        assert result.exit_code == 2 and "at most 5 m" in result.stderr, result.output
    assert not out.exists()


def test_a_limit_that_makes_the_motion_endless_is_infeasible_at_once(tmp_path):
    """A wheel-speed limit of 1e-9 rad/s asked the dense check for a 161 TiB array."""
    text = robot_config_path("smb_ur5").read_text()
    urdf = robot_config_path("smb_ur5").with_name("ur5.urdf")
    robot = tmp_path / "robot.yaml"
    robot.write_text(
        text.replace("wheel_speed: 21.87", "wheel_speed: 1.0e-9").replace("ur5.urdf", str(urdf))
    )
    out = tmp_path / "r.h5"
    result = runner.invoke(app, ["plan", PLAN, "--robot", str(robot), "-o", str(out)])
    assert result.exit_code == 4, result.output
    assert "more than 3600 s" in result.stderr and not out.exists()


def test_stations_need_positive_sizes(tmp_path):
    plan = tmp_path / "plan.yaml"
    text = (TRAJECTORIES / "straight_pass.yaml").read_text()
    assert "size: [0.4, 0.4, 0.75]" in text
    plan.write_text(text.replace("size: [0.4, 0.4, 0.75]", "size: [0.4, -0.4, 0.75]", 1))
    result = runner.invoke(app, ["plan", str(plan), "-o", str(tmp_path / "r.h5")])
    assert result.exit_code == 3 and "positive lengths" in result.stderr, result.output


def test_a_plan_of_too_many_rows_is_refused_before_it_is_parsed(tmp_path):
    plan = tmp_path / "plan.csv"
    rows = "\n".join(f"{0.01 * k:.2f},{0.001 * k:.3f},0,0" for k in range(200_001))
    plan.write_text("t,x,y,theta\n" + rows + "\n")
    result = runner.invoke(app, ["plan", str(plan), "-o", str(tmp_path / "r.h5")])
    assert result.exit_code == 3 and "at most 200,000" in result.stderr, result.output


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    folder = tmp_path_factory.mktemp("planned")
    reference, run = folder / "sp.h5", folder / "sp.run.h5"
    assert runner.invoke(app, ["plan", PLAN, "-o", str(reference), "-q"]).exit_code == 0
    args = ["simulate", str(reference), "-o", str(run), "-q", "--set", "mpc.horizon=10"]
    assert runner.invoke(app, args).exit_code == 0
    return reference, run


def test_a_reference_outside_the_joint_limits_is_refused(planned, tmp_path):
    reference = tmp_path / "edited.h5"
    shutil.copy(planned[0], reference)
    with h5py.File(reference, "r+") as f:
        q = f["reference/q"][...]
        q[100:, 1] = 50.0  # shoulder lift at 50 rad
        f["reference/q"][...] = q
    out = tmp_path / "run.h5"
    result = runner.invoke(app, ["simulate", str(reference), "-o", str(out)])
    assert result.exit_code == 3, result.output
    assert "shoulder_lift_joint at 50 rad" in result.stderr and not out.exists()


@pytest.mark.parametrize("damage", ["no config", "kind as an array", "schema as an array"])
def test_damaged_root_attributes_are_io_failures(planned, tmp_path, damage):
    run = tmp_path / "run.h5"
    shutil.copy(planned[1], run)
    with h5py.File(run, "r+") as f:
        if damage == "no config":
            del f.attrs["config"]
        else:
            key = damage.split()[0]
            value = f.attrs[key]
            del f.attrs[key]
            f.attrs[key] = np.array([value, value], dtype=h5py.string_dtype())
    result = runner.invoke(app, ["export", str(run), "--what", "summary", "-o", "-"])
    assert result.exit_code == 5, result.output
    assert str(run) in result.stderr and "Traceback" not in result.output


def test_a_closed_stderr_keeps_the_exit_code(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("x: [\n")
    command = [sys.executable, "-m", "mmtrack", "plan", str(bad), "-o", str(tmp_path / "r.h5")]
    result = subprocess.run(command, stderr=subprocess.DEVNULL, check=False, close_fds=True)
    assert result.returncode == 3
    closed = subprocess.run(  # the shell's 2>&-
        f"{' '.join(command)} 2>&-", shell=True, check=False, capture_output=False
    )
    assert closed.returncode == 3 and not (tmp_path / "r.h5").exists()

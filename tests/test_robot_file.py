"""The robot travels with the reference: files record it, simulate tracks with it."""

import h5py
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.io.hdf5 import read_reference
from mmtrack.model.robot import load_robot, robot_config_path
from mmtrack.model.robot_file import robot_fingerprint, robot_from_record
from tests.strict import strict_json

from .conftest import TRAJECTORIES

runner = CliRunner()
PLAN = str(TRAJECTORIES / "straight_pass.yaml")


def _slow_robot(tmp_path):
    """The shipped robot under another name, with half the base speed."""
    shipped = robot_config_path("smb_ur5")
    text = shipped.read_text().replace("name: smb_ur5", "name: slow_smb")
    text = text.replace("base_v: 1.0 ", "base_v: 0.5 ")
    text = text.replace("ur5.urdf", str(shipped.with_name("ur5.urdf")))
    assert "base_v: 0.5" in text and "slow_smb" in text
    path = tmp_path / "slow.yaml"
    path.write_text(text)
    return path


def test_reference_records_its_robot_and_it_round_trips(tmp_path):
    robot_file = _slow_robot(tmp_path)
    ref = tmp_path / "ref.h5"
    args = ["plan", PLAN, "--robot", str(robot_file), "-q", "-o", str(ref)]
    assert runner.invoke(app, args).exit_code == 0
    with h5py.File(ref) as f:
        assert strict_json(f["robot/config"][()])["name"] == "slow_smb"
        assert b"<robot" in f["robot/urdf"][()]
    _, meta = read_reference(ref)
    recorded = robot_from_record(meta, str(ref))
    assert recorded is not None and recorded.name == "slow_smb"
    assert recorded.limits.base_v == 0.5
    assert robot_fingerprint(recorded) == robot_fingerprint(load_robot(robot_file))
    assert robot_fingerprint(recorded) != robot_fingerprint(load_robot())


def test_simulate_tracks_with_the_recorded_robot_and_refuses_another(tmp_path):
    robot_file = _slow_robot(tmp_path)
    ref, run = tmp_path / "ref.h5", tmp_path / "run.h5"
    args = ["plan", PLAN, "--robot", str(robot_file), "-q", "-o", str(ref)]
    assert runner.invoke(app, args).exit_code == 0
    fast = ["--set", "mpc.horizon=10"]
    result = runner.invoke(app, ["simulate", str(ref), "-q", "--json", "-o", str(run), *fast])
    assert result.exit_code == 0, result.output
    stats = strict_json(result.stdout)
    assert stats["robot"] == "slow_smb" and stats["limits"]["base_v"]["peak_pct"] > 90
    with h5py.File(run) as f:  # the run carries it on
        assert strict_json(f["robot/config"][()])["limits"]["base_v"] == 0.5
    result = runner.invoke(app, ["simulate", str(ref), "-q", "--robot", "smb_ur5", *fast])
    assert result.exit_code == 2
    assert "retimed for robot 'slow_smb'" in result.stderr.replace("\n", " ")
    same = ["simulate", str(ref), "-q", "--robot", str(robot_file), *fast]
    assert runner.invoke(app, same).exit_code == 0

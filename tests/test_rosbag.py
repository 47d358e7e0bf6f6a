"""A run exported as a rosbag2 (MCAP) folder, read back with the ``rosbags`` library: the
same stamps, values and frames as the run file; never a partial or replaced foreign folder."""

import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.jobs.export import load_run
from mmtrack.model.robot_file import robot_from_record
from mmtrack.model.state import StateLayout
from mmtrack.report.rosbag import run_obstacles

from .conftest import TRAJECTORIES

runner = CliRunner()
TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)


@pytest.fixture(scope="module")
def obstacle_run(tmp_path_factory):
    """pick_and_place under obstacle_path (a post appears at 7 s)."""
    folder = tmp_path_factory.mktemp("bag")
    run = folder / "run.h5"
    plan = str(TRAJECTORIES / "pick_and_place.yaml")
    result = runner.invoke(
        app, ["simulate", plan, "--scenario", "obstacle_path", "-o", str(run), "-q"]
    )
    assert result.exit_code == 0, result.output
    return run


def read_bag(folder):
    topics: dict[str, list] = {}
    with Reader(folder) as reader:
        assert next(folder.glob("*.mcap")).stat().st_size > 0  # MCAP storage
        for connection, stamp, raw in reader.messages():
            message = TYPESTORE.deserialize_cdr(raw, connection.msgtype)
            topics.setdefault(connection.topic, []).append((stamp, message))
    return topics


def test_bag_round_trip_equals_the_run(obstacle_run, tmp_path):
    bag = tmp_path / "run_bag"
    result = runner.invoke(
        app, ["export", str(obstacle_run), "--format", "rosbag2", "-o", str(bag)]
    )
    assert result.exit_code == 0, result.output
    run = load_run(str(obstacle_run))
    robot = robot_from_record(run.meta, str(obstacle_run))
    L = StateLayout(robot.n_arm)
    topics = read_bag(bag)
    t = run.data["t"]
    ns = np.round(t * 1e9).astype(np.int64)
    states = topics["/joint_states"]
    assert [s for s, _ in states] == ns.tolist()
    first = states[0][1]
    assert first.name == list(robot.joint_names)
    assert first.header.stamp.sec == 0 and first.header.stamp.nanosec == 0
    positions = np.array([m.position for _, m in states])
    np.testing.assert_array_equal(positions, run.data["state"][:, L.q])
    efforts = np.array([m.effort for _, m in states])
    np.testing.assert_array_equal(efforts, run.data["command"][:, L.tau])
    setpoints = np.array([m.points[0].positions for _, m in topics["/joint_trajectory"]])
    np.testing.assert_array_equal(setpoints, run.data["joint_position_setpoint"])
    twists = np.array([(m.linear.x, m.angular.z) for _, m in topics["/cmd_vel"]])
    np.testing.assert_array_equal(twists, run.data["base_twist_cmd"])
    errors = np.array([m.data for _, m in topics["/tracking_error"]])
    np.testing.assert_array_equal(errors, run.data["errors"])
    # frames: the measured base in the world, the EE in the base, as the robot's FK says
    k = 300
    tf = {
        (tr.header.frame_id, tr.child_frame_id): tr.transform
        for tr in topics["/tf"][k][1].transforms
    }
    ee = robot.config.ee_frame
    assert set(tf) == {
        ("world", "base_link"), ("base_link", ee),
        ("world", "base_link_reference"), ("base_link_reference", f"{ee}_reference"),
    }  # fmt: skip
    x = run.data["state"][k]
    assert tf["world", "base_link"].translation.x == pytest.approx(x[0])
    assert 2 * np.arctan2(
        tf["world", "base_link"].rotation.z, tf["world", "base_link"].rotation.w
    ) == pytest.approx(x[2])
    world_ee = robot.ee_pose(x[L.pose], x[L.q]).translation
    base = tf["world", "base_link"].translation
    in_base = tf["base_link", ee].translation
    c, s = np.cos(x[2]), np.sin(x[2])
    rebuilt = [
        base.x + c * in_base.x - s * in_base.y,
        base.y + s * in_base.x + c * in_base.y,
        in_base.z,
    ]
    np.testing.assert_allclose(rebuilt, world_ee, atol=1e-9)
    # the post: from when it appears (7 s), where the scenario puts it
    markers = topics["/obstacles"]
    appears = run_obstacles(run)[0].appears_at  # placed on the plan: about 7.1 s here
    assert 6.9 < appears < 7.2 and run_obstacles(run)[0].anchor is None
    present = t >= appears - 1e-9
    assert markers[0][0] == ns[present][0] and len(markers) == int(present.sum())
    post = markers[0][1].markers[0]
    assert post.ns == "post" and post.header.frame_id == "world"


def test_bag_output_is_never_partial_or_foreign(obstacle_run, tmp_path):
    bag = tmp_path / "bag"
    args = ["export", str(obstacle_run), "--format", "rosbag2", "-o", str(bag)]
    assert runner.invoke(app, args).exit_code == 0
    again = runner.invoke(app, args)
    assert again.exit_code == 5 and "--force" in again.stderr
    assert runner.invoke(app, [*args, "--force"]).exit_code == 0
    assert len(read_bag(bag)["/joint_states"]) > 0
    mine = tmp_path / "my_folder"
    mine.mkdir()
    (mine / "thesis.tex").write_text("keep me")
    result = runner.invoke(
        app, ["export", str(obstacle_run), "--format", "rosbag2", "-o", str(mine), "--force"]
    )
    assert result.exit_code == 5 and "not a rosbag2 folder" in result.stderr
    assert (mine / "thesis.tex").read_text() == "keep me"
    result = runner.invoke(app, ["export", str(obstacle_run), "--format", "rosbag2"])
    assert result.exit_code == 2 and "-o DIR" in result.stderr
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".mmtrack-bag-")]


def decode_with_mcap(folder):
    """Every message of the bag's MCAP file decoded by Foxglove's own readers (``mcap`` and
    ``mcap-ros2-support``: the schemas stored in the file, CDR), independently of rosbags."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    [path] = folder.glob("*.mcap")
    topics: dict[str, list] = {}
    with path.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            topics.setdefault(channel.topic, []).append((message.log_time, decoded))
    return topics


@pytest.fixture(scope="module")
def run_bag(obstacle_run, tmp_path_factory):
    """The obstacle run exported as a bag through the CLI."""
    bag = tmp_path_factory.mktemp("run_bag") / "run_bag"
    result = runner.invoke(
        app, ["export", str(obstacle_run), "--format", "rosbag2", "-o", str(bag)]
    )
    assert result.exit_code == 0, result.output
    return bag


def test_run_bag_decodes_with_the_mcap_libraries(run_bag):
    bag = run_bag
    ours, theirs = read_bag(bag), decode_with_mcap(bag)
    assert set(theirs) == set(ours)
    for topic, messages in ours.items():
        assert [stamp for stamp, _ in theirs[topic]] == [stamp for stamp, _ in messages]
    (_, first), (_, mine) = theirs["/joint_states"][5], ours["/joint_states"][5]
    assert list(first.position) == mine.position.tolist() and list(first.name) == mine.name
    (_, tf), (_, tf_mine) = theirs["/tf"][-1], ours["/tf"][-1]
    assert [t.child_frame_id for t in tf.transforms] == [
        t.child_frame_id for t in tf_mine.transforms
    ]


def test_bag_draws_the_part_and_the_stations(obstacle_run, run_bag):
    [(stamp, scene)] = read_bag(run_bag)["/scene"]
    meta = load_run(str(obstacle_run)).meta["scene"]
    part, *stations = scene.markers
    assert stamp == 0 and part.ns == "part" and part.header.frame_id == "world"
    p = part.pose.position
    assert np.allclose([p.x, p.y, p.z], meta["part"]["position"], atol=1e-12)
    assert [m.ns for m in stations] == [s["name"] for s in meta["stations"]]
    for marker, station in zip(stations, meta["stations"]):  # a box under the top surface
        top = marker.pose.position.z + marker.scale.z / 2
        assert np.isclose(top, station["position"][2], atol=1e-12)

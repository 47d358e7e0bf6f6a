"""A run exported as a Rerun recording (``.rrd``), loaded back with the SDK's reader: the
expected entities on the run's time range, the values of the series, obstacles from when
they appear; the whole pipeline from a plan bag (MoveIt plan bag → simulate → .rrd)."""

import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.jobs.export import load_run
from mmtrack.model.robot import load_robot
from mmtrack.plan.bag import write_plan_bag
from mmtrack.plan.files import read_plan_file
from mmtrack.plan.validate import build_plan

from .conftest import TRAJECTORIES

rerun_chunk = pytest.importorskip("rerun.chunk")
runner = CliRunner()


def read_recording(path):
    """Entity → (times [s] of its temporal rows, its record batches)."""
    entities: dict[str, tuple[list[float], list]] = {}
    for chunk in rerun_chunk.RrdReader(path).stream():
        times, batches = entities.setdefault(chunk.entity_path, ([], []))
        batch = chunk.to_record_batch()
        batches.append(batch)
        if "time" in batch.schema.names:
            times.extend(t.total_seconds() for t in batch.column("time").to_pylist())
    return entities


@pytest.fixture(scope="module")
def bag_run(tmp_path_factory):
    """straight_pass as a DisplayTrajectory bag, simulated under obstacle_path."""
    folder = tmp_path_factory.mktemp("rerun")
    robot = load_robot("smb_ur5")
    plan = build_plan(read_plan_file(TRAJECTORIES / "straight_pass.yaml"), robot)
    bag = folder / "straight_pass_display"
    write_plan_bag(plan, bag, "display", robot.name)
    run = folder / "run.h5"
    result = runner.invoke(
        app, ["simulate", str(bag), "--scenario", "obstacle_path", "-o", str(run), "-q"]
    )
    assert result.exit_code == 0, result.output
    return run


def test_recording_holds_the_run(bag_run, tmp_path):
    out = tmp_path / "run.rrd"
    result = runner.invoke(app, ["export", str(bag_run), "-o", str(out)])  # format from .rrd
    assert result.exit_code == 0, result.output
    run = load_run(str(bag_run))
    t = run.data["t"]
    entities = read_recording(out)
    for entity in (
        "/world/robot/spheres", "/world/robot/arm", "/world/robot/base", "/world/measured/ee",
        "/errors/ee_position_mm", "/limits/tool_speed", "/clearance",
    ):  # fmt: skip
        times = entities[entity][0]
        assert np.allclose(sorted(times), t, atol=1e-9), entity
    stations = [f"/world/stations/{s['name']}" for s in run.meta["scene"]["stations"]]
    assert stations
    for entity in (
        "/world/reference/ee_trail",
        "/world/measured/ee_trail",
        "/world/part",
        *stations,
    ):
        assert entities[entity][0] == [], entity  # static
    values = np.concatenate(
        [b.column("Scalars:scalars").to_numpy(zero_copy_only=False) for b in entities["/errors/ee_position_mm"][1]]
    )  # fmt: skip
    assert np.allclose(np.concatenate(values), 1e3 * run.data["errors"][:, 0])
    [obstacle] = [e for e in entities if e.startswith("/world/obstacles/")]
    appears = run.meta["scenario"]["obstacles"][0]["appears_at"]
    assert min(entities[obstacle][0]) == pytest.approx(t[np.searchsorted(t, appears - 1e-9)])


def test_no_rerun_sdk_is_a_usage_error(bag_run, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "rerun", None)
    out = tmp_path / "run.rrd"
    result = runner.invoke(app, ["export", str(bag_run), "--format", "rerun", "-o", str(out)])
    assert result.exit_code == 2
    assert "mmtrack[viz]" in result.output and not out.exists()


def test_recording_is_never_stdout_and_never_replaces_without_force(bag_run, tmp_path):
    result = runner.invoke(app, ["export", str(bag_run), "--format", "rerun"])
    assert result.exit_code == 2 and "-o FILE.rrd" in result.output
    out = tmp_path / "run.rrd"
    out.write_text("mine")
    result = runner.invoke(app, ["export", str(bag_run), "-o", str(out)])
    assert result.exit_code != 0 and out.read_text() == "mine"

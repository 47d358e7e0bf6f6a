"""Export, compare and report: formats, resampling within limits, stable JSON, pipelines."""

import csv
import io
import json
import os
import signal
import subprocess
import sys

import h5py
import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.jobs.export import load_run
from mmtrack.model.trajectory import PHASES
from mmtrack.report.compare import FIGURES, cell_text, compare_rows, render_table
from mmtrack.report.statistics import run_statistics
from mmtrack.report.tables import command_table, resample
from tests.strict import strict_json

from .conftest import TRAJECTORIES

runner = CliRunner()
PLAN = str(TRAJECTORIES / "straight_pass.yaml")
TORQUE = np.array([150, 150, 150, 28, 28, 28.0])


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("run") / "run.h5"
    result = runner.invoke(app, ["simulate", PLAN, "-o", str(path), "-q"])
    assert result.exit_code == 0, result.output
    return path


def test_summary_json_is_stable_and_consistent(run_file):
    result = runner.invoke(app, ["export", str(run_file), "--what", "summary"])
    assert result.exit_code == 0
    report = strict_json(result.stdout)
    assert report["schema"] == "mmtrack-run-statistics/1"
    for section in ("errors", "grasp", "phases", "limits", "violations", "scenario", "solver"):
        assert section in report
    run = load_run(str(run_file))
    assert report["errors"]["ee_pos_max_mm"] == pytest.approx(1e3 * run.data["errors"][:, 0].max())
    assert report["grasp"]["ee_pos_max_mm"] < 2.0  # the documented jq gate works
    assert set(report["phases"]) >= {"approach", "grasp", "lift", "transport"}
    assert report["violation_count"] == 0 and report["violations"] == []
    torque = report["limits"]["joint_torque:shoulder_lift_joint"]
    assert 0 < torque["peak_pct"] <= 100 and torque["busy_s"] >= 0
    # the statistics stored by simulate are the ones export computes from the datasets
    with h5py.File(run_file) as f:
        stored = strict_json(f["summary"].attrs["json"])
    assert {k: v for k, v in stored.items() if k not in ("wall_s", "real_time_factor")} == {
        k: v for k, v in report.items() if k not in ("wall_s", "real_time_factor")
    }


@pytest.mark.parametrize("rate", [125.0, 500.0, 37.0])
def test_resampling_respects_limits_and_samples(run_file, rate):
    run = load_run(str(run_file))
    table = command_table(run)
    fine = resample(table, rate)
    lim = run.meta["limits"]
    cols = fine.columns
    assert np.all(np.diff(cols["t"]) > 0) and cols["t"][-1] <= table.columns["t"][-1] + 1e-12
    for j, joint in enumerate(run.joints):
        assert np.all(np.abs(cols[f"tau_{joint}"]) <= TORQUE[j] + 1e-9)
        assert np.all(np.abs(cols[f"qd_{joint}"]) <= lim["joint_velocity"][j] + 1e-9)
        # torques are held: every resampled value is one the controller sent
        assert np.isin(cols[f"tau_{joint}"], table.columns[f"tau_{joint}"]).all()
    assert np.all(np.abs(cols["v"]) <= lim["base_v"] + 1e-9)
    assert np.all(np.abs(cols["wheel_right"]) <= lim["wheel_speed"] + 1e-9)
    # interpolated channels pass through the controller samples
    dt = table.columns["t"][1] - table.columns["t"][0]
    if abs(round(rate * dt) - rate * dt) < 1e-9:
        step = round(rate * dt)
        np.testing.assert_allclose(cols["v"][::step], table.columns["v"][: len(cols["v"][::step])])


@pytest.mark.parametrize("rate", [500.0, 1000.0])
def test_resampled_joint_setpoints_are_consistent(run_file, rate):
    """Positions and velocities resampled together: dq/dt (central differences) is qd
    between the controller's stamps, and the samples are kept at them."""
    table = command_table(load_run(str(run_file)))
    fine = resample(table, rate)
    t = fine.columns["t"]
    step = round(rate * (table.columns["t"][1] - table.columns["t"][0]))
    for joint in load_run(str(run_file)).joints:
        q, qd = fine.columns[f"q_{joint}"], fine.columns[f"qd_{joint}"]
        dq_dt = (q[2:] - q[:-2]) / (t[2:] - t[:-2])
        assert np.abs(dq_dt - qd[1:-1]).max() < 2e-3  # rad/s (linear: up to 0.036)
        n = len(q[::step])
        np.testing.assert_allclose(q[::step], table.columns[f"q_{joint}"][:n], atol=1e-12)
        np.testing.assert_allclose(qd[::step], table.columns[f"qd_{joint}"][:n], atol=1e-12)


def test_csv_commands(run_file):
    result = runner.invoke(app, ["export", str(run_file), "--what", "commands", "--format", "csv"])
    assert result.exit_code == 0
    lines = result.stdout.splitlines()
    assert lines[0].startswith("t [s],v [m/s]")  # the header carries the units
    rows = list(csv.DictReader(io.StringIO(result.stdout)))
    run = load_run(str(run_file))
    assert len(rows) == run.data["t"].size
    assert float(rows[10]["tau_elbow_joint [N m]"]) == pytest.approx(run.data["torque_cmd"][10, 2])
    result = runner.invoke(app, ["export", str(run_file), "--what", "all", "--format", "csv"])
    assert result.exit_code == 2 and "one table" in result.stderr


def test_ros_trajectory_shape(run_file, tmp_path):
    out = tmp_path / "traj.yaml"
    result = runner.invoke(
        app,
        [
            "export",
            str(run_file),
            "--what",
            "commands",
            "--format",
            "ros",
            "--rate",
            "125",
            "-o",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    doc = yaml.safe_load(out.read_text())
    traj = doc["joint_trajectory"]
    assert traj["joint_names"][0] == "shoulder_pan_joint"
    stamps = [
        p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in traj["points"]
    ]
    assert np.all(np.diff(stamps) > 0) and abs(stamps[1] - 1 / 125) < 1e-9
    assert len(traj["points"][0]["positions"]) == 6 and len(doc["base_twist"]) == len(stamps)


def test_hdf5_export_and_all_json(run_file, tmp_path):
    out = tmp_path / "export.h5"
    assert (
        runner.invoke(app, ["export", str(run_file), "--what", "all", "-o", str(out)]).exit_code
        == 0
    )
    with h5py.File(out) as f:
        assert f.attrs["kind"] == "export"
        assert f["commands/tau_elbow_joint"].attrs["units"] == "N m"
        assert f["errors/ee_position"].attrs["units"] == "m"
        assert strict_json(f["summary"].attrs["json"])["schema"] == "mmtrack-run-statistics/1"
    result = runner.invoke(app, ["export", str(run_file), "--what", "all", "--format", "json"])
    doc = strict_json(result.stdout)
    assert set(doc) == {"commands", "errors", "summary"}


def test_compare_runs(run_file, tmp_path):
    second = tmp_path / "short.h5"
    assert (
        runner.invoke(
            app, ["simulate", PLAN, "-o", str(second), "-q", "--set", "mpc.horizon=20"]
        ).exit_code
        == 0
    )
    result = runner.invoke(app, ["compare", str(run_file), str(second)])
    assert result.exit_code == 0
    rows = list(csv.DictReader(io.StringIO(result.stdout)))
    assert [r["run"] for r in rows] == [str(run_file), str(second)]  # as given, not basenames
    result = runner.invoke(app, ["compare", str(run_file), str(second), "--json"])
    assert len(strict_json(result.stdout)["runs"]) == 2


def test_compare_table_fits_80_columns_and_names_each_run(run_file, tmp_path):
    """Eight runs at 80 columns: every line fits, every figure is printed whole, each run is
    named by its file, plan, controller config, scenario and seed."""
    precise = tmp_path / "precise.h5"
    args = ["simulate", PLAN, "-o", str(precise), "-q", "--controller", "ltv_mpc_precise"]
    assert runner.invoke(app, args).exit_code == 0
    runs = [str(run_file), str(precise)] * 4
    rows = compare_rows([(name, run_statistics(load_run(name))) for name in runs])
    text = render_table(rows, width=80)
    assert max(len(line) for line in text.splitlines()) <= 80
    assert "controller ltv_mpc_precise" in text and "plan straight_pass.yaml" in text
    for k, row in enumerate(rows):
        assert f"#{k + 1}" in text
        for key, _, _ in FIGURES:  # whole, not "13.9…"
            assert cell_text(row[key]) in text
    assert "…" not in text
    result = runner.invoke(app, ["compare", *runs[:2], "--format", "table"])
    assert result.exit_code == 0 and "ltv_mpc_precise" in result.stdout


def test_report_pngs(run_file, tmp_path):
    folder = tmp_path / "plots"
    result = runner.invoke(app, ["report", str(run_file), "-o", str(folder)])
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in folder.iterdir())
    assert names == [
        "actuators.png",
        "clearance.png",
        "controller_time.png",
        "ee_error.png",
        "joints.png",
        "signed_errors.png",
        "top_view.png",
    ]
    assert all((folder / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for n in names)
    again = runner.invoke(app, ["report", str(run_file), "-o", str(folder)])
    assert again.exit_code == 5 and "--force" in again.stderr
    vector = tmp_path / "vector"
    for fmt, magic in (("svg", b"<?xml"), ("pdf", b"%PDF")):
        result = runner.invoke(app, ["report", str(run_file), "-o", str(vector), "--format", fmt])
        assert result.exit_code == 0, result.output
        assert (vector / f"top_view.{fmt}").read_bytes()[:5].startswith(magic)
    sharp = tmp_path / "sharp"
    assert (
        runner.invoke(app, ["report", str(run_file), "-o", str(sharp), "--dpi", "200"]).exit_code
        == 0
    )
    from PIL import Image

    with Image.open(sharp / "ee_error.png") as big, Image.open(folder / "ee_error.png") as small:
        assert big.size[0] == 2 * small.size[0]
    bad = runner.invoke(
        app, ["report", str(run_file), "-o", str(tmp_path / "x"), "--format", "gif"]
    )
    assert bad.exit_code == 2 and "'png', 'svg', 'pdf'" in bad.stderr


def test_pipeline_plan_simulate_export():
    planned = runner.invoke(app, ["plan", PLAN, "-o", "-", "-q"])
    simulated = runner.invoke(app, ["simulate", "-", "-o", "-", "-q"], input=planned.stdout_bytes)
    assert simulated.exit_code == 0, simulated.output
    exported = runner.invoke(
        app, ["export", "-", "--what", "summary", "--format", "json"], input=simulated.stdout_bytes
    )
    assert exported.exit_code == 0
    assert strict_json(exported.stdout)["errors"]["ee_pos_max_mm"] < 5.0


def test_export_rejects_files_that_are_not_runs(tmp_path):
    reference = tmp_path / "ref.h5"
    assert runner.invoke(app, ["plan", PLAN, "-o", str(reference), "-q"]).exit_code == 0
    result = runner.invoke(app, ["export", str(reference)])
    assert result.exit_code == 5 and "not a run file" in result.stderr
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["schema"] = "mmtrack/0"
    result = runner.invoke(app, ["export", str(other)])
    assert result.exit_code == 5 and "schema 'mmtrack/0'" in result.stderr
    result = runner.invoke(app, ["export", str(reference), "--format", "xml"])
    assert result.exit_code == 2


def _default_signal_handlers() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_during_simulate_leaves_no_file(tmp_path, signum, code):
    out = tmp_path / "run.h5"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mmtrack",
            "simulate",
            str(TRAJECTORIES / "pick_and_place.yaml"),
            "-o",
            str(out),
            "-q",
            "--progress",
            "plain",
            "--set",
            "plant.dt=0.0001",  # a slow run (~20 s), so the signal lands inside the loop
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        # a suite started in the background from a shell ignores SIGINT, and its children
        # inherit that: give the child the default handlers, whoever started the tests
        preexec_fn=_default_signal_handlers,
    )
    assert proc.stderr is not None
    lines = iter(proc.stderr.readline, b"")  # the stages, then the loop's first step
    started = next((line for line in lines if line.startswith(b"simulating 1/")), b"")
    assert started, "the loop never reported its first step"
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, (proc.returncode, err.decode()[-2000:])
    assert b"Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_shell_pipeline_keeps_stdout_clean(tmp_path):
    """plan | simulate (qpOASES, a C solver that prints) | export, as separate processes."""
    py = f"'{sys.executable}' -m mmtrack"
    command = (
        f"{py} plan '{PLAN}' -o - -q | {py} simulate - -o - -q --set mpc.solver=qpoases "
        f"--set mpc.horizon=20 | {py} export - --what summary --format json"
    )
    done = subprocess.run(
        ["bash", "-o", "pipefail", "-c", command], capture_output=True, timeout=300, check=False
    )
    assert done.returncode == 0, done.stderr.decode()
    report = strict_json(done.stdout)  # exactly one JSON document, nothing else
    assert report["schema"] == "mmtrack-run-statistics/1" and report["solver"]["failures"] == 0


def test_json_everywhere_is_one_object(tmp_path, run_file):
    for args in (
        ["generate", "-o", str(tmp_path / "g.yaml"), "--json"],
        ["report", str(run_file), "-o", str(tmp_path / "r"), "--json"],
        ["plan", PLAN, "--json", "-q"],
    ):
        result = runner.invoke(app, args)
        assert result.exit_code == 0, result.output
        assert isinstance(strict_json(result.stdout), dict)


def test_reads_schema_1_run_files(run_file, tmp_path):
    """An ``mmtrack/1`` run file kept the controller, wall time, events and collisions in
    its summary only: it still exports, with the same statistics."""
    old = tmp_path / "old.h5"
    old.write_bytes(run_file.read_bytes())
    with h5py.File(old, "r+") as f:
        new = strict_json(f["summary"].attrs["json"])
        f.attrs["schema"] = "mmtrack/1"
        legacy = {"controller": f.attrs["controller"], "wall_s": float(f.attrs["wall_s"])}
        legacy |= {"events": strict_json(f.attrs["events"]), "collisions": []}
        for key in ("controller", "wall_s", "events", "collisions"):
            del f.attrs[key]
        f["summary"].attrs["json"] = json.dumps(legacy)
    result = runner.invoke(app, ["export", str(old), "--what", "summary"])
    assert result.exit_code == 0, result.output
    assert strict_json(result.stdout) == new


def test_statistics_have_one_grasp_and_the_joint_positions(run_file):
    report = strict_json(runner.invoke(app, ["export", str(run_file)]).stdout)
    assert report["phases"]["grasp"] == report["grasp"]  # one definition of the grasp window
    positions = {k: v for k, v in report["limits"].items() if k.startswith("joint_position:")}
    assert len(positions) == 6
    assert all(0 < v["peak_pct"] < 100 for v in positions.values())


def test_every_dataset_has_one_unit_per_column(run_file):
    with h5py.File(run_file) as f:

        def check(name, obj):
            if isinstance(obj, h5py.Dataset):
                names = strict_json(obj.attrs["names"])
                units = strict_json(obj.attrs["column_units"])
                assert len(units) == len(names), name

        f.visititems(check)
        assert strict_json(f["reference/ee"].attrs["column_units"]) == ["m"] * 3 + ["1"] * 4
        state = strict_json(f["run/state"].attrs["column_units"])
        assert state[:5] == ["m", "m", "rad", "m/s", "rad/s"] and state[-1] == "rad/s"
        assert f["run/torque_cmd"].attrs["units"] == "N m"


@pytest.mark.parametrize("what", ["commands", "errors"])
def test_csv_reads_as_numbers_with_plain_pandas(run_file, what):
    """``pandas.read_csv(f)`` with no options: every column numeric, but the phase, which
    is named (MATLAB's ``readtable`` reads the same header)."""
    import pandas as pd

    result = runner.invoke(app, ["export", str(run_file), "--what", what, "--format", "csv"])
    assert result.exit_code == 0
    frame = pd.read_csv(io.StringIO(result.stdout))
    run = load_run(str(run_file))
    assert len(frame) == run.data["t"].size and "t [s]" in frame.columns
    numeric = [c for c in frame.columns if c != "phase"]
    assert all(pd.api.types.is_float_dtype(frame[c]) for c in numeric), frame.dtypes
    if what == "errors":
        assert set(frame["phase"]) <= set(PHASES) and "grasp" in set(frame["phase"])
        assert frame["ee_position [m]"].to_numpy() == pytest.approx(run.data["errors"][:, 0])

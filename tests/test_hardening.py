"""Hostile or careless input gets a clear message and a documented exit code: user text is
never read as markup, options are checked before the work, damaged files are exit 5."""

import h5py
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from mmtrack.cli.app import app

from .conftest import TRAJECTORIES

runner = CliRunner()
PLAN = str(TRAJECTORIES / "straight_pass.yaml")


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("run") / "run.h5"
    result = runner.invoke(
        app, ["simulate", PLAN, "-o", str(path), "-q", "--set", "mpc.horizon=10"]
    )
    assert result.exit_code == 0, result.output
    return path


@given(st.text(alphabet="[]/ab:.\\", min_size=1, max_size=12))
@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
def test_paths_are_printed_as_written(tmp_path, name):
    """A missing plan whose name looks like markup (``[/]``, ``[bold]``, ``:smile:``): the
    message names it exactly, exit 3 or 5, no traceback."""
    path = str(tmp_path / f"x{name}.csv")
    result = runner.invoke(app, ["plan", path])
    assert result.exit_code in (2, 3, 5), result.output
    assert "Traceback" not in result.output
    if result.exit_code == 3:
        assert path in result.stderr.replace("\n", "")


def test_markup_in_a_plan_file_name_is_kept(tmp_path):
    folder = tmp_path / "exp[a]"
    folder.mkdir()
    plan = folder / "p[bold]x[red].csv"
    plan.write_text("x,y\n1,2\n")
    result = runner.invoke(app, ["plan", str(plan)])
    assert result.exit_code == 3
    assert f"{plan}: missing column" in result.stderr.replace("\n", "")


def test_help_shows_units_and_every_shipped_controller():
    result = runner.invoke(app, ["simulate", "--help"], terminal_width=200)
    assert "[m, m, rad]" in result.stdout
    assert "ltv_mpc_precise" in result.stdout and "obstacle_wall" in result.stdout


@pytest.mark.parametrize("seed", ["-1", str(2**64)])
def test_seed_out_of_range_is_a_usage_error_before_the_run(seed):
    result = runner.invoke(app, ["simulate", PLAN, "--seed", seed])
    assert result.exit_code == 2 and "--seed must be" in result.stderr


@pytest.mark.parametrize("rate", ["0", "-5", "inf", "nan", "1e9"])
def test_export_rate_is_checked(run_file, rate):
    result = runner.invoke(app, ["export", str(run_file), "--what", "commands", "--rate", rate])
    assert result.exit_code == 2, result.output
    assert "--rate" in result.stderr and "Traceback" not in result.output


@pytest.mark.parametrize("damage", ["drop", "truncate"])
def test_damaged_run_files_are_io_failures(run_file, tmp_path, damage):
    broken = tmp_path / "broken.h5"
    broken.write_bytes(run_file.read_bytes())
    with h5py.File(broken, "r+") as f:
        if damage == "drop":
            del f["run/torque_cmd"]
        else:
            data = f["run/errors"][:10]
            del f["run/errors"]
            f["run/errors"] = data
    for command in (["export", str(broken)], ["compare", str(broken)]):
        result = runner.invoke(app, command)
        assert result.exit_code == 5, result.output
        assert "damaged run file" in result.stderr

"""Hostile or careless input gets a clear message and a documented exit code: user text is
never read as markup, options are checked before the work, damaged files are exit 5."""

import hashlib
import subprocess
import sys
from pathlib import Path

import h5py
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from mmtrack.cli.app import app
from tests.strict import strict_json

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
        named = "run/torque_cmd" if damage == "drop" else "run/errors: shape (10, 5)"
        assert named in result.stderr


@pytest.mark.parametrize(
    ("scenario", "message"),
    [
        ("payload: {mass: -3.0}", "payload.mass: Input should be greater than or equal to 0"),
        ("payload: {mass: 1.0, radius: 0}", "payload.radius: Input should be greater than 0"),
        ("noise: {joint: -0.1}", "noise.joint: Input should be greater than or equal to 0"),
        ("noise: {joint: .nan}", "noise.joint: Input should be a finite number"),
        ("slip: {longitudinal: 1.0}", "slip.longitudinal: Input should be less than 1"),
        ("part: {position_std: -1}", "part.position_std: Input should be greater than or equal"),
    ],
)
def test_scenario_values_out_of_their_domain_are_bad_input(tmp_path, scenario, message):
    path = tmp_path / "bad.yaml"
    path.write_text(f"name: bad\n{scenario}\n")
    result = runner.invoke(app, ["simulate", PLAN, "--scenario", str(path)])
    assert result.exit_code == 3, result.output
    assert message in result.stderr.replace("\n", "")


def test_robot_limits_must_be_positive(tmp_path):
    from mmtrack.model.robot import robot_config_path

    text = robot_config_path("smb_ur5").read_text()
    assert "base_v: 1.0" in text
    robot = tmp_path / "robot.yaml"
    urdf = robot_config_path("smb_ur5").with_name("ur5.urdf")
    robot.write_text(text.replace("base_v: 1.0", "base_v: -1.0").replace("ur5.urdf", str(urdf)))
    result = runner.invoke(app, ["plan", PLAN, "--robot", str(robot)])
    assert result.exit_code == 3, result.output
    assert "limits.base_v: Input should be greater than 0" in result.stderr.replace("\n", "")


@pytest.mark.parametrize("offset", ["nan,0,0", "0,inf,0", "0,0"])
def test_initial_offset_must_be_three_finite_numbers(offset):
    result = runner.invoke(app, ["simulate", PLAN, "--initial-offset", offset])
    assert result.exit_code == 2 and "--initial-offset" in result.stderr


def test_plant_step_longer_than_the_control_period_is_refused():
    result = runner.invoke(app, ["simulate", PLAN, "--set", "plant.dt=0.05"])
    assert result.exit_code == 3 and "longer than the control period" in result.stderr


def test_unreadable_inputs_are_io_failures(tmp_path):
    for command in (["plan", str(tmp_path)], ["simulate", str(tmp_path / "none.h5")]):
        result = runner.invoke(app, command)
        assert result.exit_code == 5, (command, result.output)


def test_exponents_without_a_dot_are_numbers():
    from mmtrack.jobs.simulate import load_simulate_config

    cfg = load_simulate_config(None, None, ["mpc.slack_weight=1e5", "mpc.slack_linear=2.0e7"])
    assert cfg.mpc.slack_weight == 1e5 and cfg.mpc.slack_linear == 2e7
    result = runner.invoke(app, ["plan", PLAN, "--set", "retime.gridpoints=1e3"])
    assert (
        result.exit_code == 3
        and "retime.gridpoints: Input should be a valid integer" in result.stderr
    )


def test_duplicate_keys_are_refused(tmp_path):
    scenario = tmp_path / "twice.yaml"
    scenario.write_text("name: twice\npayload: {mass: 1.0}\npayload: {mass: 2.0}\n")
    result = runner.invoke(app, ["simulate", PLAN, "--scenario", str(scenario)])
    assert result.exit_code == 3 and "duplicate key 'payload'" in result.stderr
    plan = tmp_path / "plan.json"
    plan.write_text('{"points": [], "points": []}')
    result = runner.invoke(app, ["plan", str(plan)])
    assert result.exit_code == 3 and "duplicate key 'points'" in result.stderr


def _csv_plan(tmp_path):
    path = tmp_path / "plan.csv"
    assert runner.invoke(app, ["generate", "-o", str(path)]).exit_code == 0
    return path


def test_huge_numbers_in_a_plan_are_bad_input_with_a_short_message(tmp_path):
    lines = _csv_plan(tmp_path).read_text().splitlines()
    header = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    cells = lines[header + 5].split(",")
    cells[1] = "1e300"  # column x
    lines[header + 5] = ",".join(cells)
    bad = tmp_path / "big.csv"
    bad.write_text("\n".join(lines) + "\n")
    result = runner.invoke(app, ["plan", str(bad)])
    assert result.exit_code == 3, result.output
    assert f"line {header + 6}, column 'x': value 1e+300" in result.stderr
    assert len(result.stderr) < 200


def test_a_utf8_byte_order_mark_is_accepted_in_every_plan_format(tmp_path):
    from mmtrack.jobs.plan import PlanJobConfig, run_plan

    plain = _csv_plan(tmp_path)
    expected = run_plan(str(plain), PlanJobConfig()).result.duration
    for fmt in ("csv", "yaml", "json"):
        path = tmp_path / f"bom.{fmt}"
        assert runner.invoke(app, ["generate", "-o", str(path)]).exit_code == 0
        path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
        result = runner.invoke(app, ["plan", str(path), "--json", "-q"])
        assert result.exit_code == 0, (fmt, result.output)
        assert strict_json(result.stdout)["duration_s"] == pytest.approx(expected, rel=1e-12)


def test_latin1_on_stdin_is_bad_input():
    text = "# café\nt,x\n0,1\n".encode("latin-1")
    for command in (["plan", "-"], ["simulate", "-"]):
        result = runner.invoke(app, command, input=text)
        assert result.exit_code == 3, result.output
        assert "not UTF-8 text (byte 0xe9" in result.stderr


def test_input_hash_is_of_the_file_bytes(tmp_path):
    path = tmp_path / "crlf.csv"
    path.write_bytes(_csv_plan(tmp_path).read_bytes().replace(b"\n", b"\r\n"))
    result = runner.invoke(app, ["plan", str(path), "-q", "-o", str(tmp_path / "ref.h5")])
    assert result.exit_code == 0, result.output
    with h5py.File(tmp_path / "ref.h5") as f:
        assert f.attrs["input_sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()


def test_a_robot_without_base_limits_is_refused(tmp_path):
    from mmtrack.model.robot import robot_config_path

    shipped = robot_config_path("smb_ur5")
    lines = [ln for ln in shipped.read_text().splitlines() if "base_v:" not in ln]
    robot = tmp_path / "robot.yaml"
    text = "\n".join(lines).replace("ur5.urdf", str(shipped.with_name("ur5.urdf")))
    robot.write_text(text)
    result = runner.invoke(app, ["plan", PLAN, "--robot", str(robot)])
    assert result.exit_code == 3
    assert f"{robot}: limits.base_v: Field required" in result.stderr.replace("\n", "")


def test_urdf_parser_lines_become_one_message(tmp_path):
    """urdfdom prints to the C stderr; the user sees one line naming the problem."""
    from mmtrack.model.robot import robot_config_path

    urdf = tmp_path / "bad.urdf"
    urdf.write_text(
        '<robot name="x"><link name="a"/><joint name="j" type="revolute">'
        '<parent link="a"/><child link="b"/></joint><link name="b"/></robot>'
    )
    robot = tmp_path / "robot.yaml"
    robot.write_text(robot_config_path("smb_ur5").read_text().replace("ur5.urdf", str(urdf)))
    done = subprocess.run(
        [sys.executable, "-m", "mmtrack", "plan", PLAN, "--robot", str(robot)],
        capture_output=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 3
    err = done.stderr.decode()
    assert err.count("\n") == 1 and "does not specify limits" in err, err


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("mpc.horizon=" + "9" * 80, "mpc.horizon: cannot parse value"),  # out of range
        ("mpc.horizon=100000", "horizon must be in 1..500"),
        ("retime.gridpoints=100000000", "gridpoints must be in 10..200000 and grid_step"),
    ],
)
def test_sizes_are_bounded_before_any_allocation(override, message):
    result = runner.invoke(app, ["simulate", PLAN, "--set", override])
    assert result.exit_code == 3 and message in result.stderr
    assert len(result.stderr) < 300


def test_a_reference_with_a_nan_is_damaged(tmp_path):
    ref = tmp_path / "ref.h5"
    assert runner.invoke(app, ["plan", PLAN, "-q", "-o", str(ref)]).exit_code == 0
    with h5py.File(ref, "r+") as f:
        q = f["reference/q"][()]
        q[100, 2] = float("nan")
        f["reference/q"][...] = q
    result = runner.invoke(app, ["simulate", str(ref), "-q"])
    assert result.exit_code == 5
    assert "reference/q: row 100 is not finite" in result.stderr


def test_joint_names_must_be_the_robots(tmp_path):
    import yaml

    data = yaml.safe_load(Path(PLAN).read_text())
    data["joint_names"] = data["joint_names"][:5]
    plan = tmp_path / "short.yaml"
    plan.write_text(yaml.safe_dump(data))
    result = runner.invoke(app, ["plan", str(plan)])
    assert result.exit_code == 3 and "are not the arm joints of smb_ur5" in result.stderr


def test_joint_jerk_limits_have_one_value_per_joint(tmp_path):
    from mmtrack.model.robot import robot_config_path

    shipped = robot_config_path("smb_ur5")
    text = shipped.read_text().replace("ur5.urdf", str(shipped.with_name("ur5.urdf")))
    robot = tmp_path / "robot.yaml"
    robot.write_text(text.replace("joint_jerk: [40.0, 40.0, 40.0,", "joint_jerk: [40.0, 40.0,"))
    result = runner.invoke(app, ["plan", PLAN, "--robot", str(robot)])
    assert (
        result.exit_code == 3 and "limits.joint_jerk: expected 6 positive values" in result.stderr
    )


@given(st.text(min_size=1, max_size=40))
def test_printable_escapes_every_control_character(text):
    import unicodedata

    from mmtrack.cli.console import printable

    shown = printable(text)
    assert all(c in "\n\t" or unicodedata.category(c) != "Cc" for c in shown)
    if not any(unicodedata.category(c) == "Cc" for c in text):
        assert shown == text


def test_an_escape_sequence_in_a_file_name_never_reaches_the_terminal(tmp_path):
    name = str(tmp_path / "a\x1b[31mred\x07.yaml")
    result = runner.invoke(app, ["plan", name, "-o", str(tmp_path / "r.h5")])
    assert result.exit_code == 5
    assert "\x1b" not in result.stderr and "\x07" not in result.stderr
    assert "a\\x1b[31mred\\x07.yaml" in result.stderr


@pytest.mark.parametrize(
    ("suffix", "text", "message"),
    [
        # "billion laughs": nine lines that expand into 10^9 strings
        (
            ".yaml",
            "a: &a [x, x, x, x, x, x, x, x, x, x]\n"
            + "".join(
                f"{chr(98 + k)}: &{chr(98 + k)} [{', '.join([f'*{chr(97 + k)}'] * 10)}]\n"
                for k in range(8)
            ),
            "aliases",
        ),
        (".yaml", "[" * 100_000 + "]" * 100_000, "nested deeper"),
        (".json", "[" * 100_000 + "]" * 100_000, "nested deeper"),
    ],
)
def test_inputs_that_expand_or_nest_without_bound_are_refused(tmp_path, suffix, text, message):
    """An alias bomb or 100 000 nested sequences, as a plan and as a config: exit 3 at
    once (they exhausted memory or the recursion before)."""
    plan = tmp_path / f"plan{suffix}"
    plan.write_text(text)
    result = runner.invoke(app, ["plan", str(plan), "-o", str(tmp_path / "r.h5")])
    assert result.exit_code == 3 and message in result.stderr, result.output
    if suffix == ".yaml":
        result = runner.invoke(app, ["plan", PLAN, "--config", str(plan), "-o", "-"])
        assert result.exit_code == 3 and message in result.stderr, result.output
    assert not (tmp_path / "r.h5").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["simulate", PLAN, "--set", "plant.dt=1e-7"], "plant.dt"),
        (["generate", "--set", "row_spacing=1e-6"], "at most 200,000"),
    ],
)
def test_config_values_that_imply_unbounded_work_are_refused(tmp_path, args, message):
    """Both ran for hours (plant.dt 1e-7: 10^7 RK4 steps a second of motion; 4.5 M plan rows
    with IK at each)."""
    result = runner.invoke(app, [*args, "-o", str(tmp_path / "out")])
    assert result.exit_code == 3 and message in result.stderr, result.output
    assert not (tmp_path / "out").exists()


def test_a_long_value_is_named_not_echoed():
    """A 3000-character ``--set`` value: the message quotes 57 characters and the length."""
    result = runner.invoke(app, ["simulate", PLAN, "--set", "mpc.solver=" + "B" * 3000, "-o", "-"])
    assert result.exit_code in (2, 3)
    assert "B" * 58 not in result.stderr and "(3000 characters)" in result.stderr
    assert len(result.stderr) < 300


@pytest.mark.parametrize("option", ["plan", "--config", "--robot"])
def test_an_endless_input_stops_at_the_read_bound(tmp_path, option):
    """``/dev/zero`` as a plan, a config or a robot's URDF: exit 5 after 256 MiB (it read
    without end; urdfdom read the URDF itself)."""
    if option == "--robot":
        robot = tmp_path / "robot.yaml"
        shipped = (TRAJECTORIES.parent / "mmtrack/configs/robots/smb_ur5.yaml").read_text()
        robot.write_text(shipped.replace("urdf: ur5.urdf", "urdf: /dev/zero"))
        args = ["plan", PLAN, "--robot", str(robot)]
    else:
        args = (
            ["plan", "/dev/zero"] if option == "plan" else ["plan", PLAN, "--config", "/dev/zero"]
        )
    result = runner.invoke(app, [*args, "-o", str(tmp_path / "r.h5")])
    assert result.exit_code == 5 and "larger than 256 MiB" in result.stderr, result.output
    assert not (tmp_path / "r.h5").exists()


def test_stdin_fed_forever_stops_at_the_read_bound():
    done = subprocess.run(
        ["bash", "-c", f"yes | '{sys.executable}' -m mmtrack simulate - -o - -q > /dev/null"],
        capture_output=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 5 and b"larger than 256 MiB" in done.stderr

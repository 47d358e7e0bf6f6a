"""CLI through typer's runner: outputs, JSON, exit codes, no tracebacks, no clobbering."""

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.io.hdf5 import read_reference
from tests.strict import strict_json

from .conftest import TRAJECTORIES

runner = CliRunner()
PLAN = str(TRAJECTORIES / "straight_pass.yaml")


def run(*args, input=None):
    return runner.invoke(app, list(args), input=input)


def test_plan_writes_reference_and_json(tmp_path):
    out = tmp_path / "ref.h5"
    result = run("plan", PLAN, "-o", str(out), "--json", "-q")
    assert result.exit_code == 0, result.output
    summary = strict_json(result.stdout)
    assert summary["output"] == str(out)
    assert max(summary["peak_usage_check_pct"].values()) <= 100.0 + 1e-6
    assert summary["margin_overhead_pct"] <= 15.0  # dense check, feedback margin, jerk
    assert 0.1 < summary["jerk_window_s"] < 0.5
    ref, meta = read_reference(out)
    assert meta["schema"] == "mmtrack/2" and meta["kind"] == "reference"
    assert ref.duration == pytest.approx(summary["duration_s"] + summary["settle_s"], abs=ref.dt)
    with h5py.File(out) as f:
        for name, ds in f["reference"].items():
            assert "units" in ds.attrs and "names" in ds.attrs, name
            assert ds.compression == "gzip"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp left behind


def test_plan_from_stdin_csv():
    text = (TRAJECTORIES / "straight_pass.csv").read_text()
    result = run("plan", "-", "--json", "-q", input=text)
    assert result.exit_code == 0, result.output
    assert strict_json(result.stdout)["rows"] > 100


def test_set_override_and_unknown_key():
    result = run("plan", PLAN, "--json", "-q", "--set", "retime.dt=0.01")
    assert result.exit_code == 0 and strict_json(result.stdout)["dt_s"] == 0.01
    result = run("plan", PLAN, "--set", "retime.gridpts=10")
    assert result.exit_code == 3
    assert "unknown config key 'retime.gridpts'" in result.stderr
    assert "Traceback" not in result.output


def test_refuses_to_overwrite(tmp_path):
    out = tmp_path / "ref.h5"
    out.write_bytes(b"precious")
    result = run("plan", PLAN, "-o", str(out), "-q")
    assert result.exit_code == 5 and "--force" in result.stderr
    assert out.read_bytes() == b"precious"
    assert run("plan", PLAN, "-o", str(out), "-q", "--force").exit_code == 0
    assert h5py.is_hdf5(out)


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["plan", "no/such/plan.csv"], 5, "cannot read plan"),
        (["plan", PLAN, "--robot", "nobot"], 2, "neither a shipped robot (smb_ur5)"),
        (["simulate", PLAN, "--controller", "lqr"], 2, "neither a shipped controller"),
        (["simulate", PLAN, "--scenario", "rain"], 2, "neither a shipped scenario"),
        (["export", "run.h5", "--what", "everything"], 2, "'commands', 'errors'"),
        (["export", "run.h5", "--format", "xlsx"], 2, "'hdf5', 'csv'"),
        (["report", "run.h5", "--format", "gif"], 2, "'png', 'svg', 'pdf'"),
        (["simulate", PLAN, "--progress", "fancy"], 2, "'auto', 'plain', 'off'"),
        (["plan", PLAN, "-o", "/no/such/dir/x.h5"], 5, "no such folder"),
        (["plan", PLAN, "-o", "-", "--json"], 2, "choose one"),
        (["plan", PLAN, "--set", "retime.window.base_speed=-1"], 3, "base_speed"),
        (["plan", PLAN, "--set", "robot=smb_ur5", "--set", "retime.dt=abc"], 3, "retime.dt"),
        (["generate", "--shape", "zigzag"], 2, "'straight', 'curved', 'pick_place'"),
    ],
)
def test_errors_have_codes_and_no_traceback(args, code, message):
    result = run(*args)
    assert result.exit_code == code, result.output
    assert message in result.stderr
    assert "Traceback" not in result.output


def test_bad_plan_file_message(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text(
        "x,y,theta,q1,q2,q3,q4,q5,q6,gripper\n0,0,0,0,-2,1.9,-1.47,-1.57,0,0\n0.1,0,0,0,-2,1.9,-1.47,-1.57,0,3\n"
    )
    result = run("plan", str(bad))
    assert result.exit_code == 3
    assert "bad.csv: line 3, column 'gripper': '3' is not 0 or 1" in result.stderr


def test_infeasible_exit_code(tmp_path):
    robot_dir = TRAJECTORIES.parent / "configs" / "robots"
    text = (
        (robot_dir / "smb_ur5.yaml")
        .read_text()
        .replace("joint_torque: [150.0, 150.0, 150.0", "joint_torque: [150.0, 5.0, 150.0")
    )
    (tmp_path / "weak.yaml").write_text(text)
    (tmp_path / "ur5.urdf").write_text((robot_dir / "ur5.urdf").read_text())
    result = run("plan", PLAN, "--robot", str(tmp_path / "weak.yaml"))
    assert result.exit_code == 4
    assert "joint_torque:shoulder_lift_joint" in result.stderr


def test_generate_to_file_round_trips(tmp_path):
    out = tmp_path / "p.json"
    assert (
        run("generate", "--shape", "curved", "-o", str(out), "--set", "base_speed=0.5").exit_code
        == 0
    )
    data = strict_json(out.read_text())
    assert "columns" in data and data["part"]["mass"] == 0.5
    result = run("plan", str(out), "--json", "-q")
    assert result.exit_code == 0
    assert strict_json(result.stdout)["grasp_window_s"] is not None


def test_generate_refuses_unreachable_part():
    result = run("generate", "--set", "part_offset=1.5")
    assert result.exit_code == 3 and "not reachable" in result.stderr


def test_version():
    result = run("--version")
    assert result.exit_code == 0 and result.stdout.startswith("mmtrack ")


def test_reference_hdf5_not_ours(tmp_path):
    from mmtrack.errors import IOFailure

    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(IOFailure, match="not an mmtrack file"):
        read_reference(foreign)
    truncated = tmp_path / "trunc.h5"
    truncated.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 10)
    with pytest.raises(IOFailure, match="not an HDF5 file or truncated"):
        read_reference(truncated)


def test_reference_to_stdout_is_hdf5():
    result = runner.invoke(app, ["plan", PLAN, "-o", "-", "-q"])
    assert result.exit_code == 0
    assert result.stdout_bytes.startswith(b"\x89HDF\r\n\x1a\n")


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    import mmtrack.io.hdf5 as hdf5

    def explode(path, *args):
        with h5py.File(path, "w") as f:
            f["partial"] = np.arange(10)
        raise KeyboardInterrupt  # as if Ctrl-C arrived in the middle of the write

    monkeypatch.setattr(hdf5, "write_reference", explode)
    out = tmp_path / "ref.h5"
    result = run("plan", PLAN, "-o", str(out), "-q")
    assert result.exit_code == 130
    assert list(tmp_path.iterdir()) == []


def test_plain_progress_says_how_long_is_left(capsys, monkeypatch):
    """A line at the first step and every tenth, with the time left at the rate so far."""
    from mmtrack.cli import progress

    clock = iter([100.0, *[100.0 + 2.0 * k for k in range(1, 11)]])
    monkeypatch.setattr(progress.time, "monotonic", lambda: next(clock))
    with progress.progress("plain") as update:
        for done in range(1, 11):
            update(done, 10)
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == "simulating 1/10"
    assert lines[4] == "simulating 5/10 (about 10 s left)"  # 10 s for 5, 5 to go
    assert lines[-1] == "simulating 10/10"


COMMANDS = ("plan", "simulate", "export", "compare", "report", "generate", "sweep", "sweep-report")


@pytest.mark.parametrize("command", COMMANDS)
def test_help_is_conventional_with_examples(command):
    """``-h`` works, no type tags (``<str>``, ``{plan_file}``), an example that parses, -q."""
    result = run(command, "-h")
    assert result.exit_code == 0
    text = result.stdout
    assert not re.search(r"<(str|int|float|bool|path|list)", text) and "{" not in text
    assert "-q, --quiet" in text
    examples = text.split("Examples:")[1].strip().splitlines()
    assert examples and all(line.strip().startswith("mmtrack ") for line in examples)
    first = shlex.split(examples[0].split("|")[0])[1:]
    assert first[0] == command
    parsed = app_command(command).make_context(command, first[1:], resilient_parsing=True)
    assert parsed.params  # the example's options exist and parse


def app_command(name):
    import typer.main

    return typer.main.get_command(app).commands[name]


def test_stages_are_labelled_and_verbose_times_them():
    """``--progress plain`` says which stage runs; ``-v`` adds the details, stamped."""
    result = run("simulate", PLAN, "--progress", "plain", "-q", "--set", "goal.max_tail=0")
    assert result.exit_code == 0
    result = run("simulate", PLAN, "--progress", "plain")
    lines = result.stderr.splitlines()
    for stage in ("retiming", "building the controller", "simulating"):
        assert any(line.endswith(stage) for line in lines), stage
    assert "simulating 1/" in result.stderr
    verbose = run("plan", PLAN, "-v")
    assert re.search(r"\[ *\d+\.\d\d s\] retimed \d+ plan rows into \d+ samples", verbose.stderr)
    assert "retiming" not in run("plan", PLAN, "-q").stderr


def test_shell_completion_offers_shipped_names():
    """Completion is on: ``--controller ltv`` completes to the shipped configs."""
    words = {"COMP_WORDS": "mmtrack simulate x --controller ltv", "COMP_CWORD": "4"}
    env = {**os.environ, "_MMTRACK_COMPLETE": "complete_bash", **words}
    script = Path(sys.executable).with_name("mmtrack")  # the console script pip installed
    done = subprocess.run([script], env=env, capture_output=True, text=True, timeout=60)
    assert set(done.stdout.split()) == {"ltv_mpc", "ltv_mpc_full", "ltv_mpc_precise"}
    assert "--install-completion" in run("-h").stdout


def test_tables_and_lines_off_a_terminal_are_written_at_full_width():
    import io

    from rich.table import Table

    from mmtrack.cli.console import plain_console

    out = io.StringIO()
    console = plain_console(file=out)  # a pipe or a log: not a terminal
    table = Table()
    for name in ("plan", "scenario", "controller", "setting", "n", "success", "95 % interval"):
        table.add_column(name)
    table.add_row("straight_pass.yaml", "nominal", "ltv_mpc", "–", "1000", "99.4 %", "98.9–99.7 %")
    console.print(table)
    line = "duration 15.00 s → 10.225 s + 1.00 s settling " * 4
    console.print(line)
    text = out.getvalue()
    assert "98.9–99.7 %" in text and "straight_pass.yaml" in text  # no cell cut
    assert line.strip() in text  # not wrapped inside a number (nor anywhere)


@given(
    words=st.lists(
        st.one_of(
            st.from_regex(r"[a-z]{1,9}[;:,]?", fullmatch=True),
            st.from_regex(r"[0-9]{1,4}\.[0-9]{1,3}", fullmatch=True),
            st.sampled_from(["s", "mm", "%", "m/s³", "→", "+"]),
        ),
        min_size=1,
        max_size=40,
    ),
    width=st.integers(20, 90),
)
def test_a_line_on_a_terminal_is_never_cut_inside_a_number_or_before_its_unit(words, width):
    """``PlainConsole.wrapped``'s breaks: only at spaces, none after a word ending in a
    digit, lines within the width where the words allow, nothing lost."""
    from mmtrack.cli.console import keep_numbers_whole

    text = " ".join(words)
    lines = keep_numbers_whole(text, width).split("\n")
    assert " ".join(ln.strip() for ln in lines) == text
    for line in lines[:-1]:
        assert not line[-1:].isdigit()
    for line in lines:
        if len(line) > width:  # one unbreakable group alone: each space after a digit
            body = line.strip()
            assert all(body[i - 1].isdigit() for i, c in enumerate(body) if c == " ")


@pytest.mark.parametrize("mode", ["auto", "plain", "off"])
def test_notices_and_warnings_reach_stderr_in_every_mode_unless_quiet(mode, capsys):
    import logging

    from mmtrack.choices import NOTICE
    from mmtrack.cli.progress import progress

    log = logging.getLogger("mmtrack.test")
    with progress(mode):
        log.log(NOTICE, "compiling the dynamics library for this machine")
        log.warning("3 MoveIt messages in the stream")
        log.info("retiming")  # a stage: a bar label or a plain line, never a notice
    err = capsys.readouterr().err
    assert "compiling the dynamics library for this machine" in err
    assert "warning: 3 MoveIt messages in the stream" in err
    assert ("retiming" in err) == (mode == "plain")
    with progress(mode, quiet=True):
        log.log(NOTICE, "compiling")
        log.warning("careful")
    assert capsys.readouterr().err == ""

"""Untrusted files, by class (issue: bounded work, schema-checked HDF5, nothing from outside).

Each class is generated, not only its named examples: damaged or hostile mmtrack files
(every dataset and attribute of the schema, every kind of damage), the standard streams
closed or full, an output that is the input, and inputs that imply unbounded work, run in a
child process under an address-space limit and a timeout.
"""

import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.io import file_schema
from mmtrack.sim.metrics import SIGNED_ERRORS
from tests.strict import strict_json

from .conftest import TRAJECTORIES

runner = CliRunner()
PLAN = str(TRAJECTORIES / "straight_pass.yaml")
MMTRACK = Path(sys.executable).with_name("mmtrack")
ADDRESS_SPACE = 3 << 30  # the child's limit [bytes]: the numerical stack maps ~1.5 GiB
PEAK_RSS = 1 << 30  # what a refused input may use at most [bytes]
ANSWER_S = 10.0  # how fast a refused input must be answered [s] (the start-up is ~2 s)


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("untrusted") / "run.h5"
    args = ["simulate", PLAN, "-o", str(path), "-q", "--set", "mpc.horizon=20"]
    assert runner.invoke(app, args).exit_code == 0
    return path


def test_the_schema_covers_what_runs_write():
    assert set(SIGNED_ERRORS) <= set(file_schema.RUN_OPTIONAL)


DATASETS = [f"reference/{n}" for n in file_schema.REFERENCE] + [
    f"run/{n}" for n in (*file_schema.RUN, *file_schema.RUN_OPTIONAL)
]
DAMAGE = ("drop", "truncate", "transpose", "text", "complex", "nan", "extra_column")


def _damage(f: h5py.File, path: str, kind: str, row: int) -> bool:
    """Damage dataset ``path`` of ``f`` (False when ``kind`` does not apply to it)."""
    values = f[path][()]
    attrs = dict(f[path].attrs)
    if kind == "transpose" and (values.ndim != 2 or values.shape[0] == values.shape[1]):
        return False
    if kind == "nan" and values.dtype.kind != "f":
        return False
    if kind in ("text", "complex") and values.dtype.kind in "OSU":
        return False  # text stays text: not damage
    if kind == "extra_column" and values.ndim != 2:
        return False
    del f[path]
    if kind == "drop":
        return True
    new = {
        "truncate": lambda v: v[: row % len(v)],
        "transpose": lambda v: v.T,
        "text": lambda v: np.array([b"1.0"] * len(v)),
        "complex": lambda v: v.astype(np.complex128),
        "nan": lambda v: _with_nan(v, row),
        "extra_column": lambda v: np.column_stack((v, v[:, :1])),
    }[kind](values)
    f.create_dataset(path, data=new)
    f[path].attrs.update(attrs)
    return True


def _with_nan(values: np.ndarray, row: int) -> np.ndarray:
    out = values.copy()
    out[row % len(out)] = np.nan
    return out


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(path=st.sampled_from(DATASETS), kind=st.sampled_from(DAMAGE), row=st.integers(0, 10_000))
def test_damaged_datasets_are_refused_naming_them(run_file, path, kind, row):
    """Any dataset of the schema, damaged any way: exit 5 naming it, no traceback, no output."""
    with tempfile.TemporaryDirectory() as tmp:
        broken = Path(tmp) / "broken.h5"
        shutil.copy(run_file, broken)
        with h5py.File(broken, "r+") as f:
            optional = path.removeprefix("run/") in file_schema.RUN_OPTIONAL
            if path not in f or (kind == "drop" and optional) or not _damage(f, path, kind, row):
                return  # a file without an optional dataset is an older file, not a damaged one
        out = Path(tmp) / "out.json"
        result = runner.invoke(app, ["export", str(broken), "-o", str(out)])
        assert result.exit_code == 5, (path, kind, result.output)
        assert path in result.stderr
        assert "Traceback" not in result.output and not out.exists()


ATTRIBUTES = {
    ("reference", "dt"): [0.0, -0.02, float("nan"), np.array([0.02, 0.02]), "0.02", 0.021],
    ("reference", "grasp_window"): [np.array([1.0, 2.0, 3.0]), np.array([3.0, 1.0]), "x"],
    ("reference/q", "names"): ["[1, 2]", "not json", json.dumps(["a"] * 6), "[]"],
    ("", "limits"): ["zero", "negative", "short", "[]"],
    ("", "events"): [json.dumps([{"event": "x"}]), json.dumps({"t": 1}), json.dumps([1])],
}


def _limits(f: h5py.File, how: str) -> str:
    limits = strict_json(f.attrs["limits"])
    if how == "zero":
        limits["base_v"] = 0.0
    elif how == "negative":
        limits["joint_torque"] = [-1.0] * len(limits["joint_torque"])
    elif how == "short":
        limits["joint_velocity"] = limits["joint_velocity"][:5]
    else:
        return how
    return json.dumps(limits)


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_damaged_attributes_are_refused(run_file, data):
    (group, name), values = data.draw(st.sampled_from(sorted(ATTRIBUTES.items(), key=str)))
    value = data.draw(st.sampled_from(values))
    with tempfile.TemporaryDirectory() as tmp:
        broken = Path(tmp) / "broken.h5"
        shutil.copy(run_file, broken)
        with h5py.File(broken, "r+") as f:
            target = f[group] if group else f
            target.attrs[name] = _limits(f, value) if name == "limits" else value
        result = runner.invoke(app, ["export", str(broken)])
        assert result.exit_code == 5, (group, name, value, result.output)
        assert name.split("_")[0] in result.stderr and "Traceback" not in result.output


def test_a_run_of_zero_steps_is_refused(run_file, tmp_path):
    broken = tmp_path / "empty.h5"
    shutil.copy(run_file, broken)
    with h5py.File(broken, "r+") as f:
        for group in ("reference", "run"):
            for name in list(f[group]):
                values, attrs = f[group][name][()], dict(f[group][name].attrs)
                del f[group][name]
                f[group].create_dataset(name, data=values[:0])
                f[group][name].attrs.update(attrs)
    result = runner.invoke(app, ["export", str(broken)])
    assert result.exit_code == 5 and "reference/t has 0 samples" in result.stderr


@pytest.mark.parametrize("command", ["plan", "simulate", "export"])
@pytest.mark.parametrize("alias", ["same", "hardlink", "symlink-dir"])
def test_an_output_that_is_the_input_is_refused(run_file, tmp_path, command, alias):
    """``-o`` naming the input (as written, a hard link, a path through a linked folder)
    is a usage error, with ``--force`` too, and the input stays as it was."""
    source = tmp_path / ("input.h5" if command == "export" else "input.yaml")
    shutil.copy(run_file if command == "export" else PLAN, source)
    before = source.read_bytes()
    if alias == "same":
        output = source
    elif alias == "hardlink":
        output = tmp_path / "linked"
        os.link(source, output)
    else:
        (tmp_path / "via").symlink_to(tmp_path)
        output = tmp_path / "via" / source.name
    args = [command, str(source), "-o", str(output), "--force", "-q"]
    if command == "export":
        args += ["--format", "json"]
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    assert "is the input" in result.stderr and source.read_bytes() == before


def _child(args: list[str], **streams) -> tuple[subprocess.CompletedProcess, float, int]:
    """``mmtrack ARGS`` in a child under :data:`ADDRESS_SPACE`: the result, the wall time
    and the child's peak RSS [bytes] (the child runs alone in a fresh grandchild process)."""

    def limits() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))

    probe = [sys.executable, "-c", _PROBE, str(MMTRACK), *args]
    start = time.monotonic()
    done = subprocess.run(probe, preexec_fn=limits, capture_output=True, timeout=60, **streams)
    peak = int(done.stderr.rsplit(b"peak_rss=", 1)[-1]) if b"peak_rss=" in done.stderr else 0
    return done, time.monotonic() - start, peak


_PROBE = """
import resource, subprocess, sys
code = subprocess.call(sys.argv[1:], stdin=sys.stdin, stdout=sys.stdout)
sys.stderr.write(f"peak_rss={resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024}")
sys.exit(code)
"""


@pytest.mark.parametrize(
    ("fault", "args"),
    [
        ("stdout closed", ["export", "RUN"]),
        ("stdout full", ["export", "RUN"]),
        ("stdout closed", ["plan", PLAN, "--json", "-q"]),
        ("stdout full", ["plan", PLAN, "-o", "-", "-q"]),
        ("stdin closed", ["plan", "-", "-q"]),
        ("stdin closed", ["export", "-"]),
    ],
)
def test_closed_or_full_streams_are_io_failures(run_file, fault, args):
    """A shell's ``>&-``, ``>/dev/full`` or ``<&-``: exit 5 with a message, no traceback."""
    args = [str(run_file) if a == "RUN" else a for a in args]
    fd = {"stdout closed": 1, "stdin closed": 0}.get(fault)

    def close() -> None:
        if fd is not None:
            os.close(fd)

    with open("/dev/full", "wb") as full:
        stdout = full if fault == "stdout full" else None
        done = subprocess.run(
            [MMTRACK, *args], stdout=stdout, stderr=subprocess.PIPE, preexec_fn=close, timeout=60
        )
    message = done.stderr.decode()
    assert done.returncode == 5, message
    assert "Traceback" not in message and "error:" in message


HOSTILE_SETTINGS = [
    "retime.dt=1e-7",
    "retime.gridpoints=100000000",
    "retime.check_rate=1e9",
    "mpc.horizon=100000",
    "plant.dt=1e-7",
    "goal.max_tail=1e9",
    "retime.grid_step=1e-9",
]


def _alias_bomb(depth: int, width: int) -> str:
    lines = [f"a0: &a0 [{', '.join(['x'] * width)}]"]
    for k in range(1, depth):
        lines.append(f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


hostile = st.one_of(
    st.sampled_from(HOSTILE_SETTINGS).map(lambda s: ("set", s)),
    st.tuples(st.integers(4, 9), st.integers(6, 12)).map(lambda dw: ("bomb", _alias_bomb(*dw))),
    st.integers(2_000, 200_000).map(lambda n: ("nested", "[" * n + "]" * n)),
    st.sampled_from(["/dev/zero", "/dev/urandom"]).map(lambda p: ("device", p)),
    st.sampled_from(["plan", "simulate", "export"]).map(lambda c: ("stdin forever", c)),
)


@settings(
    max_examples=5, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(case=hostile)
@example(case=("stdin forever", "plan"))
@example(case=("device", "/dev/zero"))
def test_inputs_that_imply_unbounded_work_are_refused_fast_and_small(tmp_path, case):
    """Refused within 10 s and 1 GiB, exit 3 or 5, no traceback."""
    kind, value = case
    if kind == "stdin forever":  # `yes | mmtrack COMMAND -`
        with subprocess.Popen(["yes", "0,0,0,0,0,0,0,0,0,0"], stdout=subprocess.PIPE) as feed:
            done, seconds, peak = _child([value, "-", "-q"], stdin=feed.stdout)
            feed.kill()
        assert done.returncode == 5 and seconds < ANSWER_S and 0 < peak < PEAK_RSS
        return
    if kind == "set":
        args = ["simulate", PLAN, "-q", "--set", value]
    elif kind == "device":
        args = ["plan", value, "-q"]
    else:
        path = tmp_path / ("config.yaml" if kind == "bomb" else "plan.json")
        path.write_text(value)
        args = (
            ["simulate", PLAN, "-q", "--config", str(path)]
            if kind == "bomb"
            else ["plan", str(path), "-q"]
        )
    done, seconds, peak = _child(args)
    message = done.stderr.decode(errors="replace")
    assert done.returncode in (3, 5), message[-500:]
    assert "Traceback" not in message
    assert seconds < ANSWER_S and 0 < peak < PEAK_RSS, (seconds, peak)


def test_an_output_name_that_is_not_utf8_works(tmp_path):
    target = os.fsencode(tmp_path) + b"/ref\xff.h5"
    done = subprocess.run(
        [MMTRACK, "plan", PLAN, "-o", target, "-q"], capture_output=True, timeout=120
    )
    assert done.returncode == 0, done.stderr.decode(errors="replace")
    assert h5py.is_hdf5(target)
    with h5py.File(target) as f:
        assert "\\xff" in f.attrs["command_line"]


def test_urdf_entities_are_not_resolved(tmp_path):
    """An external entity in a URDF stays text: the file it names is never read."""
    from mmtrack.model.urdf import parse_urdf

    secret = tmp_path / "secret.txt"
    secret.write_text("the content of another file")
    text = (
        '<?xml version="1.0"?>\n'
        f'<!DOCTYPE robot [<!ENTITY e SYSTEM "file://{secret}">]>\n'
        '<robot name="&e;"><link name="a"/></robot>\n'
    )
    model = parse_urdf(tmp_path / "arm.urdf", text)
    assert "content" not in model.name


def _shipped_robot_text() -> str:
    from mmtrack.model.robot import robot_config_path

    return robot_config_path("smb_ur5").read_text()


@settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    content=st.text(alphabet=st.characters(blacklist_categories=("Cs",)), min_size=20, max_size=400)
)
def test_a_robot_urdf_pointing_at_another_file_never_echoes_it(tmp_path, content):
    """Whatever the file a robot YAML's ``urdf:`` names holds, the message names the file
    and never prints its content."""
    with tempfile.TemporaryDirectory() as tmp:
        other = Path(tmp) / "notes.txt"
        other.write_text(content)
        robot = Path(tmp) / "robot.yaml"
        robot.write_text(_shipped_robot_text().replace("ur5.urdf", str(other)))
        result = runner.invoke(app, ["plan", PLAN, "--robot", str(robot), "-q"])
    assert result.exit_code == 3, result.output
    assert "notes.txt" in result.stderr and "Traceback" not in result.output
    for line in (line.strip() for line in content.splitlines()):
        if len(line) >= 12:  # a run of the file's text long enough to mean "echoed"
            assert line not in result.stderr


@settings(
    max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    option=st.sampled_from(["--controller", "--scenario", "--config", "--robot"]),
    raw=st.binary(min_size=1, max_size=300)
    | st.text(min_size=1, max_size=100).map(lambda t: t.encode("latin-1", "replace")),
)
def test_binary_or_latin1_config_files_are_input_errors(option, raw):
    """A config, controller, scenario or robot file that is binary or not UTF-8: exit 3
    (bad input) or 2, never a crash."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "given.yaml"
        path.write_bytes(raw)
        result = runner.invoke(
            app, ["simulate", PLAN, option, str(path), "-q", "--set", "goal.max_steps=1"]
        )
    assert result.exit_code in (0, 2, 3), (option, raw, result.output)
    assert "Traceback" not in result.output and "internal error" not in result.stderr

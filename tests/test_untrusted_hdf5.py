"""Run files from somebody else: nothing is read from outside the file, nothing unbounded.

Each case takes a valid run file and adds one HDF5 feature that would make ``export``
read another file, decode through a filter mmtrack does not write, or allocate what the
file only declares; every command that reads it must refuse it (exit 5, naming the
object) without echoing anything from the other file and without writing output.
"""

import shutil
import tempfile
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from mmtrack.cli.app import app

from .conftest import TRAJECTORIES

runner = CliRunner()
SECRET = b"do-not-leak-1234567890"


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("run") / "run.h5"
    plan = str(TRAJECTORIES / "straight_pass.yaml")
    result = runner.invoke(
        app, ["simulate", plan, "-o", str(path), "-q", "--set", "mpc.horizon=10"]
    )
    assert result.exit_code == 0, result.output
    return path


def external_storage(f, folder, group="run", name="notes"):
    other = folder / "other.bin"
    other.write_bytes(SECRET * 100)
    f[group].create_dataset(name, shape=(100,), dtype="S22", external=[(str(other), 0, 2200)])


def virtual_dataset(f, folder, group="run", name="notes"):
    other = folder / "other.h5"
    with h5py.File(other, "w") as g:
        g["x"] = np.frombuffer(SECRET, dtype=np.uint8)
    layout = h5py.VirtualLayout(shape=(len(SECRET),), dtype=np.uint8)
    layout[:] = h5py.VirtualSource(str(other), "x", shape=(len(SECRET),))
    f[group].create_virtual_dataset(name, layout)


def external_link(f, folder, group="run", name="notes"):
    other = folder / "other.h5"
    with h5py.File(other, "w") as g:
        g["x"] = np.frombuffer(SECRET, dtype=np.uint8)
    f[group][name] = h5py.ExternalLink(str(other), "/x")


def soft_link(f, folder, group="run", name="notes"):
    f[group][name] = h5py.SoftLink("/run/t")


def plugin_filter(f, folder, group="run", name="notes"):
    f[group].create_dataset(name, data=np.zeros(1000), compression="lzf")


def declared_huge(f, folder, group="run", name="notes"):
    f[group].create_dataset(name, shape=(int(2e11),), dtype="f8", chunks=(4096,))


CASES = {
    "external storage": (external_storage, "external storage"),
    "virtual dataset": (virtual_dataset, "virtual dataset"),
    "external link": (external_link, "external link"),
    "soft link": (soft_link, "soft link"),
    "plugin filter": (plugin_filter, "filter 32000"),
    "declared 1.6 TB": (declared_huge, "declares"),
}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("command", ["export", "report", "compare", "simulate"])
def test_a_file_that_reads_elsewhere_or_declares_too_much_is_refused(
    run_file, tmp_path, case, command
):
    make, message = CASES[case]
    hostile = tmp_path / "hostile.h5"
    shutil.copy(run_file, hostile)
    with h5py.File(hostile, "a") as f:
        make(f, tmp_path)
    out = tmp_path / "out"
    args = {
        "export": ["export", str(hostile), "-o", str(out)],
        "report": ["report", str(hostile), "-o", str(out)],
        "compare": ["compare", str(hostile)],
        "simulate": ["simulate", str(hostile), "-o", str(out)],
    }[command]
    result = runner.invoke(app, args)
    assert result.exit_code == 5, (case, command, result.output)
    assert "/run/notes" in result.stderr and message in result.stderr
    assert SECRET.decode() not in result.output
    assert not out.exists()


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    case=st.sampled_from(sorted(CASES)),
    group=st.sampled_from(["run", "reference", "summary", "robot", "plan"]),
    name=st.text(alphabet="abcdefghijklmnopqrstuvwxyz_0123456789", min_size=1, max_size=12),
)
def test_anywhere_in_the_file_is_refused(run_file, case, group, name):
    """The same features in any group under any name: refused, nothing leaked, no output."""
    make, message = CASES[case]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        hostile = folder / "hostile.h5"
        shutil.copy(run_file, hostile)
        with h5py.File(hostile, "a") as f:
            if name in f[group]:
                return
            make(f, folder, group, name)
        out = folder / "out.json"
        result = runner.invoke(app, ["export", str(hostile), "-o", str(out)])
        assert result.exit_code == 5, (case, group, name, result.output)
        assert f"/{group}/{name}" in result.stderr and message in result.stderr
        assert SECRET.decode() not in result.output and not out.exists()

"""Output paths: a symlink is written through, special files are never replaced, long
names work, an unwritable target is found before the work, no temp file survives."""

import os
import pty
import stat
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.cli.common import Terminated
from mmtrack.errors import IOFailure
from mmtrack.io.atomic import atomic_path

from .conftest import TRAJECTORIES

runner = CliRunner()
PLAN = str(TRAJECTORIES / "straight_pass.yaml")


def _plan_to(target, *extra):
    return runner.invoke(app, ["plan", PLAN, "-q", "-o", str(target), *extra])


def test_symlink_is_written_through_and_stays_a_link(tmp_path):
    real = tmp_path / "real.h5"
    real.write_bytes(b"old")
    link = tmp_path / "link.h5"
    link.symlink_to(real)
    assert _plan_to(link).exit_code == 5  # exists: no --force
    assert real.read_bytes() == b"old"
    result = _plan_to(link, "--force")
    assert result.exit_code == 0, result.output
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert real.read_bytes()[:8] == b"\x89HDF\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.h5", "real.h5"]


def test_dangling_symlink_creates_its_target(tmp_path):
    link = tmp_path / "link.h5"
    link.symlink_to(tmp_path / "made.h5")
    assert _plan_to(link).exit_code == 0
    assert link.is_symlink() and (tmp_path / "made.h5").stat().st_size > 0


def test_fifo_is_never_replaced(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    for extra in ((), ("--force",)):
        result = _plan_to(fifo, *extra)
        assert result.exit_code == 5 and "is a FIFO" in result.stderr
        assert stat.S_ISFIFO(fifo.stat().st_mode)
    assert list(tmp_path.iterdir()) == [fifo]


@pytest.mark.parametrize("device", ["/dev/null", "/dev/full"])
def test_device_is_never_replaced(device):
    if not os.path.exists(device):
        pytest.skip(f"no {device}")
    for command in (["plan", PLAN], ["generate"]):
        result = runner.invoke(app, [*command, "-o", device, "--force"])
        assert result.exit_code == 5 and "is a device" in result.stderr
        assert stat.S_ISCHR(os.stat(device).st_mode)


def test_a_folder_is_not_an_output_file(tmp_path):
    result = _plan_to(tmp_path, "--force")
    assert result.exit_code == 5 and "is a folder" in result.stderr


def test_longest_file_name_works(tmp_path):
    target = tmp_path / ("r" * 252 + ".h5")  # 255 bytes, the usual NAME_MAX
    result = _plan_to(target)
    assert result.exit_code == 0, result.output
    assert [p.name for p in tmp_path.iterdir()] == [target.name]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder_is_refused_before_simulating(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        result = runner.invoke(app, ["simulate", PLAN, "-o", str(folder / "run.h5")])
    finally:
        folder.chmod(0o700)
    assert result.exit_code == 5 and "not writable" in result.stderr
    assert "simulating" not in result.stderr and "EE error" not in result.stderr


def test_unwritable_folder_is_found_before_simulating(tmp_path, monkeypatch):
    """The order of the checks, also where the suite runs as root (which may write anywhere)."""
    monkeypatch.setattr("mmtrack.io.atomic.os.access", lambda path, mode: False)
    result = runner.invoke(app, ["simulate", PLAN, "-o", str(tmp_path / "run.h5")])
    assert result.exit_code == 5 and "not writable" in result.stderr
    assert "EE error" not in result.stderr


def test_binary_to_a_terminal_is_refused_before_simulating():
    main, child = pty.openpty()
    try:
        done = subprocess.run(
            [sys.executable, "-m", "mmtrack", "simulate", PLAN, "-o", "-"],
            stdout=child,
            stderr=subprocess.PIPE,
            timeout=120,
            check=False,
        )
    finally:
        os.close(main)
        os.close(child)
    assert done.returncode == 5 and b"terminal" in done.stderr
    assert b"EE error" not in done.stderr


@pytest.mark.parametrize("failure", [Terminated, KeyboardInterrupt, IOFailure])
def test_no_temp_file_survives_an_interrupted_write(tmp_path, failure):
    target = tmp_path / "out.h5"
    with pytest.raises(failure), atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise failure("stop") if failure is IOFailure else failure()
    assert list(tmp_path.iterdir()) == []


def test_format_contradicting_the_suffix_is_a_usage_error(tmp_path):
    result = runner.invoke(app, ["generate", "-o", str(tmp_path / "p.json"), "--format", "csv"])
    assert result.exit_code == 2 and "names a json file" in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_report_does_not_create_parent_folders(tmp_path):
    run = tmp_path / "run.h5"
    assert (
        runner.invoke(
            app, ["simulate", PLAN, "-q", "-o", str(run), "--set", "mpc.horizon=10"]
        ).exit_code
        == 0
    )
    result = runner.invoke(app, ["report", str(run), "-o", str(tmp_path / "a" / "b")])
    assert result.exit_code == 5 and "no such folder" in result.stderr
    assert not (tmp_path / "a").exists()

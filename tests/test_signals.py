"""A CI job's time limit or Ctrl-C ends a run within a second, in every stage and with every
controller, leaving nothing behind: exit 143 (SIGTERM) or 130 (SIGINT). CasADi's solvers
poll the signal handlers and return the handler's exception as a RuntimeError; a wrapper
that took it for a failed solve carried on (a run outlived its SIGTERM by a minute)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .conftest import TRAJECTORIES

REACTION_S = 3.0  # the target is 1 s; the rest is slack for a loaded CI machine


def _interrupt(
    tmp_path: Path, args: list[str], stage: str, sig: int, **env: str
) -> tuple[int, float]:
    """Start ``mmtrack ARGS --progress plain``, send ``sig`` 0.5 s after ``stage``'s line on
    stderr; the exit code and the seconds from the signal to the exit."""
    command = [sys.executable, "-m", "mmtrack", *args, "--progress", "plain"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1", **env}
    process = subprocess.Popen(
        command, cwd=tmp_path, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, env=env
    )
    assert process.stderr is not None
    deadline = time.monotonic() + 120
    for line in process.stderr:
        if stage.encode() in line or time.monotonic() > deadline:
            break
    else:
        pytest.fail(f"the run ended (rc {process.wait()}) before {stage!r}")
    time.sleep(0.5)
    sent = time.monotonic()
    process.send_signal(sig)
    try:
        rc = process.wait(timeout=60)
    finally:
        process.kill()
        process.stderr.close()
    return rc, time.monotonic() - sent


@pytest.mark.parametrize(
    "controller, stage",
    [
        ("ltv_mpc", "retiming"),
        ("ltv_mpc", "simulating"),
        ("nmpc", "simulating"),
        ("nmpc_fatrop", "simulating"),
        ("nmpc_rti", "simulating"),
        ("classical", "simulating"),
    ],
)
def test_sigterm_ends_the_run_within_a_second(tmp_path, controller, stage):
    plan = str(TRAJECTORIES / "pick_and_place.yaml")
    args = ["simulate", plan, "--controller", controller, "-o", "run.h5"]
    if controller == "classical":  # steps of ~30 µs: a finer plant makes the run last
        args += ["--set", "plant.dt=0.0001"]
    rc, seconds = _interrupt(tmp_path, args, stage, signal.SIGTERM)
    assert rc == 143, rc
    assert seconds < REACTION_S, f"{seconds:.1f} s after SIGTERM"
    assert list(tmp_path.iterdir()) == []  # no output, no temp file


def test_ctrl_c_in_a_converged_nmpc_solve(tmp_path):
    plan = str(TRAJECTORIES / "straight_pass.yaml")
    args = ["simulate", plan, "--controller", "nmpc", "-o", "run.h5"]
    rc, seconds = _interrupt(tmp_path, args, "simulating", signal.SIGINT)
    assert rc == 130 and seconds < REACTION_S, (rc, seconds)
    assert list(tmp_path.iterdir()) == []


def test_sigterm_while_compiling_for_this_machine(tmp_path, tmp_path_factory):
    cache = tmp_path_factory.mktemp("cache")  # empty: the first run compiles
    plan = str(TRAJECTORIES / "straight_pass.yaml")
    args = ["simulate", plan, "-o", "run.h5"]
    rc, seconds = _interrupt(
        tmp_path, args, "compiling", signal.SIGTERM, MMTRACK_CACHE_DIR=str(cache)
    )
    assert rc == 143 and seconds < REACTION_S, (rc, seconds)
    assert list(tmp_path.iterdir()) == []
    assert not [p for p in cache.rglob("*") if p.is_file() and "tmp" in p.name]


def test_responsive_acts_on_an_interrupt_a_foreign_call_swallowed():
    """A signal CasADi's symbolics took in and returned from normally (the handler ran, its
    exception was dropped) is acted on while the next long call runs, not after it: the
    converged NMPC's 30 s solver build outlived a SIGTERM by over a minute (1 run in 7)."""
    from mmtrack import interrupts

    def build() -> int:
        interrupts._pending.append(interrupts.Terminated)  # what the swallowed signal left
        time.sleep(5.0)
        return 1

    started = time.monotonic()
    try:
        with pytest.raises(interrupts.Terminated):
            interrupts.responsive(build)
        assert time.monotonic() - started < 1.0
    finally:
        interrupts._pending.clear()

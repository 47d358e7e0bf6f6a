"""Actuator delay: the compensation keeps an aggressive MPC stable; divergence is reported."""

from pathlib import Path

import numpy as np
import pytest

from mmtrack.control.layers.delay import DelayCompensated
from mmtrack.errors import SolverError
from mmtrack.jobs.plan import PlanJobConfig, run_plan
from mmtrack.jobs.simulate import load_simulate_config, run_simulate
from mmtrack.model.state import reference_trajectory
from mmtrack.sim.controller import ControlOutput

from .conftest import TRAJECTORIES

PLAN = str(TRAJECTORIES / "straight_pass.yaml")


def _scenario(tmp_path, known: bool) -> str:
    path = tmp_path / f"delay_{known}.yaml"
    path.write_text(
        f"name: delay\ndelay_periods: 1\ndelay_known_to_controller: {str(known).lower()}\n"
    )
    return str(path)


@pytest.fixture(scope="module")
def full_mpc():
    return load_simulate_config(None, "ltv_mpc_full", ["mpc.horizon=10", "mpc.basis_size=10"])


def test_unknown_delay_destabilizes_the_unparametrized_mpc(tmp_path, full_mpc):
    with pytest.raises(SolverError, match="diverged at t = "):
        run_simulate(PLAN, full_mpc, scenarios=[_scenario(tmp_path, known=False)])


def test_known_delay_is_compensated(tmp_path, full_mpc):
    job = run_simulate(PLAN, full_mpc, scenarios=[_scenario(tmp_path, known=True)])
    stats = job.statistics
    assert stats.errors.ee_pos_rms_mm < 1.0
    assert stats.violations == []


def test_wrapper_predicts_through_the_pending_commands(robot):
    """The wrapped controller sees the state one period ahead, reached with the command
    already sent, and is asked for the input of that later sample."""
    reference = run_plan(PLAN, PlanJobConfig(), Path(PLAN).read_bytes()).result.reference
    X, U = reference_trajectory(reference)
    seen = []

    class Recorder:
        name = "recorder"

        def reset(self, reference):
            pass

        def step(self, k, x, u_prev):
            seen.append((k, x.copy(), u_prev.copy()))
            return ControlOutput(U[min(k, len(U) - 1)], X[min(k + 1, len(X) - 1)])

    wrapper = DelayCompensated(Recorder(), robot, 1)
    wrapper.reset(reference)
    k = 100
    wrapper._pending[0] = U[k]  # the command sent at the previous step acts now
    wrapper.step(k, X[k], U[k - 1])
    k_seen, x_seen, u_seen = seen[-1]
    assert k_seen == k + 1
    np.testing.assert_allclose(u_seen, U[k])
    assert np.abs(x_seen - X[k + 1]).max() < 5e-3  # the reference is nearly a model trajectory
    assert np.abs(x_seen - X[k]).max() > 10 * np.abs(x_seen - X[k + 1]).max()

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


class Recorder:
    """A controller that records what it is asked and follows the reference ``X, U``."""

    name = "recorder"

    def __init__(self, X, U):
        self.X, self.U, self.seen = X, U, []

    def reset(self, reference):
        pass

    def step(self, k, x, u_prev):
        self.seen.append((k, x.copy(), u_prev.copy()))
        X, U = self.X, self.U
        return ControlOutput(U[min(k, len(U) - 1)], X[min(k + 1, len(X) - 1)])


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
    recorder = Recorder(X, U)
    seen = recorder.seen
    wrapper = DelayCompensated(recorder, robot, 1)
    wrapper.reset(reference)
    k = 100
    wrapper._pending[0] = U[k]  # the command sent at the previous step acts now
    wrapper.step(k, X[k], U[k - 1])
    k_seen, x_seen, u_seen = seen[-1]
    assert k_seen == k + 1
    np.testing.assert_allclose(u_seen, U[k])
    assert np.abs(x_seen - X[k + 1]).max() < 5e-3  # the reference is nearly a model trajectory
    assert np.abs(x_seen - X[k]).max() > 10 * np.abs(x_seen - X[k + 1]).max()


def test_prediction_learns_the_model_error_from_the_measurements(robot):
    """A plant that differs from the model by a constant step error: the wrapper learns it
    from the measured transitions (a Smith predictor's observer) and predicts the state
    ahead with it, each model step plus the error."""
    from mmtrack.sim.plant import Plant, PlantConfig

    reference = run_plan(PLAN, PlanJobConfig(), Path(PLAN).read_bytes()).result.reference
    X, U = reference_trajectory(reference)
    w_true = np.zeros(X.shape[1])
    w_true[11:] = 1e-3  # joint speeds [rad/s per period]
    w_true[0] = 2e-4  # base x [m per period]
    recorder = Recorder(X, U)
    wrapper = DelayCompensated(recorder, robot, 2, gain=0.2)
    wrapper.reset(reference)
    model, dt = Plant(robot, PlantConfig()), reference.dt
    x = X[0]
    for k in range(200):
        acting = wrapper._pending[0]  # the command the actuator applies over this period
        wrapper.step(k, x, acting)
        x = model.rk4(x, acting, dt) + w_true
    learnt = wrapper._observer.disturbance
    observed = wrapper._observer.observed
    np.testing.assert_allclose(learnt[observed], w_true[observed], rtol=0, atol=1e-9)
    assert not learnt[~observed].any()
    pending = list(wrapper._pending)
    wrapper.step(200, x, pending[0])
    expected = model.rk4(model.rk4(x, pending[0], dt) + learnt, pending[1], dt) + learnt
    np.testing.assert_allclose(recorder.seen[-1][1], expected, rtol=0, atol=1e-12)


def test_known_delay_and_model_mismatch_leave_no_steady_error(tmp_path):
    """Links 5 % heavier than the model and two periods of known delay: the grasp holds
    (6.4 mm before the prediction carried the disturbance)."""
    path = tmp_path / "mismatch_delay.yaml"
    path.write_text(
        "name: mismatch_delay\nlink_mass_scale: 1.05\nlink_inertia_scale: 1.05\n"
        "delay_periods: 2\ndelay_known_to_controller: true\n"
    )
    cfg = load_simulate_config(None, None, [])
    stats = run_simulate(PLAN, cfg, scenarios=[str(path)]).statistics
    assert stats.scenario.grasp_success
    assert stats.scenario.grasp_error_max_mm < 2.5

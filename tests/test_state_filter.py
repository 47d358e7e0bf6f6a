"""The state filter on the twist and joints: its steady-state gains against the discrete
algebraic Riccati equation, its estimate against the true state of a robot driven open loop
under noisy sensors (with and without a model error it does not know), and the closed loop
it feeds (``noise_delay``: smoother commands, the grasp kept)."""

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from mmtrack.control.layers.estimated import Estimated
from mmtrack.control.layers.localization import PoseFilter
from mmtrack.control.layers.state_filter import (
    StateFilter,
    StateFilterConfig,
    steady_state_gains,
)
from mmtrack.jobs.simulate import load_simulate_config, make_controller, run_simulate
from mmtrack.model.state import StateLayout, reference_trajectory
from mmtrack.sim.plant import Plant, PlantConfig
from mmtrack.sim.scenario import Noise, Scenario

from .conftest import TRAJECTORIES


@pytest.mark.parametrize("seed", range(3))
def test_gains_are_the_riccati_equations(seed):
    rng = np.random.default_rng(seed)
    process, bias, noise = rng.uniform(1e-5, 1e-3, (3, 4))
    K, S = steady_state_gains(process, bias, noise)
    F, H = np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[1.0, 0.0]])
    for i in range(4):
        Q, R = np.diag([process[i] ** 2, bias[i] ** 2]), np.array([[noise[i] ** 2]])
        P = solve_discrete_are(F.T, H.T, Q, R)  # the prior covariance
        expected = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
        np.testing.assert_allclose(K[i], expected[:, 0], rtol=1e-8)
        np.testing.assert_allclose(S[i], P[0, 0] + R[0, 0], rtol=1e-8)


def test_noise_free_channels_pass_through():
    K, _ = steady_state_gains(np.ones(2), np.ones(2), np.array([0.0, 1.0]))
    np.testing.assert_array_equal(K[0], [1.0, 0.0])


def _open_loop(robot, reference, filter_model, rng, steps=150):
    """Drive the true robot with the reference's inputs for 3 s (open loop it stays near the
    reference that long); the filter (on ``filter_model``) sees the noisy measurements and
    the applied inputs. Errors of estimate and measurement to the truth, past the first
    0.6 s."""
    noise = Noise(twist=0.005, joint=2e-4, joint_velocity=0.002).std(robot.n_arm)
    truth = Plant(robot, PlantConfig())
    state_filter = StateFilter(filter_model, robot.n_arm, noise, StateFilterConfig())
    X, U = reference_trajectory(reference)
    x, u_prev = X[0].copy(), U[0]
    estimate_error, measured_error = [], []
    for k in range(steps):
        y = x + rng.normal(0.0, 1.0, x.size) * noise
        estimate = state_filter.estimate(y, u_prev, reference.dt)
        estimate_error.append(estimate - x)
        measured_error.append(y - x)
        u_prev = U[k]
        x = truth.advance(x, u_prev, reference.dt)
    return np.array(estimate_error)[30:], np.array(measured_error)[30:]


@pytest.mark.parametrize("model_error", [False, True])
def test_estimate_against_the_true_state(robot, straight_reference, model_error):
    """The twist and joint speed estimates are well inside the sensor noise off the true
    state and unbiased; when the filter's model misses 2 kg at the tool (a fixed-gain filter
    is then 18-28× the sensor noise off on wrists 1 and 2) the adapted process noise keeps
    them within 1.5× of it; the pose is passed through."""
    model = Plant(robot, PlantConfig())
    if model_error:
        model.set_payload(2.0)
    errors, raw = _open_loop(robot, straight_reference, model, np.random.default_rng(4))
    L = StateLayout(robot.n_arm)
    for index in (L.twist, L.qd):
        rms = np.sqrt((errors[:, index] ** 2).mean(axis=0))
        raw_rms = np.sqrt((raw[:, index] ** 2).mean(axis=0))
        assert np.all(rms < (1.5 if model_error else 0.7) * raw_rms), (rms, raw_rms)
        if not model_error:
            assert np.all(np.abs(errors[:, index].mean(axis=0)) < 0.2 * raw_rms)
    np.testing.assert_array_equal(errors[:, L.pose], raw[:, L.pose])


def _estimated_by(controller, kind):
    return isinstance(controller, Estimated) and isinstance(controller.estimator, kind)


def test_filter_is_used_only_with_noisy_twist_or_joints(robot):
    cfg = load_simulate_config(None, None, [])
    assert not _estimated_by(make_controller(robot, cfg, Scenario()), StateFilter)
    noisy = Scenario(noise=Noise(joint_velocity=0.002))
    assert _estimated_by(make_controller(robot, cfg, noisy), StateFilter)
    both = make_controller(robot, cfg, Scenario(noise=Noise(position=0.002, twist=0.005)))
    assert _estimated_by(both, PoseFilter) and _estimated_by(both._controller, StateFilter)
    off = load_simulate_config(None, None, ["state_filter.enabled=false"])
    assert not _estimated_by(make_controller(robot, off, noisy), StateFilter)


def test_closed_loop_commands_are_smoother_under_noise():
    """``noise_delay`` on the straight plan (no tail): the torque and base
    acceleration rates drop with the filter, the grasp is kept."""
    plan = str(TRAJECTORIES / "straight_pass.yaml")
    rates = {}
    for enabled in (True, False):
        cfg = load_simulate_config(
            None, None, [f"state_filter.enabled={str(enabled).lower()}", "goal.max_tail=0"]
        )
        stats = run_simulate(plan, cfg, scenarios=["noise_delay"], seed=1).statistics
        assert stats.scenario.grasp_success and stats.scenario.grasp_error_max_mm < 2.0
        rates[enabled] = stats.command_rate_rms
    for channel in ("base_v_dot", "torque:shoulder_pan_joint", "torque:wrist_2_joint"):
        assert rates[True][channel] < 0.8 * rates[False][channel], channel

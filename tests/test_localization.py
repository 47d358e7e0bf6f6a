"""The base localization filter: its Jacobians against finite differences, its estimate
against the true pose of a slipping base under noisy fixes and odometry, and the closed
loop it feeds (noisy localization: the grasp holds)."""

import math

import numpy as np
import pytest

from mmtrack.control.layers.estimated import Estimated
from mmtrack.control.layers.localization import (
    LocalizationConfig,
    PoseFilter,
    pose_step,
    pose_step_jacobians,
)
from mmtrack.jobs.simulate import load_simulate_config, make_controller, run_simulate
from mmtrack.sim.scenario import Noise, Scenario

from .conftest import TRAJECTORIES

PLAN = str(TRAJECTORIES / "straight_pass.yaml")


@pytest.mark.parametrize("seed", range(5))
def test_jacobians_match_central_differences(seed):
    rng = np.random.default_rng(seed)
    z = np.array([*rng.normal(0, 2, 2), rng.uniform(-math.pi, math.pi), *rng.uniform(0, 0.1, 2)])
    v, omega, dt = rng.uniform(-1, 1), rng.uniform(-1, 1), 0.02
    F, G = pose_step_jacobians(z, v, omega, dt)
    h = 1e-6
    F_fd = np.column_stack(
        [(pose_step(z + h * e, v, omega, dt) - pose_step(z - h * e, v, omega, dt)) / (2 * h) for e in np.eye(5)]
    )  # fmt: skip
    G_fd = np.column_stack(
        [
            (pose_step(z, v + h, omega, dt) - pose_step(z, v - h, omega, dt)) / (2 * h),
            (pose_step(z, v, omega + h, dt) - pose_step(z, v, omega - h, dt)) / (2 * h),
        ]
    )
    np.testing.assert_allclose(F, F_fd, rtol=0, atol=1e-9)
    np.testing.assert_allclose(G, G_fd, rtol=0, atol=1e-9)


def test_estimate_follows_a_slipping_base_far_better_than_the_fixes():
    """A base driving a curve with 5 % longitudinal slip and sideways slip, 5 mm / 0.5° fixes
    and 5 mm/s odometry noise: the estimate's error is a fraction of the fixes', unbiased,
    and the slip is found."""
    rng = np.random.default_rng(3)
    dt, steps, s_true, g_true = 0.02, 1500, 0.05, 0.075
    sigma_p, sigma_th, sigma_tw = 0.005, 0.0087, 0.005
    pose_filter = PoseFilter(sigma_p, sigma_th, sigma_tw, LocalizationConfig())
    z = np.array([0.0, 0.0, 0.0, s_true, g_true])
    errors, raw = [], []
    for k in range(steps):
        v, omega = 0.3 + 0.1 * math.sin(0.01 * k), 0.2 * math.sin(0.004 * k)
        if k:
            z = pose_step(z, v, omega, dt)  # the truth (constant twist over the period)
        fix = z[:3] + rng.normal(0, [sigma_p, sigma_p, sigma_th])
        twist = np.array([v, omega]) + rng.normal(0, sigma_tw, 2)
        estimate = pose_filter.update(fix, twist, dt)
        if k > 500:  # after the slip has been learnt
            errors.append(estimate - z[:3])
            raw.append(fix - z[:3])
    errors, raw = np.array(errors), np.array(raw)
    rms, raw_rms = np.sqrt((errors**2).mean(axis=0)), np.sqrt((raw**2).mean(axis=0))
    assert np.all(rms < 0.35 * raw_rms), (rms, raw_rms)
    assert np.all(np.abs(errors.mean(axis=0)) < 0.2 * raw_rms)
    s, _ = pose_filter.slip
    assert abs(s - s_true) < 0.02


def _localized(controller):
    return isinstance(controller, Estimated) and isinstance(controller.estimator, PoseFilter)


def test_filter_is_used_only_with_a_noisy_localization(robot):
    cfg = load_simulate_config(None, None, [])
    assert not _localized(make_controller(robot, cfg, Scenario()))
    noisy = Scenario(noise=Noise(position=0.005))
    assert _localized(make_controller(robot, cfg, noisy))
    off = load_simulate_config(None, None, ["localization.enabled=false"])
    assert not _localized(make_controller(robot, off, noisy))


def test_closed_loop_with_noisy_localization_grasps(tmp_path):
    """5 mm / 0.5° localization noise: the grasp error to the part stays at a few mm with
    the filter (it was above the 5 mm threshold without it)."""
    path = tmp_path / "localization.yaml"
    path.write_text("name: localization\nnoise: {position: 0.005, heading: 0.0087, twist: 0.005}\n")
    cfg = load_simulate_config(None, None, [])
    stats = run_simulate(PLAN, cfg, scenarios=[str(path)], seed=2).statistics
    assert stats.scenario.grasp_success and stats.scenario.grasp_error_max_mm < 3.0
    off = load_simulate_config(None, None, ["localization.enabled=false"])
    unfiltered = run_simulate(PLAN, off, scenarios=[str(path)], seed=2).statistics
    assert unfiltered.scenario.grasp_error_max_mm > 1.5 * stats.scenario.grasp_error_max_mm

"""Limit usage at the plant rate and the tool-speed rows: the maths behind the report."""

import numpy as np
import pinocchio as pin

from mmtrack.config import from_dict
from mmtrack.control.tool_speed import ToolSpeedRows
from mmtrack.model.limits import (
    MotionSamples,
    WindowLimits,
    is_planning_limit,
    jerk_usage,
    usage_series,
)
from mmtrack.model.state import StateLayout, reference_trajectory
from mmtrack.plan.retime import FEEDBACK_LIMITS, RetimeConfig
from mmtrack.sim.plant import Plant
from mmtrack.sim.usage import PlantRateUsage


def _moving_state(robot, reference):
    X, U = reference_trajectory(reference)
    k = int(np.argmax(np.abs(X[:, StateLayout(robot.n_arm).qd]).sum(axis=1)))
    return X[k], U[k]


def test_substeps_are_the_plants_own_states_and_rates(robot, straight_reference):
    plant = Plant(robot)
    x, u = _moving_state(robot, straight_reference)
    end, states, rates = plant.advance_sampled(x, u, 0.02)
    np.testing.assert_array_equal(end, plant.advance(x, u, 0.02))
    assert states.shape == (20, x.size)
    np.testing.assert_array_equal(states[0], x)
    for i in (0, 7, 19):
        np.testing.assert_allclose(rates[i], plant.derivative(states[i], u), rtol=1e-12)
    # the joint accelerations the report uses are the joint speeds' slope (1 ms steps)
    L = plant.layout
    slope = np.diff(states[:, L.qd], axis=0) / 0.001
    mid = 0.5 * (rates[1:, L.qd] + rates[:-1, L.qd])
    np.testing.assert_allclose(slope, mid, atol=1e-3 * np.abs(mid).max())


def test_period_peaks_are_the_max_over_its_substeps(robot, straight_reference):
    plant = Plant(robot)
    x, u = _moving_state(robot, straight_reference)
    usage = PlantRateUsage(robot, periods=3, chunk=2)
    for k in range(3):
        x_next, states, rates = plant.advance_sampled(x, u, 0.02)
        usage.record(k, states, rates, u)
        if k == 1:
            seen = states
        x = x_next
    names, peaks = usage.finish()
    L = plant.layout
    right, left = robot.wheel_speeds(seen[:, 3], seen[:, 4])
    tool = robot.arm.tool_speeds(seen[:, L.q], seen[:, L.qd])
    expected = usage_series(
        robot.limits,
        robot.joint_names,
        MotionSamples(
            v=seen[:, 3],
            omega=seen[:, 4],
            v_dot=np.full(20, u[0]),
            omega_dot=np.full(20, u[1]),
            qd=seen[:, L.qd],
            tau=np.tile(u[L.tau], (20, 1)),
            wheel_speed=np.column_stack((right, left)),
            qdd=np.array([plant.derivative(s, u)[L.qd] for s in seen]),
            tool_speed=tool,
            q=seen[:, L.q],
        ),
        WindowLimits(),
    )
    for j, name in enumerate(names):
        assert peaks[1, j] == expected[name].max(), name
    assert "tool_speed" in names and "joint_acceleration:elbow_joint" in names


def test_tool_speed_row_is_the_gradient_of_the_tool_speed(robot, straight_reference):
    """The row's coefficient is −∂‖J q̇‖/∂q̇ at the reference (finite differences), and its
    bound is the linearized limit: exact to first order in δq̇."""
    X, _ = reference_trajectory(straight_reference)
    L = StateLayout(robot.n_arm)
    rows = ToolSpeedRows(robot, X, margin=0.0, screen=0.5)
    k = int(np.flatnonzero(np.isfinite(rows.lower))[0])
    q_full = robot.configuration(X[k, L.pose], X[k, L.q])
    J = pin.computeFrameJacobian(
        robot.model, robot.data, q_full, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED
    )[:3, 3:]

    def speed(qd):
        return np.linalg.norm(J @ qd)

    qd, h = X[k, L.qd], 1e-6
    gradient = [(speed(qd + h * e) - speed(qd - h * e)) / (2 * h) for e in np.eye(L.n)]
    np.testing.assert_allclose(-rows.coeff[k, L.qd], gradient, rtol=1e-6, atol=1e-9)
    assert np.isclose(rows.lower[k], speed(qd) - robot.limits.tool_speed)
    dqd = 1e-4 * np.arange(1, L.n + 1)
    linear = speed(qd) + gradient @ dqd
    assert abs(speed(qd + dqd) - linear) < 1e-6  # second order
    dx = np.zeros(L.nx)
    dx[L.qd] = dqd
    assert (rows.coeff[k] @ dx >= rows.lower[k]) == (linear <= robot.limits.tool_speed)


def test_the_reference_leaves_the_feedback_its_margin(straight_reference):
    """The limits the controller bounds as states stay 2 % under the robot's (1 kHz check)."""
    margin = RetimeConfig().feedback_margin
    assert margin == 0.02
    for name, peak in straight_reference.usage.items():
        if name.split(":")[0] in FEEDBACK_LIMITS:
            assert peak <= 1.0 - margin + 1e-6, (name, peak)
    assert straight_reference.usage["base_v"] > 0.97  # and uses the rest


def test_planning_limits_are_named_apart():
    assert is_planning_limit("joint_acceleration:elbow_joint")
    assert not is_planning_limit("joint_velocity:elbow_joint")
    assert not is_planning_limit("tool_speed")
    assert from_dict(RetimeConfig, {"feedback_margin": 0.0}).feedback_margin == 0.0


def test_jerk_usage_is_the_acceleration_change_per_period(robot):
    """A base acceleration ramping at 5 m/s³ and an elbow at 20 rad/s³, sampled at 50 Hz:
    half the default base limit (10 m/s³) and of the elbow's (40 rad/s³)."""
    dt, t = 0.02, np.arange(10) * 0.02
    base = np.column_stack((5.0 * t, np.zeros_like(t)))
    qdd = np.zeros((10, robot.n_arm))
    qdd[:, 2] = 20.0 * t
    usage = jerk_usage(robot.limits, robot.joint_names, dt, base, qdd)
    assert usage["base_v_ddot"][0] == 0.0
    np.testing.assert_allclose(usage["base_v_ddot"][1:], 0.5)
    np.testing.assert_allclose(usage["joint_jerk:elbow_joint"][1:], 0.5)
    np.testing.assert_allclose(usage["base_omega_ddot"], 0.0)
    assert all(is_planning_limit(name) for name in usage)
    without = robot.limits.model_copy(update={"joint_jerk": None, "base_v_ddot": None})
    assert set(jerk_usage(without, robot.joint_names, dt, base, qdd)) == {"base_omega_ddot"}

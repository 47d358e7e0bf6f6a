"""Retiming: every limit re-checked independently on a dense resampling; consistency; failures."""

import numpy as np
import pytest

from mmtrack.errors import InfeasibleError
from mmtrack.model.robot import RobotModel
from mmtrack.model.trajectory import PHASES
from mmtrack.plan.generator import GeneratorConfig, generate_plan
from mmtrack.plan.retime import RetimeConfig, retime

TOL = 1e-9


def with_limits(robot, **changes):
    limits = robot.config.limits.model_copy(update=changes)
    return RobotModel(robot.config.model_copy(update={"limits": limits}), robot.urdf)


@pytest.fixture(scope="module", params=["straight", "curved", "pick_place"])
def dense(request, robot):
    plan = generate_plan(robot, GeneratorConfig(shape=request.param))
    result = retime(robot, plan, RetimeConfig(dt=0.001))  # deliver at 1 kHz: check every sample
    return plan, result


def test_every_limit_respected_at_1khz(robot, dense):
    _, result = dense
    ref = result.reference
    lim = robot.limits
    assert np.all(np.abs(ref.qd) <= robot.qd_max * (1 + TOL))
    assert np.all(np.abs(ref.qdd) <= robot.qdd_max * (1 + TOL))
    assert np.all(np.abs(ref.v) <= lim.base_v * (1 + TOL))
    assert np.all(np.abs(ref.omega) <= lim.base_omega * (1 + TOL))
    assert np.all(np.abs(ref.v_dot) <= lim.base_v_dot * (1 + TOL))
    assert np.all(np.abs(ref.omega_dot) <= lim.base_omega_dot * (1 + TOL))
    assert np.all(np.abs(ref.wheel_speed) <= lim.wheel_speed * (1 + TOL))
    # torques recomputed here from the delivered motion with the coupled inverse dynamics
    for k in range(0, ref.t.size, 7):
        vb, ab = (
            np.array([ref.v[k], 0, ref.omega[k]]),
            np.array([ref.v_dot[k], 0, ref.omega_dot[k]]),
        )
        tau = robot.inverse_dynamics(ref.base[k], ref.q[k], vb, ref.qd[k], ab, ref.qdd[k])[3:]
        np.testing.assert_allclose(tau, ref.tau[k], atol=1e-9)
        assert np.all(np.abs(tau) <= robot.tau_max * (1 + TOL))
        J = robot.ee_jacobian(ref.base[k], ref.q[k])[:3, 3:]
        assert np.linalg.norm(J @ ref.qd[k]) <= lim.tool_speed * (1 + TOL)
    if ref.grasp_window is not None:
        inside = (ref.t >= ref.grasp_window[0] + 1e-3) & (ref.t <= ref.grasp_window[1] - 1e-3)
        assert inside.any()
        assert np.all(np.abs(ref.v[inside]) <= 0.3 * (1 + TOL))
    # jerk, recomputed here: the change of every acceleration from one sample to the next
    dt = np.diff(ref.t)[:, None]
    assert np.all(np.abs(np.diff(ref.qdd, axis=0)) / dt <= np.array(lim.joint_jerk) * (1 + TOL))
    assert np.all(np.abs(np.diff(ref.v_dot)) / dt[:, 0] <= lim.base_v_ddot * (1 + TOL))
    assert np.all(np.abs(np.diff(ref.omega_dot)) / dt[:, 0] <= lim.base_omega_ddot * (1 + TOL))
    assert max(ref.usage.values()) <= 1 + TOL  # every limit, the jerk ones too


def test_reference_is_self_consistent(robot, dense):
    _, result = dense
    ref = result.reference
    dt = np.diff(ref.t)
    # integrating the rates (trapezoid, 1 kHz) gives back the positions and speeds
    q_int = ref.q[0] + np.cumsum(0.5 * (ref.qd[1:] + ref.qd[:-1]) * dt[:, None], axis=0)
    np.testing.assert_allclose(q_int, ref.q[1:], atol=2e-4)
    v_int = ref.v[0] + np.cumsum(0.5 * (ref.v_dot[1:] + ref.v_dot[:-1]) * dt)
    np.testing.assert_allclose(v_int, ref.v[1:], atol=1e-2)  # s-ddot jumps at gridpoints
    # the base reference is a unicycle: integrating (v, omega) reproduces the pose
    x, y, th = ref.base[0]
    for k in range(ref.t.size - 1):
        h = dt[k]
        thm = th + 0.5 * h * ref.omega[k]
        x += h * ref.v[k] * np.cos(thm)
        y += h * ref.v[k] * np.sin(thm)
        th += h * ref.omega[k]
    assert np.hypot(x - ref.base[-1, 0], y - ref.base[-1, 1]) < 0.02  # m, over the whole plan
    # starts and ends at rest
    assert abs(ref.v[0]) < 1e-9 and abs(ref.v[-1]) < 1e-3


def test_grasp_window_keeps_ee_on_part(robot, dense):
    plan, result = dense
    ref = result.reference
    inside = (ref.t >= ref.grasp_window[0]) & (ref.t <= ref.grasp_window[1])
    err = np.linalg.norm(ref.ee[inside, :3] - np.array(plan.part.pose.position), axis=1)
    assert err.max() < 1e-3  # m: the spline keeps the flange on the part while the base drives


def test_what_the_margin_and_the_jerk_limits_cost(robot, dense):
    """Without the jerk limits the dense check and the feedback margin cost at most 3 % over
    plain TOPP-RA; the jerk limits (the shipped defaults) at most 15 % more (measured 9–12 %
    on the generated plans), of which the smoothing window itself is ~0.2 s."""
    plan, result = dense
    unlimited = retime(robot, plan, RetimeConfig(dt=0.001, limit_jerk=False))
    assert unlimited.jerk_window == 0.0 and unlimited.duration <= 1.03 * result.duration_plain
    assert 0.1 < result.jerk_window < 0.5
    assert unlimited.duration < result.duration <= 1.15 * unlimited.duration


def test_slower_limits_give_longer_motion(robot, straight_plan):
    fast = retime(robot, straight_plan).reference.duration
    slow_robot = with_limits(robot, joint_acceleration=tuple(robot.qdd_max / 4))
    slow = retime(slow_robot, straight_plan).reference.duration
    assert slow > fast


def test_headroom_leaves_every_rate_limit_partly_unused(robot, straight_plan):
    """With 10 % headroom, every rate limit stays under 90 % on a 1 kHz resampling (checked
    here against the full limits), the usage is reported against the full limits, and the
    motion is longer but by less than 1/0.9."""
    full = retime(robot, straight_plan, RetimeConfig(dt=0.001)).reference
    spared = retime(robot, straight_plan, RetimeConfig(dt=0.001, headroom=0.1)).reference
    lim, bound = robot.limits, 0.9 * (1 + TOL)
    assert np.all(np.abs(spared.qd) <= robot.qd_max * bound)
    assert np.all(np.abs(spared.qdd) <= robot.qdd_max * bound)
    assert np.all(np.abs(spared.tau) <= robot.tau_max * bound)
    assert np.all(np.abs(spared.v) <= lim.base_v * bound)
    assert np.all(np.abs(spared.v_dot) <= lim.base_v_dot * bound)
    assert np.all(np.abs(spared.wheel_speed) <= lim.wheel_speed * bound)
    assert 0.85 < spared.usage["base_v"] <= bound  # the full limit is the reference
    assert full.duration < spared.duration < full.duration / 0.9
    assert max(full.usage.values()) > 0.98  # time-optimal without headroom
    with pytest.raises(ValueError):
        RetimeConfig(headroom=0.95)


def test_infeasible_torque_names_constraint_and_row(robot, straight_plan):
    torque = robot.tau_max * np.array([1, 0.05, 1, 1, 1, 1])  # cannot hold the arm up
    weak = with_limits(robot, joint_torque=tuple(torque))
    with pytest.raises(InfeasibleError, match=r"row \d+.*joint_torque:shoulder_lift_joint"):
        retime(weak, straight_plan)


def test_the_time_grid_is_uniform_and_ends_at_rest(robot, straight_plan):
    """``dt`` means what it says: every sample one period after the previous; the last one
    holds the final state, at rest."""
    result = retime(robot, straight_plan)
    ref = result.reference
    np.testing.assert_allclose(np.diff(ref.t), ref.dt, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ref.v[-1], 0.0, atol=1e-9)
    np.testing.assert_allclose(ref.qd[-1], 0.0, atol=1e-9)
    assert ref.duration == pytest.approx(ref.dt * (len(ref.t) - 1))


def test_the_reference_settles_at_rest(robot, straight_plan):
    """After the motion the reference holds its final state for ``settle_time``, phase
    ``settle``, truly at rest: no speed, no acceleration (the last sample used to carry the
    final deceleration, −1 m/s² at v = 0), torques that hold the arm against gravity."""
    ref = retime(robot, straight_plan, RetimeConfig(settle_time=0.5)).reference
    settle = ref.phase == PHASES.index("settle")
    assert settle[-1] and np.count_nonzero(settle) == pytest.approx(0.5 / ref.dt, abs=1)
    assert np.flatnonzero(settle)[0] == np.flatnonzero(~settle)[-1] + 1  # one block at the end
    for name in ("v", "omega", "v_dot", "omega_dot", "qd", "qdd"):
        np.testing.assert_array_equal(getattr(ref, name)[settle], 0.0, err_msg=name)
    k = int(np.flatnonzero(settle)[0])
    base_zero, arm_zero = np.zeros(3), np.zeros(robot.n_arm)
    gravity = robot.inverse_dynamics(
        ref.base[k], ref.q[k], base_zero, arm_zero, base_zero, arm_zero
    )[3:]
    np.testing.assert_allclose(ref.tau[settle], np.tile(gravity, (settle.sum(), 1)), atol=1e-9)
    shorter = retime(robot, straight_plan, RetimeConfig(settle_time=0.0)).reference
    assert ref.duration == pytest.approx(shorter.duration + 0.5, abs=ref.dt)


def test_dense_generated_plans_retime_like_coarse_ones(robot):
    """The generator joins its joint-space moves to the Cartesian phase with its velocity
    and curvature (C2) and solves IK to 1e-10: the path's curvature does not grow as rows
    get denser, nor jumps where the phases join, and a 22 501-row plan retimes (jerk not
    limited) within 4 % of the 226-row one (measured 9.46 s for 9.18 s; 13.5 s before).
    With the jerk limits the dense plan is slower (12.8 s for 10.2 s): the descent's own
    ``q‴`` jumps where it starts, which the coarse plan's spline rounds off."""
    durations, curvature, joins = [], [], []
    for spacing in (0.02, 0.0002):
        plan = generate_plan(robot, GeneratorConfig(row_spacing=spacing))
        second = np.diff(plan.q, 2, axis=0) / spacing**2
        curvature.append(np.abs(second).max())
        joins.append(np.abs(np.diff(second, axis=0)).max())  # curvature step between rows
        durations.append(retime(robot, plan, RetimeConfig(limit_jerk=False)).duration)
    assert curvature[1] < 1.1 * curvature[0]
    assert joins[1] < 0.2 * joins[0]  # C2: the steps shrink with the spacing
    assert durations[1] < 1.04 * durations[0]


def test_a_long_path_gets_gridpoints_for_its_length(straight_plan):
    from mmtrack.errors import InputError
    from mmtrack.plan.retime import grid_size

    cfg = RetimeConfig()
    assert grid_size(4.5, cfg, straight_plan) == 1000  # the shipped plans: the minimum
    assert grid_size(150.0, cfg, straight_plan) == 15001  # one per centimetre
    with pytest.raises(InputError, match="raise grid_step"):
        grid_size(5000.0, cfg, straight_plan)


def test_a_motion_longer_than_allowed_is_infeasible(robot, straight_plan):
    fastest = retime(robot, straight_plan, RetimeConfig(limit_jerk=False)).duration_plain
    with pytest.raises(InfeasibleError, match=r"lasts .* s \(more than 1 s\)"):
        retime(robot, straight_plan, RetimeConfig(), longest=1.0)
    assert retime(robot, straight_plan, RetimeConfig(), longest=fastest + 1.0).duration > fastest

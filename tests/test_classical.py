"""The classical pair: the tracking law's fixed point and convergence, and the comparison."""

import numpy as np
import pytest

from mmtrack.control.classical import ClassicalConfig, ClassicalController, unicycle_tracking
from mmtrack.control.factory import ltv_mpc
from mmtrack.report.statistics import summarize
from mmtrack.sim.loop import InitialOffset, simulate
from mmtrack.sim.plant import Plant


def test_zero_error_gives_the_reference_twist():
    cfg = ClassicalConfig()
    pose = np.array([1.0, -2.0, 0.3])
    assert unicycle_tracking(pose, pose, 0.7, 0.2, cfg) == pytest.approx((0.7, 0.2))


def test_kinematic_closed_loop_converges():
    """The law on an ideal unicycle following a circle from 20 cm / 10° off."""
    cfg, dt = ClassicalConfig(), 0.001
    v_ref, w_ref = 0.5, 0.25
    ref = np.array([0.0, 0.0, 0.0])
    x = np.array([-0.1, 0.2, np.radians(10)])
    for _ in range(int(20 / dt)):
        v, w = unicycle_tracking(x, ref, v_ref, w_ref, cfg)
        x = x + dt * np.array([v * np.cos(x[2]), v * np.sin(x[2]), w])
        ref = ref + dt * np.array([v_ref * np.cos(ref[2]), v_ref * np.sin(ref[2]), w_ref])
    assert np.hypot(*(x[:2] - ref[:2])) < 1e-3
    assert abs(np.angle(np.exp(1j * (x[2] - ref[2])))) < 1e-3


def test_classical_tracks_but_mpc_is_better_in_the_grasp_window(robot, straight_reference):
    ref = straight_reference
    classical = summarize(robot, simulate(robot, Plant(robot), ref, ClassicalController(robot)))
    mpc = summarize(robot, simulate(robot, Plant(robot), ref, ltv_mpc(robot)))
    assert classical.errors.ee_pos_rms_mm < 30
    # the classical law bounds nothing but the actuators: its tool speed may overshoot a
    # reference at 98 % of the limit (100.07 % measured); the MPC keeps every hardware limit
    assert set(classical.violations) <= {"tool_speed"}
    assert classical.limits["tool_speed"].peak_pct < 101.0
    assert mpc.violations == []
    assert mpc.grasp.ee_pos_max_mm < 0.2 * classical.grasp.ee_pos_max_mm


def test_classical_recovers_from_offset(robot, straight_reference):
    ref = straight_reference
    run = simulate(
        robot,
        Plant(robot),
        ref,
        ClassicalController(robot),
        InitialOffset(0.05, 0.0, np.radians(5)),
    )
    assert run.errors[0, 2] == pytest.approx(0.05, abs=1e-9)
    late = (run.t > 5.0) & (run.t < 6.0)  # the reference runs at the speed limit until ~4 s
    assert run.errors[late, 2].max() < 0.02  # base error [m] has decayed

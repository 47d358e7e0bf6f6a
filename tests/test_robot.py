"""Robot model: FK against an independent DH implementation, dynamics consistency, Jacobians."""

import numpy as np
import pinocchio as pin
import pytest

from mmtrack.model.robot import split_configuration

# UR5 (CB3) DH parameters as published by Universal Robots (thesis eq. 2.42 convention)
D = [0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823]
A = [0.0, -0.425, -0.39225, 0.0, 0.0, 0.0]
ALPHA = [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0]


def dh_fk(q):
    T = np.eye(4)
    for i in range(6):
        ct, st = np.cos(q[i]), np.sin(q[i])
        ca, sa = np.cos(ALPHA[i]), np.sin(ALPHA[i])
        T = T @ np.array(
            [
                [ct, -st * ca, st * sa, A[i] * ct],
                [st, ct * ca, -ct * sa, A[i] * st],
                [0, sa, ca, D[i]],
                [0, 0, 0, 1],
            ]
        )
    return T


def random_state(rng, robot):
    base = np.array([rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-np.pi, np.pi)])
    q = rng.uniform(-np.pi, np.pi, robot.n_arm)
    return base, q


def test_fk_matches_dh(robot):
    rng = np.random.default_rng(0)
    mount = robot.config.base.mount
    M_mount = np.eye(4)
    M_mount[:3, :3] = pin.rpy.rpyToMatrix(*mount.rpy)
    M_mount[:3, 3] = mount.xyz
    for _ in range(50):
        base, q = random_state(rng, robot)
        x, y, th = base
        W = np.array(
            [
                [np.cos(th), -np.sin(th), 0, x],
                [np.sin(th), np.cos(th), 0, y],
                [0, 0, 1, 0],
                [0, 0, 0, 1],
            ]
        )
        expected = W @ M_mount @ dh_fk(q)
        np.testing.assert_allclose(robot.ee_pose(base, q).homogeneous, expected, atol=1e-12)


def test_published_masses(robot):
    masses = [robot.model.inertias[j].mass for j in range(2, robot.model.njoints)]
    np.testing.assert_allclose(masses, [3.7, 8.393, 2.33, 1.219, 1.219, 0.1879])
    # wrist inertias are the small published ones, not the ROS-I cylinders (~0.11 kg m^2)
    assert max(np.abs(robot.model.inertias[j].inertia).max() for j in (5, 6, 7)) < 0.01
    assert robot.model.inertias[1].mass == pytest.approx(109.0)


def test_mass_matrix_spd(robot):
    rng = np.random.default_rng(1)
    for _ in range(20):
        M = robot.mass_matrix(*random_state(rng, robot))
        np.testing.assert_allclose(M, M.T, atol=1e-12)
        assert np.linalg.eigvalsh(M).min() > 0


def test_jacobian_matches_finite_differences_on_manifold(robot):
    rng = np.random.default_rng(2)
    eps = 1e-7
    for _ in range(10):
        base, q = random_state(rng, robot)
        J = robot.ee_jacobian(base, q)
        q_full = robot.configuration(base, q)
        M0 = robot.ee_pose(base, q)
        for k in range(robot.model.nv):
            dv = np.zeros(robot.model.nv)
            dv[k] = eps
            M1 = robot.ee_pose(*split_configuration(pin.integrate(robot.model, q_full, dv)))
            lin = (M1.translation - M0.translation) / eps
            ang = pin.log3(M1.rotation @ M0.rotation.T) / eps
            np.testing.assert_allclose(J[:3, k], lin, atol=1e-5)
            np.testing.assert_allclose(J[3:, k], ang, atol=1e-5)


def test_rnea_with_base_motion_consistent_with_aba(robot):
    rng = np.random.default_rng(3)
    for _ in range(20):
        base, q = random_state(rng, robot)
        vb = np.array([rng.uniform(-1, 1), 0.0, rng.uniform(-1.5, 1.5)])
        ab = np.array([rng.uniform(-1, 1), 0.0, rng.uniform(-3, 3)])
        qd, qdd = rng.normal(size=6), rng.normal(size=6)
        tau = robot.inverse_dynamics(base, q, vb, qd, ab, qdd)
        a = pin.aba(robot.model, robot.data, robot.configuration(base, q), np.r_[vb, qd], tau)
        np.testing.assert_allclose(a, np.r_[ab, qdd], atol=1e-8)


def test_base_motion_changes_arm_torques(robot):
    base, q = np.zeros(3), np.array([0.0, -1.2, 1.2, -1.5, -1.57, 0.0])
    still = robot.inverse_dynamics(base, q, np.zeros(3), np.zeros(6), np.zeros(3), np.zeros(6))
    accel = robot.inverse_dynamics(
        base, q, np.zeros(3), np.zeros(6), np.array([1.0, 0, 2.0]), np.zeros(6)
    )
    assert np.abs(accel[3:] - still[3:]).max() > 0.5  # N m: the coupling is not negligible


def test_wheel_speeds_inverse_of_unicycle(robot):
    v, w = np.array([0.7]), np.array([0.4])
    right, left = robot.wheel_speeds(v, w)
    r, d = robot.wheel_radius, robot.track_width
    np.testing.assert_allclose(r * (right + left) / 2, v)
    np.testing.assert_allclose(r * (right - left) / d, w)

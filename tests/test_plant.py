"""Plant: energy conservation, agreement with the whole-body equations, open-loop
reproduction of the reference, integrator order; linearization against finite differences."""

import numpy as np
import pinocchio as pin
import pytest

from mmtrack.control.linearize import continuous_jacobians, rk4_step_jacobians
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import reference_trajectory
from mmtrack.sim.plant import Plant, PlantConfig, kinetic_energy


def random_xu(rng, plant):
    n = plant.layout.n
    x = np.concatenate(
        (
            rng.uniform(-2, 2, 2),
            rng.uniform(-np.pi, np.pi, 1),
            rng.uniform(-1, 1, 2),
            rng.uniform(-2, 2, n),
            rng.uniform(-1, 1, n),
        )
    )
    u = np.concatenate((rng.uniform(-1, 1, 2), rng.uniform(-2, 2, n)))  # N m: wrists are light
    return x, u


@pytest.fixture(scope="module")
def plant(robot):
    return Plant(robot)


def test_energy_conserved_without_gravity_and_torque(robot):
    zero_g = RobotModel(robot.config, robot.urdf)
    zero_g.model.gravity = pin.Motion.Zero()
    plant = Plant(zero_g, PlantConfig(dt=0.001, saturate=False))
    rng = np.random.default_rng(0)
    x, _ = random_xu(rng, plant)
    x[3:5] = 0.0  # still base
    u = np.zeros(plant.layout.nu)
    e0 = kinetic_energy(plant, x)
    for _ in range(30):
        x = plant.advance(x, u, 0.1)
    assert abs(kinetic_energy(plant, x) - e0) / e0 < 1e-6  # 3 s at 1 kHz


def test_partitioned_equation_matches_whole_body(robot, plant):
    rng = np.random.default_rng(1)
    L = plant.layout
    for _ in range(10):
        x, u = random_xu(rng, plant)
        qdd = plant.derivative(x, u)[L.qd]
        tau = robot.inverse_dynamics(
            x[:3], x[L.q], np.array([x[3], 0, x[4]]), x[L.qd], np.array([u[0], 0, u[1]]), qdd
        )
        np.testing.assert_allclose(tau[3:], u[L.tau], atol=1e-9)


def test_rk4_converges_at_fourth_order(plant):
    rng = np.random.default_rng(2)
    x0, u = random_xu(rng, plant)
    exact = x0.copy()
    for _ in range(800):
        exact = plant.rk4(exact, u, 0.1 / 800)
    errors = []
    for steps in (10, 20, 40):
        x = x0.copy()
        for _ in range(steps):
            x = plant.rk4(x, u, 0.1 / steps)
        errors.append(np.abs(x - exact).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.7), orders


def test_feed_forward_reproduces_reference(robot, plant, straight_reference):
    ref = straight_reference
    X, U = reference_trajectory(ref)
    x = X[0].copy()
    k_end = int(1.0 / ref.dt)  # 1 s open loop
    for k in range(k_end):
        x = plant.advance(x, U[k], ref.dt)
    err = x - X[k_end]
    assert np.abs(err[:2]).max() < 2e-3  # m
    assert np.abs(err[5:11]).max() < 5e-3  # rad


def test_continuous_jacobians_match_finite_differences(plant):
    rng = np.random.default_rng(3)
    eps = 1e-5
    for _ in range(5):
        x, u = random_xu(rng, plant)
        fx, fu = continuous_jacobians(plant, x, u)
        for j in range(x.size):
            d = np.zeros_like(x)
            d[j] = eps
            fd = (plant.derivative(x + d, u) - plant.derivative(x - d, u)) / (2 * eps)
            np.testing.assert_allclose(fx[:, j], fd, atol=1e-5, rtol=1e-5)
        for j in range(u.size):
            d = np.zeros_like(u)
            d[j] = eps
            fd = (plant.derivative(x, u + d) - plant.derivative(x, u - d)) / (2 * eps)
            np.testing.assert_allclose(fu[:, j], fd, atol=1e-5, rtol=1e-5)


def test_discrete_jacobians_match_finite_differences(plant):
    rng = np.random.default_rng(4)
    eps, h = 1e-6, 0.02
    x, u = random_xu(rng, plant)
    x_next, A, B = rk4_step_jacobians(plant, x, u, h)
    np.testing.assert_allclose(x_next, plant.rk4(x, u, h), atol=1e-12)
    for j in range(x.size):
        d = np.zeros_like(x)
        d[j] = eps
        fd = (plant.rk4(x + d, u, h) - plant.rk4(x - d, u, h)) / (2 * eps)
        np.testing.assert_allclose(A[:, j], fd, atol=1e-6)
    for j in range(u.size):
        d = np.zeros_like(u)
        d[j] = eps
        fd = (plant.rk4(x, u + d, h) - plant.rk4(x, u - d, h)) / (2 * eps)
        np.testing.assert_allclose(B[:, j], fd, atol=1e-6)


def test_torque_saturation(plant):
    u = np.full(plant.layout.nu, 1e4)
    np.testing.assert_array_equal(plant.saturate(u), plant.u_max)


def test_arm_torque_inverts_arm_acceleration(robot):
    plant = Plant(robot)
    plant.set_payload(2.0)
    rng = np.random.default_rng(5)
    for _ in range(5):
        x = np.concatenate((rng.normal(size=5), rng.uniform(-2, 2, 6), rng.normal(size=6)))
        base, qdd = rng.normal(size=2), rng.normal(size=6)
        tau = plant.arm_torque(x, base, qdd)
        np.testing.assert_allclose(
            plant.arm_acceleration(x, np.concatenate((base, tau))), qdd, atol=1e-9
        )

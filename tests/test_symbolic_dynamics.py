"""CasADi arm dynamics against pinocchio (the NMPC's model must be the plant's)."""

import numpy as np
import pytest

from mmtrack.model.symbolic import CasadiArmDynamics
from mmtrack.sim.plant import Plant


@pytest.fixture(scope="module")
def dynamics(robot):
    return CasadiArmDynamics(robot)


def test_rnea_matches_pinocchio(robot, dynamics):
    rng = np.random.default_rng(0)
    for _ in range(20):
        base = np.r_[rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi)]
        q, qd, qdd = rng.uniform(-np.pi, np.pi, 6), rng.normal(size=6), rng.normal(size=6)
        b = rng.normal(size=4)  # v, omega, v_dot, omega_dot
        expected = robot.inverse_dynamics(
            base, q, np.array([b[0], 0, b[1]]), qd, np.array([b[2], 0, b[3]]), qdd
        )[3:]
        got = np.array(dynamics.rnea(q, qd, qdd, b)).ravel()
        np.testing.assert_allclose(got, expected, atol=1e-9, rtol=1e-9)


def test_forward_dynamics_matches_the_plant(robot, dynamics):
    plant = Plant(robot)
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = np.concatenate(
            (
                rng.uniform(-2, 2, 3),
                rng.uniform(-1, 1, 2),
                rng.uniform(-2, 2, 6),
                rng.uniform(-1, 1, 6),
            )
        )
        u = np.concatenate((rng.uniform(-1, 1, 2), rng.uniform(-5, 5, 6)))
        expected = plant.arm_acceleration(x, u)
        got = np.array(
            dynamics.forward(x[5:11], x[11:17], np.r_[x[3], x[4], u[0], u[1]], u[2:])
        ).ravel()
        np.testing.assert_allclose(got, expected, atol=1e-9, rtol=1e-9)

"""Clearance: hand-computed cases for every shape, gradients and sphere Jacobians."""

import numpy as np
import pinocchio as pin
import pytest

from mmtrack.model.collision import Obstacle, clearances, distance, robot_spheres, sphere_centres
from mmtrack.model.robot import split_configuration


@pytest.mark.parametrize(
    ("obstacle", "centre", "radius", "expected"),
    [
        (Obstacle(shape="sphere", position=(1, 0, 0), radius=0.5), (3, 0, 0), 0.5, 1.0),
        (Obstacle(shape="sphere", position=(0, 0, 0), radius=1.0), (0.5, 0, 0), 0.1, -0.6),
        # vertical cylinder r = 0.3 from z = 0 to 2: beside it, above it, inside it
        (
            Obstacle(shape="cylinder", position=(0, 0, 0), radius=0.3, height=2.0),
            (1, 0, 1),
            0.2,
            0.5,
        ),
        (
            Obstacle(shape="cylinder", position=(0, 0, 0), radius=0.3, height=2.0),
            (0, 0, 2.5),
            0.1,
            0.4,
        ),
        (
            Obstacle(shape="cylinder", position=(0, 0, 0), radius=0.3, height=2.0),
            (0.2, 0, 1),
            0.1,
            -0.2,
        ),
        (
            Obstacle(shape="cylinder", position=(0, 0, 0), radius=0.3, height=2.0),
            (0.6, 0, 2.4),
            0.0,
            0.5,
        ),
        # box 2 x 1 x 1 yawed by 90°: its long side now along y
        (
            Obstacle(shape="box", position=(0, 0, 0), size=(2, 1, 1), yaw=np.pi / 2),
            (0, 2, 0),
            0.5,
            0.5,
        ),
        (
            Obstacle(shape="box", position=(0, 0, 0), size=(2, 1, 1), yaw=np.pi / 2),
            (1.5, 0, 0),
            0.5,
            0.5,
        ),
        (Obstacle(shape="box", position=(0, 0, 0), size=(2, 1, 1)), (0.9, 0, 0), 0.0, -0.1),
        (Obstacle(shape="box", position=(0, 0, 0), size=(2, 2, 2)), (4, 5, 1), 0.0, 5.0),
    ],
)
def test_hand_computed_distances(obstacle, centre, radius, expected):
    d, _ = distance(obstacle, 0.0, np.array(centre, float), radius)
    assert d == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("shape", ["sphere", "cylinder", "box"])
def test_gradient_matches_finite_differences(shape):
    rng = np.random.default_rng(0)
    obstacle = Obstacle(
        shape=shape,
        position=(0.2, -0.1, 0.0),
        radius=0.4,
        height=1.5,
        size=(0.8, 0.5, 0.6),
        yaw=0.3,
    )
    for _ in range(50):
        c = rng.uniform(-1.5, 1.5, 3)
        d, n = distance(obstacle, 0.0, c, 0.1)
        fd = np.array(
            [
                (distance(obstacle, 0.0, c + e, 0.1)[0] - distance(obstacle, 0.0, c - e, 0.1)[0])
                / 2e-6
                for e in 1e-6 * np.eye(3)
            ]
        )
        if abs(d) > 1e-3:  # away from the medial surfaces the distance is smooth
            np.testing.assert_allclose(n, fd, atol=1e-5)
        assert np.linalg.norm(n) == pytest.approx(1.0)


def test_moving_obstacle_and_appearance():
    obstacle = Obstacle(position=(0, 0, 0), radius=0.1, velocity=(1, 0, 0), appears_at=2.0)
    assert distance(obstacle, 3.0, np.array([1.0, 0, 0]), 0.1)[0] == pytest.approx(-0.2)


def test_sphere_jacobians_match_finite_differences(robot):
    spheres = robot_spheres(robot)
    rng = np.random.default_rng(1)
    base, q = np.array([0.3, -0.2, 0.4]), rng.uniform(-2, 2, 6)
    c0, J = sphere_centres(robot, spheres, base, q, jacobians=True)
    q_full = robot.configuration(base, q)
    for k in range(robot.model.nv):
        dv = np.zeros(robot.model.nv)
        dv[k] = 1e-7
        c1, _ = sphere_centres(
            robot, spheres, *split_configuration(pin.integrate(robot.model, q_full, dv))
        )
        np.testing.assert_allclose(J[:, :, k], (c1 - c0) / 1e-7, atol=1e-5)


def test_clearance_matrix_ignores_future_obstacles(robot):
    spheres = robot_spheres(robot)
    obstacles = (
        Obstacle(position=(3.0, 0, 0.5), radius=0.2),
        Obstacle(position=(0.0, 0, 0.2), appears_at=5.0),
    )
    d = clearances(
        robot, spheres, obstacles, 1.0, np.zeros(3), np.array([0.0, -2.0, 1.9, -1.47, -1.5708, 0.0])
    )
    assert d.shape == (len(spheres.radii), 2)
    assert np.all(np.isinf(d[:, 1])) and np.all(d[:, 0] > 2.0)


def test_braking_reserve_holds_only_near_an_obstacle(robot, straight_reference):
    """The joint speeds keep ``avoid_speed_fraction`` of their bounds on the horizons that
    pass a known obstacle, and all of them before and after it (a slow plan's fast place
    motion 3.5 m past a detour was held at 80 % and the base, pulled along, ended 65 mm
    beside the goal)."""
    from mmtrack.control.config import MPCConfig
    from mmtrack.control.problem import TrackingProblem
    from mmtrack.model.state import StateLayout

    config = MPCConfig(constraint_screen=0.0)  # every bound a row: compare them all
    problem = TrackingProblem(robot, straight_reference, config, None)
    qd = StateLayout(robot.n_arm).qd
    N, K = config.horizon, problem.samples
    middle = K // 2
    x, y = problem.X[middle, :2]
    problem.add_obstacle(Obstacle(position=(x, y + 0.7, 0.5), radius=0.1))

    def qd_upper(k: int) -> np.ndarray:
        rows, _, upper = problem.state_rows(k, np.zeros((N, problem.layout.nx)))
        at = rows[:, 1] >= qd.start
        return upper[at] + problem.X[k + 1 + rows[at, 0], rows[at, 1]]

    full = np.tile(problem.x_hi[qd.start - problem.bounded[0] :], N)
    assert np.allclose(qd_upper(0), full)
    assert np.allclose(qd_upper(middle - N // 2), config.avoid_speed_fraction * full)
    assert np.allclose(qd_upper(K - N - 2), full)
    assert problem.avoiding(middle - N // 2) and not problem.avoiding(0)

"""Joint-speed governor: inactive within the limits, lands an overspeeding joint on its limit."""

import numpy as np

from mmtrack.control.layers.governor import govern_joint_speeds
from mmtrack.sim.plant import Plant, PlantConfig

DT = 0.02


def test_commands_within_the_limits_pass_unchanged(robot):
    model = Plant(robot, PlantConfig(saturate=False))
    x = np.zeros(17)
    x[5:11] = [0.0, -1.2, 1.2, -1.5, -1.57, 0.0]
    u = np.concatenate((np.zeros(2), model.arm_torque(x, np.zeros(2), np.zeros(6))))
    governed, changed = govern_joint_speeds(model, x, u, DT, robot.qd_max)
    assert not changed and governed is u


def test_an_overspeeding_joint_lands_on_its_limit(robot):
    """A command that would carry one joint 20 % past its limit (the others at half speed,
    the base turning): governed, that joint ends on its limit and the others as they would
    have."""
    model = Plant(robot, PlantConfig(saturate=False))
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(500):  # draws until 5 are not already held by the torque limits
        if checked == 5:
            break
        x = np.zeros(17)
        x[3:5] = rng.uniform(-0.5, 0.5, 2)
        x[5:11] = rng.uniform(0.5 * robot.q_lower, 0.5 * robot.q_upper)
        x[11:] = 0.5 * robot.qd_max * rng.choice([-1.0, 1.0], 6)
        j = rng.integers(6)
        qdd = np.zeros(6)
        qdd[j] = (1.2 * np.sign(x[11 + j]) * robot.qd_max[j] - x[11 + j]) / DT
        base = rng.uniform(-0.5, 0.5, 2)
        u = np.concatenate((base, model.arm_torque(x, base, qdd)))
        if np.any(np.abs(u[2:]) > model.u_max[2:]):
            continue  # the torque limit alone would hold it
        before = model.rk4(x, u, DT)[11:]
        assert abs(before[j]) > robot.qd_max[j]
        governed, changed = govern_joint_speeds(model, x, u, DT, robot.qd_max)
        assert changed
        np.testing.assert_array_equal(governed[:2], u[:2])  # the base is not its business
        after = model.rk4(x, governed, DT)[11:]
        assert np.all(np.abs(after) <= (1 + 1e-4) * robot.qd_max)  # three Newton steps
        assert abs(after[j]) >= 0.99 * robot.qd_max[j]  # braked to the limit, not to rest
        others = np.arange(6) != j
        np.testing.assert_allclose(after[others], before[others], atol=0.05 * robot.qd_max[0])
        checked += 1
    assert checked == 5


def test_the_check_is_skipped_only_near_the_reference_and_far_from_the_limits(robot):
    from mmtrack.control.layers.governor import trusted
    from mmtrack.model.state import StateLayout

    L = StateLayout(robot.n_arm)
    x_next = np.zeros(17)
    x_next[11:] = 0.5 * robot.qd_max
    dx = np.zeros(17)
    dx[:3] = [1.0, -1.0, 0.8]  # where the base stands does not change the arm's dynamics
    assert trusted(L, dx, x_next, robot)
    for j, value in ((6, 0.2), (12, 1.0), (3, 0.3)):  # a joint, a joint speed, the base speed
        far = dx.copy()
        far[j] = value
        assert not trusted(L, far, x_next, robot)
    x_next[13] = 0.8 * robot.qd_max[2]
    assert not trusted(L, dx, x_next, robot)

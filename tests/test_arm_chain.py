"""The vectorized arm chain against pinocchio: flange Jacobians, tool speeds and the arm
torques of the RNEA on random configurations of the shipped UR5, a 7-DoF arm with an unaligned axis, and the fallback
for an arm that is not a chain of revolute joints."""

import numpy as np
import pinocchio as pin
import pytest

from mmtrack.model.arm_chain import CHAIN_FROM, ArmChain, BySize, PerSampleArm
from mmtrack.model.robot import load_robot

from .test_custom_robot import make_7dof


def _pinocchio_jacobians(robot, base, q):
    """World-aligned linear flange Jacobians of the arm joints, one pinocchio call each."""
    return np.array([robot.ee_jacobian(b, qk)[:3, 3:] for b, qk in zip(base, q, strict=True)])


def _heading(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[[ci, -si, 0.0], [si, ci, 0.0], [0.0, 0.0, 1.0]] for ci, si in zip(c, s)])


def _check_against_pinocchio(robot, seed):
    rng = np.random.default_rng(seed)
    K, n = 300, robot.n_arm
    q = rng.uniform(robot.q_lower, robot.q_upper, (K, n))
    qd = rng.uniform(-robot.qd_max, robot.qd_max, (K, n))
    base = np.column_stack((rng.uniform(-5, 5, (K, 2)), rng.uniform(-np.pi, np.pi, K)))
    expected = _pinocchio_jacobians(robot, base, q)
    # the chain's frame is the mount's: the world-aligned Jacobian is it turned by the heading
    turned = _heading(base[:, 2]) @ robot.arm.jacobians(q)
    np.testing.assert_allclose(turned, expected, rtol=0.0, atol=1e-12)
    speeds = np.linalg.norm(np.einsum("kcj,kj->kc", expected, qd), axis=1)
    np.testing.assert_allclose(robot.arm.tool_speeds(q, qd), speeds, rtol=1e-12, atol=1e-14)
    # the RNEA's arm rows with the base moving (and its pose anywhere: it drops out)
    velocity = np.column_stack((rng.normal(0, 1, (K, 3)), qd))
    acceleration = rng.normal(0, 3, (K, 3 + n))
    rnea = [
        pin.rnea(robot.model, robot.data, robot.configuration(b, qk), vk, ak)[3:]
        for b, qk, vk, ak in zip(base, q, velocity, acceleration, strict=True)
    ]
    torques = robot.arm.torques(q, velocity, acceleration)
    np.testing.assert_allclose(torques, rnea, rtol=0.0, atol=1e-10 * np.abs(rnea).max())


def test_chain_matches_pinocchio_on_the_shipped_arm():
    robot = load_robot()
    assert isinstance(robot.arm, BySize)
    _check_against_pinocchio(robot, 0)


def test_chain_matches_pinocchio_with_an_unaligned_axis(tmp_path):
    path = make_7dof(tmp_path)
    urdf = tmp_path / "arm7.urdf"
    urdf.write_text(urdf.read_text().replace('<axis xyz="1 0 0"/>', '<axis xyz="0 0.6 0.8"/>'))
    robot = load_robot(path)
    assert robot.n_arm == 7
    assert robot.model.joints[8].shortname() == "JointModelRevoluteUnaligned"
    assert isinstance(robot.arm, BySize)
    _check_against_pinocchio(robot, 1)


def test_an_arm_that_is_no_revolute_chain_falls_back_to_pinocchio(tmp_path):
    path = make_7dof(tmp_path)
    urdf = tmp_path / "arm7.urdf"
    text = urdf.read_text().replace(
        '<joint name="extra_joint" type="revolute">', '<joint name="extra_joint" type="prismatic">'
    )
    urdf.write_text(text)
    robot = load_robot(path)
    assert isinstance(robot.arm, PerSampleArm)
    assert ArmChain.of(robot.model, robot.ee_frame_id) is None
    _check_against_pinocchio(robot, 2)


@pytest.mark.parametrize("K", [1, 2])
def test_few_configurations(K):
    robot = load_robot()
    q = np.tile(robot.q_lower * 0.3, (K, 1))
    assert robot.arm.jacobians(q).shape == (K, 3, robot.n_arm)
    assert robot.arm.tool_speeds(q, np.zeros_like(q)).tolist() == [0.0] * K
    zero = np.zeros((K, 3 + robot.n_arm))
    assert robot.arm.torques(q, zero, zero).shape == (K, robot.n_arm)


@pytest.mark.parametrize("fallback", [False, True])
def test_sphere_centres_along_match_one_sample_at_a_time(fallback):
    """The collision spheres' centres at many poses at once, on the base and every link,
    equal pinocchio's per-sample ones (with the chain, and with the per-sample arm)."""
    from mmtrack.model.arm_chain import PerSampleArm
    from mmtrack.model.collision import (
        robot_spheres,
        sphere_centres,
        sphere_centres_along,
        sphere_mounts,
    )

    robot = load_robot()
    if fallback:
        robot.arm = PerSampleArm(robot.model, robot.ee_frame_id)
    spheres = robot_spheres(robot)
    rng = np.random.default_rng(3)
    K = CHAIN_FROM  # the chain's path (BySize) or the fallback's
    q = rng.uniform(robot.q_lower, robot.q_upper, (K, robot.n_arm))
    base = np.column_stack((rng.uniform(-5, 5, (K, 2)), rng.uniform(-np.pi, np.pi, K)))
    expected = np.array([sphere_centres(robot, spheres, b, qk)[0] for b, qk in zip(base, q)])
    along = sphere_centres_along(robot, sphere_mounts(robot, spheres), base, q)
    np.testing.assert_allclose(along, expected, atol=1e-12)


def test_small_batches_take_the_per_sample_path_with_the_same_numbers():
    robot = load_robot()
    assert isinstance(robot.arm, BySize)
    chain, per_sample = robot.arm.chain, robot.arm.per_sample
    rng = np.random.default_rng(5)
    for K in (3, CHAIN_FROM - 1):
        q = rng.uniform(robot.q_lower, robot.q_upper, (K, robot.n_arm))
        v, a = rng.normal(0, 1, (K, 3 + robot.n_arm)), rng.normal(0, 3, (K, 3 + robot.n_arm))
        np.testing.assert_allclose(chain.jacobians(q), per_sample.jacobians(q), atol=1e-12)
        np.testing.assert_allclose(chain.torques(q, v, a), per_sample.torques(q, v, a), atol=1e-10)
        np.testing.assert_array_equal(robot.arm.torques(q, v, a), per_sample.torques(q, v, a))

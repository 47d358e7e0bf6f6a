"""The arm's serial chain of revolute joints, vectorized over many configurations.

The dense check of a retimed motion asks for the tool speed and the joint torques at every
one of its 1 kHz samples, and the tool-speed rows of the MPC for the flange Jacobian at
every stage; one pinocchio call per sample made that most of a replan's compute. Here they
are computed for ``K`` configurations at once, in numpy, in the arm's mount frame (the base
joint's: the base pose drops out, a rotation about the vertical changes no speed and no
torque):

- flange Jacobian: column ``j`` is ``z_j × (p − o_j)`` (joint origin ``o_j``, axis ``z_j``,
  flange position ``p``); the tool velocity ``J q̇``;
- arm torques: the recursive Newton–Euler algorithm (Featherstone, body frames) with the
  mount moving as the planar base joint does (its velocity and acceleration in pinocchio's
  convention, gravity from the model), the torques the projections on each axis of the
  spatial forces summed from the flange down.

Tested against pinocchio on random configurations. Only a chain of revolute joints (any
axis) from the base joint to the flange's joint is supported; for anything else, and for
batches smaller than :data:`CHAIN_FROM` (where the chain's fixed cost of ~150 numpy calls
is more than the pinocchio calls), :func:`arm_kinematics` gives the same functions by one
pinocchio call per sample (``python benchmarks/bench_arm_chain.py`` times both).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

CHAIN_FROM = 200  # configurations: below, one pinocchio call each is faster (measured)
AXES = {  # pinocchio's revolute joints about a frame axis
    "JointModelRX": (1.0, 0.0, 0.0),
    "JointModelRY": (0.0, 1.0, 0.0),
    "JointModelRZ": (0.0, 0.0, 1.0),
}


class ArmKinematics(Protocol):
    """Batched arm kinematics and dynamics in the mount frame (K configurations)."""

    def jacobians(self, q: np.ndarray) -> np.ndarray:
        """Linear flange Jacobians (K, 3, n) [m/rad] of the arm joints ``q`` (K, n)."""
        ...

    def tool_speeds(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Flange speeds (K,) [m/s] relative to the mount for joints ``q``, speeds ``qd``."""
        ...

    def torques(self, q: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
        """Arm joint torques (K, n) [N m] for the generalized ``velocity``/``acceleration``
        (K, 3 + n): the planar base's ``(v_x, v_y, ω)`` in its frame, then the joints'."""
        ...

    def points(self, q: np.ndarray, joints: np.ndarray, local: np.ndarray) -> np.ndarray:
        """Positions (K, m, 3) [m] of points ``local`` (m, 3) fixed in the frames of the
        model's ``joints`` (m,) (1: the base joint, the mount frame itself)."""
        ...


def arm_kinematics(model: pin.Model, frame_id: int) -> ArmKinematics:
    """The vectorized chain of ``model``'s arm up to the flange ``frame_id`` for batches of
    ``CHAIN_FROM`` configurations or more where it is one (:meth:`ArmChain.of`), else one
    pinocchio call per sample."""
    per_sample = PerSampleArm(model, frame_id)
    chain = ArmChain.of(model, frame_id)
    return per_sample if chain is None else BySize(chain, per_sample)


class BySize:
    """:class:`ArmKinematics` by the chain for large batches, per sample for small ones
    (the chain's ~150 numpy calls cost more than 40 pinocchio calls: the MPC's horizon);
    the points always by the chain (a few numpy calls per point)."""

    def __init__(self, chain: ArmChain, per_sample: PerSampleArm) -> None:
        self.chain, self.per_sample = chain, per_sample

    def _for(self, q: np.ndarray) -> ArmKinematics:
        return self.chain if len(q) >= CHAIN_FROM else self.per_sample

    def jacobians(self, q: np.ndarray) -> np.ndarray:
        return self._for(q).jacobians(q)

    def tool_speeds(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self._for(q).tool_speeds(q, qd)

    def torques(self, q: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
        return self._for(q).torques(q, velocity, acceleration)

    def points(self, q: np.ndarray, joints: np.ndarray, local: np.ndarray) -> np.ndarray:
        return self.chain.points(q, joints, local)  # faster at every size (measured)


class PerSampleArm:
    """:class:`ArmKinematics` by pinocchio, one call per configuration (any arm)."""

    def __init__(self, model: pin.Model, frame_id: int) -> None:
        self.model, self.data, self.frame_id = model, model.createData(), frame_id

    def _configuration(self, q: np.ndarray) -> np.ndarray:
        return np.concatenate(([0.0, 0.0, 1.0, 0.0], q))  # the base at the origin

    def jacobians(self, q: np.ndarray) -> np.ndarray:
        frame, model, data = self.frame_id, self.model, self.data
        return np.array(
            [
                pin.computeFrameJacobian(
                    model, data, self._configuration(qk), frame, pin.LOCAL_WORLD_ALIGNED
                )[:3, 3:]
                for qk in q
            ]
        ).reshape(len(q), 3, model.nv - 3)

    def tool_speeds(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return _speeds(self.jacobians(q), qd)

    def points(self, q: np.ndarray, joints: np.ndarray, local: np.ndarray) -> np.ndarray:
        model, data = self.model, self.data
        out = np.empty((len(q), len(joints), 3))
        for k, qk in enumerate(q):
            pin.forwardKinematics(model, data, self._configuration(qk))
            for i, (j, point) in enumerate(zip(joints, local, strict=True)):
                out[k, i] = data.oMi[1].actInv(data.oMi[int(j)].act(point))
        return out

    def torques(self, q: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
        model, data = self.model, self.data
        rows = [
            pin.rnea(model, data, self._configuration(q[k]), velocity[k], acceleration[k])[3:]
            for k in range(len(q))
        ]
        return np.array(rows).reshape(len(q), model.nv - 3)


@dataclass(frozen=True)
class ArmChain:
    """Joint placements ``R`` (n, 3, 3), ``p`` (n, 3) relative to their parents (the first
    relative to the base joint), unit ``axes`` (n, 3); the links' ``mass`` (n,) [kg],
    centres of mass ``com`` (n, 3) [m] and inertias about them ``inertia`` (n, 3, 3)
    [kg m²] in their joints' frames; the flange's position in the last joint's frame
    ``flange_p`` (3,); ``gravity`` (3,) [m/s²] in the base frame."""

    R: np.ndarray
    p: np.ndarray
    axes: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    flange_p: np.ndarray
    gravity: np.ndarray

    @classmethod
    def of(cls, model: pin.Model, frame_id: int) -> ArmChain | None:
        """The chain of ``model``'s arm (joints 2 …, each the child of the one before, the
        first of the base joint 1) up to the frame ``frame_id``; None if it is not one of
        revolute joints ending at that frame's joint."""
        frame = model.frames[frame_id]
        joints = list(range(2, model.njoints))
        if not joints or frame.parentJoint != joints[-1]:
            return None
        if any(model.parents[j] != j - 1 or model.nqs[j] != 1 for j in joints):
            return None
        axes = [_axis(model.joints[j]) for j in joints]
        if any(axis is None for axis in axes):
            return None
        placements = [model.jointPlacements[j] for j in joints]
        inertias = [model.inertias[j] for j in joints]
        return cls(
            R=np.array([m.rotation for m in placements]),
            p=np.array([m.translation for m in placements]),
            axes=np.array(axes, dtype=float),
            mass=np.array([i.mass for i in inertias]),
            com=np.array([i.lever for i in inertias]),
            inertia=np.array([i.inertia for i in inertias]),
            flange_p=np.array(frame.placement.translation),
            gravity=np.array(model.gravity.linear),
        )

    # every vector below is (3, K) and every rotation (3, 3, K): components first, so that
    # each operation is a few contiguous K-long products (25× faster than (K, 3, 3) here)
    def _rotations(self, q: np.ndarray) -> list[np.ndarray]:
        """Each joint's frame in its parent's, ``R_j Rot(z_j, q_j)`` (3, 3, K) per joint."""
        out = []
        for j in range(len(self.axes)):
            S = _skew(self.axes[j])
            RS, RSS = self.R[j] @ S, self.R[j] @ S @ S
            s, c = np.sin(q[:, j]), 1.0 - np.cos(q[:, j])
            out.append(self.R[j][:, :, None] + RS[:, :, None] * s + RSS[:, :, None] * c)
        return out

    def frames(self, q: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Each joint's frame in the mount frame: rotations (3, 3, K), origins (3, K)."""
        K = len(q)
        R, p = np.broadcast_to(np.eye(3)[:, :, None], (3, 3, K)), np.zeros((3, K))
        rotations, origins = [], []
        for j, relative in enumerate(self._rotations(q)):
            p = p + _turn(R, self.p[j][:, None])
            R = (R[:, :, None] * relative[None]).sum(axis=1)
            rotations.append(R)
            origins.append(p)
        return rotations, origins

    def jacobians(self, q: np.ndarray) -> np.ndarray:
        """Linear flange Jacobians (K, 3, n) [m/rad] of the arm joints ``q`` (K, n), in the
        arm's mount frame (the base joint's)."""
        rotations, origins = self.frames(q)
        axes = np.array([_turn(R, z[:, None]) for R, z in zip(rotations, self.axes, strict=True)])
        flange = origins[-1] + _turn(rotations[-1], self.flange_p[:, None])
        return _cross(axes, flange - np.array(origins)).transpose(2, 1, 0)

    def points(self, q: np.ndarray, joints: np.ndarray, local: np.ndarray) -> np.ndarray:
        """Positions (K, m, 3) [m] of points ``local`` (m, 3) fixed in the frames of the
        model's ``joints`` (m,) (1: the base joint, the mount frame itself)."""
        rotations, origins = self.frames(q)
        out = np.empty((len(q), len(joints), 3))
        for i, (j, point) in enumerate(zip(joints, local, strict=True)):
            if j == 1:
                out[:, i] = point
            else:
                out[:, i] = (origins[j - 2] + _turn(rotations[j - 2], point[:, None])).T
        return out

    def tool_speeds(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Flange speeds [m/s] relative to the mount for joints ``q``, speeds ``qd`` (K, n)."""
        return _speeds(self.jacobians(q), qd)

    def torques(self, q: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
        """Arm joint torques (K, n) [N m] at joints ``q`` (K, n) for the generalized
        ``velocity`` and ``acceleration`` (K, 3 + n): the planar base's ``(v_x, v_y, ω)`` in
        its own frame and their rates, then the arm joints' (pinocchio's RNEA, arm rows)."""
        K, n = q.shape
        vel, acc, zero = velocity.T, acceleration.T, np.zeros(K)
        w, v = np.stack((zero, zero, vel[2])), np.stack((vel[0], vel[1], zero))  # the mount's
        alpha = np.stack((zero, zero, acc[2]))  # spatial velocity and acceleration
        a = np.stack((acc[0], acc[1], zero)) - self.gravity[:, None]
        rotations = self._rotations(q)
        forces, moments = [], []
        for j, R in enumerate(rotations):
            z, p = self.axes[j][:, None], self.p[j][:, None]
            spin = z * vel[3 + j]
            w_parent, w = w, _turn_back(R, w) + spin
            v = _turn_back(R, v + _cross(w_parent, p))
            a = _turn_back(R, a + _cross(alpha, p)) + _cross(v, spin)
            alpha = _turn_back(R, alpha) + z * acc[3 + j] + _cross(w, spin)
            force, moment = self._link_force(j, w, v, alpha, a)
            forces.append(force)
            moments.append(moment)
        tau = np.empty((n, K))
        for j in range(n - 1, -1, -1):
            tau[j] = self.axes[j] @ moments[j]
            if j:  # the link's force and moment carried into its parent's frame
                f = _turn(rotations[j], forces[j])
                forces[j - 1] = forces[j - 1] + f
                moments[j - 1] = (
                    moments[j - 1] + _turn(rotations[j], moments[j]) + _cross(self.p[j][:, None], f)
                )
        return tau.T

    def _link_force(
        self, j: int, w: np.ndarray, v: np.ndarray, alpha: np.ndarray, a: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Spatial force ``I a + v ×* I v`` (3, K) × 2 of link ``j`` at its joint's origin."""
        m, c, Ic = self.mass[j], self.com[j][:, None], self.inertia[j]
        momentum = m * (v + _cross(w, c))  # linear; the angular one about the origin:
        angular = Ic @ w + _cross(c, momentum)
        inertial = m * (a + _cross(alpha, c))
        force = inertial + _cross(w, momentum)
        moment = Ic @ alpha + _cross(c, inertial) + _cross(w, angular) + _cross(v, momentum)
        return force, moment


def _speeds(J: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """``|J q̇|`` row-wise for Jacobians (K, 3, n) and speeds (K, n)."""
    w = (J * qd[:, None, :]).sum(axis=2)
    return np.sqrt((w * w).sum(axis=1))


def _axis(joint: pin.JointModel) -> tuple[float, float, float] | None:
    name = joint.shortname()
    if name in AXES:
        return AXES[name]
    if name == "JointModelRevoluteUnaligned":
        axis = np.asarray(joint.extract().axis, dtype=float)
        x, y, z = axis / np.linalg.norm(axis)
        return float(x), float(y), float(z)
    return None


def _skew(axis: np.ndarray) -> np.ndarray:
    x, y, z = axis
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _turn(R: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``R x`` for rotations (3, 3, K) and vectors (3, K) or (3, 1)."""
    return (R * x[None]).sum(axis=1)


def _turn_back(R: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``Rᵀ x`` for rotations (3, 3, K) and vectors (3, K)."""
    return (R * x[:, None]).sum(axis=0)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` for vectors (…, 3, K) or (3, 1), by components (np.cross is slower here)."""
    a0, a1, a2 = a[..., 0, :], a[..., 1, :], a[..., 2, :]
    b0, b1, b2 = b[..., 0, :], b[..., 1, :], b[..., 2, :]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-2)

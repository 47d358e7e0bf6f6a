"""The plant's dynamics as CasADi expressions (pinocchio's casadi bindings are not in the wheel).

Recursive Newton–Euler (inverse dynamics) and the articulated-body algorithm
(forward dynamics, O(n), no matrix inverse) over the pinocchio model's joint
placements, joint axes and spatial inertias, written with CasADi SX, with the base
motion imposed exactly as in :mod:`mmtrack.sim.plant`: the planar base has body velocity
``(v_x, v_y, ω)`` (``(v, 0, ω)`` without slip) and joint acceleration ``(v̇_x, v̇_y, ω̇)``;
gravity enters as an upward acceleration of the base. Spatial vectors are (linear;
angular), pinocchio's convention. The model of the NMPC (:mod:`mmtrack.control.solvers.nmpc`)
and, with the link inertias and the slip as parameters, of the compiled plant
(:mod:`mmtrack.model.compiled`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from mmtrack.model.robot import RobotModel

Vec3 = tuple[ca.SX, ca.SX, ca.SX]
Base = tuple[Vec3, Vec3]  # the root's body velocity and acceleration, planar


def _skew(p: ca.SX | ca.DM) -> ca.SX:
    return ca.vertcat(
        ca.horzcat(0, -p[2], p[1]), ca.horzcat(p[2], 0, -p[0]), ca.horzcat(-p[1], p[0], 0)
    )


def _motion_cross(v: ca.SX, m: ca.SX) -> ca.SX:
    """``v ×ₘ m`` for spatial vectors (linear; angular)."""
    return ca.vertcat(_skew(v[3:]) @ m[:3] + _skew(v[:3]) @ m[3:], _skew(v[3:]) @ m[3:])


def _force_cross(v: ca.SX, f: ca.SX) -> ca.SX:
    """``v ×* f`` for a spatial velocity and a spatial force (linear; angular)."""
    return ca.vertcat(_skew(v[3:]) @ f[:3], _skew(v[:3]) @ f[:3] + _skew(v[3:]) @ f[3:])


def spatial_inertia(p: ca.SX) -> ca.SX:
    """The 6×6 spatial inertia (linear; angular) ``[[m I, −[m c]ₓ], [[m c]ₓ, I_o]]`` of
    pinocchio's 10 dynamic parameters ``p`` (``pin.Inertia.toDynamicParameters``)."""
    mc = p[1:4]
    rotational = ca.vertcat(
        ca.horzcat(p[4], p[5], p[7]), ca.horzcat(p[5], p[6], p[8]), ca.horzcat(p[7], p[8], p[9])
    )
    return ca.vertcat(
        ca.horzcat(p[0] * ca.DM.eye(3), -_skew(mc)), ca.horzcat(_skew(mc), rotational)
    )


def _axis_rotation(axis: np.ndarray, angle: ca.SX) -> ca.SX:
    """Rodrigues: rotation by ``angle`` about the unit ``axis``."""
    K = _skew(ca.DM(axis))
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def _joint_axis(joint: pin.JointModel) -> np.ndarray:
    name = joint.shortname()
    axes = {"JointModelRX": [1.0, 0, 0], "JointModelRY": [0, 1.0, 0], "JointModelRZ": [0, 0, 1.0]}
    if name in axes:
        return np.array(axes[name])
    if name == "JointModelRevoluteUnaligned":
        return np.asarray(joint.axis, dtype=float)
    raise ValueError(f"casadi dynamics: unsupported arm joint type {name} (revolute only)")


class CasadiArmDynamics:
    """Symbolic arm torques and accelerations of a :class:`RobotModel` with base motion imposed."""

    def __init__(self, robot: RobotModel, model: pin.Model | None = None) -> None:
        model = robot.model if model is None else model  # e.g. a plant's model with a payload
        self.n = robot.n_arm
        self.parents = [model.parents[j] for j in range(model.njoints)]
        self.placements = [
            (
                np.array(model.jointPlacements[j].rotation),
                np.array(model.jointPlacements[j].translation),
            )
            for j in range(model.njoints)
        ]
        # joint axes in their own frames (universe and the planar base: unused zeros)
        self.axes = [np.zeros(3)] * 2 + [
            _joint_axis(model.joints[j]) for j in range(2, model.njoints)
        ]
        self.inertias: list[ca.DM | ca.SX] = [
            ca.DM(np.array(model.inertias[j].matrix())) for j in range(model.njoints)
        ]
        self.gravity = float(-model.gravity.linear[2])
        self.njoints = model.njoints
        q, qd, qdd = (ca.SX.sym(name, self.n) for name in ("q", "qd", "qdd"))
        base = ca.SX.sym("base", 4)  # v, omega, v_dot, omega_dot
        torque = ca.SX.sym("tau", self.n)
        self.rnea = ca.Function(
            "rnea", [q, qd, qdd, base], [self._rnea(q, qd, qdd, base, self.gravity)]
        )
        zero = ca.SX(0)
        self.forward = ca.Function(
            "arm_acceleration",
            [q, qd, base, torque],
            [self.aba(q, qd, (base[0], zero, base[1]), (base[2], zero, base[3]), torque)],
        )

    def _transform(self, j: int, angle: ca.SX) -> ca.SX:
        """The 6×6 parent→child motion transform of joint ``j``,
        ``X = [[Rᵀ, −Rᵀ[p]ₓ], [0, Rᵀ]]`` (its transpose maps child forces to the parent)."""
        R0, p0 = self.placements[j]
        R = ca.DM(R0) @ _axis_rotation(self.axes[j], angle)
        RT = R.T
        return ca.vertcat(ca.horzcat(RT, -RT @ _skew(ca.DM(p0))), ca.horzcat(ca.DM.zeros(3, 3), RT))

    def use_inertias(self, parameters: ca.SX) -> None:
        """Make the arm links' spatial inertias symbolic: ``parameters`` (10, n), per link
        pinocchio's dynamic parameters ``(m, m c, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz)`` (the
        rotational inertia about the joint frame's origin) [kg, kg m, kg m²]."""
        for j in range(2, self.njoints):
            self.inertias[j] = spatial_inertia(parameters[:, j - 2])

    def _outward(
        self, q: ca.SX, qd: ca.SX, base: Base, gravity: float
    ) -> tuple[list[ca.SX], list[ca.SX], list[ca.SX], list[ca.SX]]:
        """The outward velocity pass shared by RNEA and ABA: per joint the motion transform
        ``X``, the body velocity, the joint velocity ``S q̇``, and the accelerations list with
        the root's filled in (the rest is the caller's)."""
        nj = self.njoints
        X: list[ca.SX] = [ca.SX.zeros(6, 6)] * nj
        vel: list[ca.SX] = [ca.SX.zeros(6)] * nj
        vJ: list[ca.SX] = [ca.SX.zeros(6)] * nj
        acc: list[ca.SX] = [ca.SX.zeros(6)] * nj
        (vx, vy, omega), (ax, ay, omega_dot) = base
        vel[1] = ca.vertcat(vx, vy, 0, 0, 0, omega)  # the root's body velocity
        acc[1] = ca.vertcat(ax, ay, gravity, 0, 0, omega_dot)  # gravity: the root accelerating up
        for j in range(2, nj):
            X[j] = self._transform(j, q[j - 2])
            vJ[j] = ca.vertcat(ca.DM.zeros(3), ca.DM(self.axes[j])) * qd[j - 2]
            vel[j] = X[j] @ vel[self.parents[j]] + vJ[j]
        return X, vel, vJ, acc

    def aba(self, q: ca.SX, qd: ca.SX, velocity: Vec3, acceleration: Vec3, tau: ca.SX) -> ca.SX:
        """Articulated-body algorithm (Featherstone) with the root's body velocity
        ``(v_x, v_y, ω)`` and acceleration ``(v̇_x, v̇_y, ω̇)`` prescribed: O(n), no matrix
        inverse, so the expression stays small for derivatives. Returns ``q̈``."""
        nj = self.njoints
        X, vel, vJ, acc = self._outward(q, qd, (velocity, acceleration), self.gravity)
        c: list[ca.SX] = [ca.SX.zeros(6)] * nj
        IA: list[ca.SX] = [ca.SX.zeros(6, 6)] * nj
        pA: list[ca.SX] = [ca.SX.zeros(6)] * nj
        for j in range(2, nj):
            c[j] = _motion_cross(vel[j], vJ[j])
            IA[j] = ca.SX(self.inertias[j])
            pA[j] = _force_cross(vel[j], self.inertias[j] @ vel[j])
        U: list[ca.SX] = [ca.SX.zeros(6)] * nj
        D: list[ca.SX] = [ca.SX(1)] * nj
        u: list[ca.SX] = [ca.SX(0)] * nj
        for j in range(nj - 1, 1, -1):
            axis = ca.DM(self.axes[j])
            U[j] = IA[j][:, 3:] @ axis
            D[j] = axis.T @ U[j][3:]
            u[j] = tau[j - 2] - axis.T @ pA[j][3:]
            parent = self.parents[j]
            if parent >= 2:
                Ia = IA[j] - (U[j] @ U[j].T) / D[j]
                pa = pA[j] + Ia @ c[j] + U[j] * (u[j] / D[j])
                IA[parent] = IA[parent] + X[j].T @ Ia @ X[j]
                pA[parent] = pA[parent] + X[j].T @ pa
        qdd = [ca.SX(0)] * self.n
        for j in range(2, nj):
            axis = ca.DM(self.axes[j])
            a = X[j] @ acc[self.parents[j]] + c[j]
            qdd[j - 2] = (u[j] - U[j].T @ a) / D[j]
            acc[j] = a + ca.vertcat(ca.DM.zeros(3), axis) * qdd[j - 2]
        return ca.vertcat(*qdd)

    def _rnea(self, q: ca.SX, qd: ca.SX, qdd: ca.SX, base: ca.SX, gravity: float) -> ca.SX:
        """Recursive Newton–Euler: arm torques for accelerations ``qdd`` (no slip)."""
        nj = self.njoints
        zero = ca.SX(0)
        root = ((base[0], zero, base[1]), (base[2], zero, base[3]))
        X, vel, vJ, acc = self._outward(q, qd, root, gravity)
        forces: list[ca.SX] = [ca.SX.zeros(6)] * nj
        for j in range(2, nj):
            S = ca.vertcat(ca.DM.zeros(3), ca.DM(self.axes[j]))
            acc[j] = X[j] @ acc[self.parents[j]] + S * qdd[j - 2] + _motion_cross(vel[j], vJ[j])
            inertia = self.inertias[j]
            forces[j] = inertia @ acc[j] + _force_cross(vel[j], inertia @ vel[j])
        tau = [ca.SX(0)] * self.n
        for j in range(nj - 1, 1, -1):
            tau[j - 2] = ca.DM(self.axes[j]).T @ forces[j][3:]
            parent = self.parents[j]
            if parent >= 2:
                forces[parent] = forces[parent] + X[j].T @ forces[j]
        return ca.vertcat(*tau)

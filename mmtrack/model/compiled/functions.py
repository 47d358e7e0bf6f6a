"""The plant's equations as CasADi functions, ready to be generated as C.

The parameters ``p = (s, g, π_1 … π_n)`` carry what changes without changing the equations:
the skid-steer slip (``s`` longitudinal, ``g`` lateral gain, as in
:class:`mmtrack.sim.plant.Plant`) and the arm links' dynamic parameters ``π_j`` (10 each,
pinocchio's ``toDynamicParameters``: masses, payload, model mismatch). So one compiled
library serves a robot's kinematic structure whatever it carries.

Generated functions (every matrix output transposed, so that CasADi's column-major
memory reads as row-major numpy, and dense: the C writes structural zeros too):

- ``mm_f(x, u, p) → ẋ``
- ``mm_step(x, u, p, h) → (x⁺, ẋ)``: one RK4 step of length ``h`` and the rate at its start
- ``mm_step_jac(x, u, p, h) → (x⁺, Aᵀ, Bᵀ)``: the step and its exact Jacobians, chained
  through the four stages from ``(f, ∂f/∂x, ∂f/∂u)`` (the compact form: the Jacobian of the
  expanded step is ~40× larger C for the same numbers)
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from mmtrack.model.rk4 import rk4
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout
from mmtrack.model.symbolic import CasadiArmDynamics

SLIP_PARAMETERS = 2


def parameter_count(n: int) -> int:
    """Length of ``p`` for an ``n``-joint arm."""
    return SLIP_PARAMETERS + 10 * n


def parameters(model: pin.Model, slip: tuple[float, float]) -> np.ndarray:
    """``p`` of a plant: its slip and its pinocchio model's arm link inertias."""
    links = [model.inertias[j].toDynamicParameters() for j in range(2, model.njoints)]
    return np.concatenate((np.asarray(slip, dtype=float), *links))


def derivative(robot: RobotModel) -> ca.Function:
    """``mm_f(x, u, p) → ẋ``, the plant's :meth:`~mmtrack.sim.plant.Plant.derivative`."""
    L = StateLayout(robot.n_arm)
    x, u = ca.SX.sym("x", L.nx), ca.SX.sym("u", L.nu)
    p = ca.SX.sym("p", parameter_count(L.n))
    arm = CasadiArmDynamics(robot)
    arm.use_inertias(ca.reshape(p[SLIP_PARAMETERS:], 10, L.n))
    slip, gain = p[0], p[1]
    theta, v, omega = x[2], x[3], x[4]
    ground, lateral = (1 - slip) * v, gain * v * omega
    velocity = (ground, lateral, omega)
    acceleration = ((1 - slip) * u[0], gain * (u[0] * omega + v * u[1]), u[1])
    qdd = arm.aba(x[L.q], x[L.qd], velocity, acceleration, u[L.tau])
    c, s = ca.cos(theta), ca.sin(theta)
    xdot = ca.vertcat(
        ground * c - lateral * s, ground * s + lateral * c, omega, u[0], u[1], x[L.qd], qdd
    )
    return ca.Function("mm_f", [x, u, p], [ca.densify(xdot)], ["x", "u", "p"], ["xdot"])


def library_functions(robot: RobotModel) -> list[ca.Function]:
    """The functions of the compiled library: ``mm_f``, ``mm_step``, ``mm_step_jac``."""
    f = derivative(robot)
    L = StateLayout(robot.n_arm)
    x, u = ca.SX.sym("x", L.nx), ca.SX.sym("u", L.nu)
    p = ca.SX.sym("p", parameter_count(L.n))
    xdot = f(x, u, p)
    f_jac = ca.Function("mm_f_jac", [x, u, p], [xdot, ca.jacobian(xdot, x), ca.jacobian(xdot, u)])
    # RK4 in MX, calling f (the step) and f_jac (its sensitivities) as functions, so the
    # generated C evaluates them four times instead of expanding four copies
    X, Uu = ca.MX.sym("x", L.nx), ca.MX.sym("u", L.nu)
    P, H = ca.MX.sym("p", parameter_count(L.n)), ca.MX.sym("h")
    k1 = f(X, Uu, P)
    x_next = rk4(lambda z: f(z, Uu, P), X, H, k1)
    step = ca.Function(
        "mm_step",
        [X, Uu, P, H],
        [ca.densify(x_next), ca.densify(k1)],
        ["x", "u", "p", "h"],
        ["x_next", "xdot"],
    )
    return [f, step, _step_jacobian(f_jac, L, parameter_count(L.n))]


def _step_jacobian(f_jac: ca.Function, L: StateLayout, np_: int) -> ca.Function:
    """``mm_step_jac``: RK4 on the state and its sensitivities ``(∂x/∂x₀, ∂x/∂u)``."""
    X, Uu = ca.MX.sym("x", L.nx), ca.MX.sym("u", L.nu)
    P, H = ca.MX.sym("p", np_), ca.MX.sym("h")
    stages: list[tuple[ca.MX, ca.MX, ca.MX]] = []
    z, z_x, z_u = X, ca.MX.eye(L.nx), ca.MX.zeros(L.nx, L.nu)
    for scale in (0.0, 0.5, 0.5, 1.0):
        if stages:
            k, k_x, k_u = stages[-1]
            z, z_x, z_u = X + scale * H * k, ca.MX.eye(L.nx) + scale * H * k_x, scale * H * k_u
        xdot, fx, fu = f_jac(z, Uu, P)
        stages.append((xdot, fx @ z_x, fx @ z_u + fu))
    (k1, a1, b1), (k2, a2, b2), (k3, a3, b3), (k4, a4, b4) = stages
    x_next = X + (H / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    A = ca.MX.eye(L.nx) + (H / 6.0) * (a1 + 2 * a2 + 2 * a3 + a4)
    B = (H / 6.0) * (b1 + 2 * b2 + 2 * b3 + b4)
    return ca.Function(
        "mm_step_jac",
        [X, Uu, P, H],
        [ca.densify(x_next), ca.densify(A.T), ca.densify(B.T)],
        ["x", "u", "p", "h"],
        ["x_next", "A_T", "B_T"],
    )

"""The classical pair of the thesis: nonlinear unicycle tracking for the base (eq. 4.12,
in the form of De Luca, Oriolo and Vendittelli) and computed-torque PD for the arm (eq. 3.5).

Base, with the tracking error in the robot frame
``e = Rᵀ(θ) (q_ref − q)`` (``e₃ = θ_ref − θ``)::

    v = v_ref cos e₃ + k₁ e₁
    ω = ω_ref + k₂ v_ref (sin e₃ / e₃) e₂ + k₃ e₃

Tuning rule: ``k₁ = k₃ = 2 ζ √(ω_ref² + b v_ref²)``, ``k₂ = b`` (the linearized error
dynamics then have damping ``ζ`` and natural frequency ``√(ω_ref² + b v_ref²)``).
The plant takes base accelerations: the twist command is reached in one period,
within the acceleration limits.

Arm, with the base motion imposed (whole-body RNEA)::

    τ = RNEA(ξ, ξ̇, [a_b; q̈_ref + K_D (q̇_ref − q̇) + K_P (q_ref − q)])_arm

Tuning rule: critically damped, ``K_P = ω_n²``, ``K_D = 2 ζ ω_n``, with ``ω_n`` well
below the control rate (default 10 rad/s at 50 Hz).
"""

from __future__ import annotations

from typing import Self

import numpy as np
from pydantic import model_validator

from mmtrack.config import ConfigModel
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout, reference_trajectory
from mmtrack.model.trajectory import Reference
from mmtrack.sim.controller import ControlOutput


class ClassicalConfig(ConfigModel):
    """Gains of the classical pair (see the module docstring for the tuning rule)."""

    base_zeta: float = 0.7
    base_b: float = 10.0  # 1/m²
    arm_omega_n: float = 10.0  # rad/s
    arm_zeta: float = 1.0

    @model_validator(mode="after")
    def _check(self) -> Self:
        if min(self.base_zeta, self.base_b, self.arm_omega_n, self.arm_zeta) <= 0:
            raise ValueError("classical gains must be positive")
        return self


def unicycle_tracking(
    x: np.ndarray, ref: np.ndarray, v_ref: float, omega_ref: float, cfg: ClassicalConfig
) -> tuple[float, float]:
    """Twist ``(v, ω)`` [m/s, rad/s] of the nonlinear tracking law for pose ``x`` and ``ref``."""
    c, s = np.cos(x[2]), np.sin(x[2])
    dx, dy = ref[0] - x[0], ref[1] - x[1]
    e1, e2 = c * dx + s * dy, -s * dx + c * dy
    e3 = float(np.angle(np.exp(1j * (ref[2] - x[2]))))
    a = np.sqrt(omega_ref**2 + cfg.base_b * v_ref**2)
    k1 = k3 = 2.0 * cfg.base_zeta * a
    sinc = np.sinc(e3 / np.pi)  # sin(e3) / e3
    return (v_ref * np.cos(e3) + k1 * e1, omega_ref + cfg.base_b * v_ref * sinc * e2 + k3 * e3)


class ClassicalController:
    """Unicycle tracking + computed-torque PD, behind the common controller interface."""

    def __init__(self, robot: RobotModel, config: ClassicalConfig | None = None) -> None:
        self.robot = robot
        self.config = config or ClassicalConfig()
        self.layout = StateLayout(robot.n_arm)
        self.name = "classical"

    def reset(self, reference: Reference) -> None:
        self.reference = reference
        self.X, self.U = reference_trajectory(reference)

    def retarget(self, reference: Reference) -> None:
        """A replanned reference (the controller has no other state)."""
        self.reset(reference)

    def step(self, k: int, x: np.ndarray, u_prev: np.ndarray) -> ControlOutput:
        L, cfg, lim = self.layout, self.config, self.robot.limits
        k = min(k, len(self.X) - 1)
        xr, dt = self.X[k], self.reference.dt
        k_next = min(k + 1, len(self.X) - 1)
        v_cmd, w_cmd = unicycle_tracking(
            x, self.X[k_next], self.X[k_next, 3], self.X[k_next, 4], cfg
        )
        v_cmd = float(np.clip(v_cmd, -lim.base_v, lim.base_v))  # the base driver's speed limits
        w_cmd = float(np.clip(w_cmd, -lim.base_omega, lim.base_omega))
        a_v = float(np.clip((v_cmd - x[3]) / dt, -lim.base_v_dot, lim.base_v_dot))
        a_w = float(np.clip((w_cmd - x[4]) / dt, -lim.base_omega_dot, lim.base_omega_dot))
        kp, kd = cfg.arm_omega_n**2, 2.0 * cfg.arm_zeta * cfg.arm_omega_n
        qdd = self.reference.qdd[k] + kd * (xr[L.qd] - x[L.qd]) + kp * (xr[L.q] - x[L.q])
        tau = self.robot.inverse_dynamics(
            x[:3], x[L.q], np.array([x[3], 0.0, x[4]]), x[L.qd], np.array([a_v, 0.0, a_w]), qdd
        )[3:]
        u = np.concatenate(([a_v, a_w], tau))
        x_next = x.copy()
        x_next[3], x_next[4] = x[3] + a_v * dt, x[4] + a_w * dt
        x_next[L.q] = x[L.q] + x[L.qd] * dt + 0.5 * qdd * dt**2
        x_next[L.qd] = x[L.qd] + qdd * dt
        return ControlOutput(u, x_next, 0.0, 0, "classical", True)

"""Base localization filter: an extended Kalman filter on the base pose between the noisy
measurement and any controller (through :class:`~mmtrack.control.layers.estimated.Estimated`).

A localization fix (``x, y, θ`` with a few mm / a fraction of a degree of noise) is fused
with the wheel odometry (the measured twist ``v, ω``, whose ground speed the wheels' slip
changes). State ``z = (x, y, θ, s, g)``: the pose and the skid-steer slip of the plant's
model (ground speed ``(1 − s) v``, sideways speed ``g v ω``), so a slipping base does not
leave the estimate behind. One period ``dt`` with the mean measured twist ``(v, ω)``:

    x' = x + dt ((1 − s) v cos θ − g v ω sin θ)
    y' = y + dt ((1 − s) v sin θ + g v ω cos θ)
    θ' = θ + dt ω,   s' = s,   g' = g           (+ process noise)

and the measurement ``y = (x, y, θ) + v``. The noise levels are the scenario's (the
controller knows its sensors): without localization noise the layer is not used.
"""

from __future__ import annotations

import math

import numpy as np

from mmtrack.config import ConfigModel, NonNegative
from mmtrack.model.state import StateLayout

_LAYOUT = StateLayout(0)  # the base's slices do not depend on the arm


class LocalizationConfig(ConfigModel):
    """The base localization filter (``localization``): used when the scenario's base pose
    is noisy and ``enabled``; what the odometry misses per control period beyond its
    measured noise."""

    enabled: bool = True
    slip_walk: NonNegative = 2e-4  # random walk of the slip s and gain g per period
    odometry_walk: NonNegative = 1e-4  # m and rad per period the odometry model misses


def pose_step(z: np.ndarray, v: float, omega: float, dt: float) -> np.ndarray:
    """The filter's state ``z = (x, y, θ, s, g)`` one period ``dt`` on under the twist."""
    x, y, theta, s, g = z
    ground, lateral = (1.0 - s) * v, g * v * omega
    c, sn = math.cos(theta), math.sin(theta)
    return np.array(
        [x + dt * (ground * c - lateral * sn), y + dt * (ground * sn + lateral * c),
         theta + dt * omega, s, g]
    )  # fmt: skip


def pose_step_jacobians(
    z: np.ndarray, v: float, omega: float, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """``∂z'/∂z`` (5, 5) and ``∂z'/∂(v, ω)`` (5, 2) of :func:`pose_step`."""
    _, _, theta, s, g = z
    c, sn = math.cos(theta), math.sin(theta)
    ground, lateral = (1.0 - s) * v, g * v * omega
    F = np.eye(5)
    F[0, 2] = dt * (-ground * sn - lateral * c)
    F[1, 2] = dt * (ground * c - lateral * sn)
    F[0, 3], F[1, 3] = -dt * v * c, -dt * v * sn
    F[0, 4], F[1, 4] = -dt * v * omega * sn, dt * v * omega * c
    G = np.zeros((5, 2))
    G[0] = dt * np.array([(1 - s) * c - g * omega * sn, -g * v * sn])
    G[1] = dt * np.array([(1 - s) * sn + g * omega * c, g * v * c])
    G[2, 1] = dt
    return F, G


class PoseFilter:
    """The EKF above for noise levels ``position`` [m], ``heading`` [rad] (the fix) and
    ``twist`` [m/s, rad/s] (the odometry)."""

    def __init__(
        self, position: float, heading: float, twist: float, config: LocalizationConfig
    ) -> None:
        self.R = np.diag([position**2, position**2, heading**2])
        self.twist_var = np.full(2, twist**2)
        self.Q = np.diag([config.odometry_walk**2] * 3 + [config.slip_walk**2] * 2)
        self.reset()

    def reset(self) -> None:
        self.z: np.ndarray | None = None
        self.P = np.diag([*np.diag(self.R), 0.05**2, 0.05**2])
        self._twist = np.zeros(2)

    def update(self, pose: np.ndarray, twist: np.ndarray, dt: float) -> np.ndarray:
        """The pose estimate from the fix ``pose`` and the twist ``twist`` measured now."""
        if self.z is None:
            self.z, self._twist = np.array([*pose, 0.0, 0.0]), twist.copy()
            return pose.copy()
        v, omega = 0.5 * (self._twist + twist)  # mean twist over the period
        self._twist = twist.copy()
        F, G = pose_step_jacobians(self.z, v, omega, dt)
        z = pose_step(self.z, v, omega, dt)
        P = F @ self.P @ F.T + G @ np.diag(0.5 * self.twist_var) @ G.T + self.Q
        innovation = pose - z[:3]
        innovation[2] = math.remainder(innovation[2], 2 * math.pi)
        S = P[:3, :3] + self.R
        K = np.linalg.solve(S, P[:3, :]).T  # P Hᵀ S⁻¹ with H = [I 0]
        self.z = z + K @ innovation
        self.P = P - K @ P[:3, :]
        return self.z[:3].copy()

    def estimate(self, x: np.ndarray, u_applied: np.ndarray, dt: float) -> np.ndarray:
        """The measured state ``x`` with its base pose filtered (:class:`Estimator
        <mmtrack.control.layers.estimated.Estimator>`; the odometry is the measured twist)."""
        L = _LAYOUT
        estimate = x.copy()
        estimate[L.pose] = self.update(x[L.pose], x[L.twist], dt)
        return estimate

    @property
    def slip(self) -> tuple[float, float]:
        """The estimated slip ``(s, g)``."""
        return (0.0, 0.0) if self.z is None else (float(self.z[3]), float(self.z[4]))

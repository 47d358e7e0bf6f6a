"""State filter: a Kalman filter on the measured base twist and arm joints between the noisy
sensors and any controller (through :class:`~mmtrack.control.layers.estimated.Estimated`).

The measured twist ``(v, ω)``, joint angles ``q`` and speeds ``q̇`` are each filtered with the
two-state model of what the controller's model misses over one control period, a slowly
varying offset ``b``:

    x_{k+1} = F(x_k, u_k) + b_k + w,   b_{k+1} = b_k + w_b,   y_k = x_k + v,

``F`` one RK4 step of the controller's own model (its payload estimate included) under the
input that acted (the loop's applied, saturated command), ``v`` the sensor noise (the
scenario's noise levels: the controller knows its sensors), ``w`` and ``w_b`` what the model
misses per period (``state_filter``). The gains are the steady-state Kalman gains of that
model per channel (a 2 × 2 Riccati recursion; the process noise adapts to the innovations,
:class:`StateFilter`), so each period

    e = y − (F(x̂, u) + b̂),   x̂ ← F(x̂, u) + b̂ + K_x e,   b̂ ← b̂ + K_b e:

the model carries the estimate between measurements, so a command computed from it does not
follow the noise, and a steady model error (an unknown payload, a heavier link) is taken up
by ``b̂`` instead of leaving the estimate behind. The base pose is not filtered here (its
fix and odometry are fused by :mod:`mmtrack.control.layers.localization`); a channel
without noise passes through.
"""

from __future__ import annotations

import functools

import numpy as np

from mmtrack.config import ConfigModel, NonNegative
from mmtrack.model.state import StateLayout
from mmtrack.sim.plant import Plant


class StateFilterConfig(ConfigModel):
    """The state filter (``state_filter``): used when the scenario's twist or joint
    measurements are noisy and ``enabled``; what the controller's model misses over one
    control period, one standard deviation per kind of state entry, and the random walk of
    the offset as a fraction of it."""

    enabled: bool = True
    twist: NonNegative = 5e-4  # m/s, rad/s
    joint: NonNegative = 2e-5  # rad
    joint_velocity: NonNegative = 5e-4  # rad/s
    bias_ratio: NonNegative = 1.0


def steady_state_gains(
    process_std: np.ndarray, bias_std: np.ndarray, noise_std: np.ndarray, iterations: int = 2000
) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state Kalman gains ``(K_x, K_b)`` per channel (n, 2) of the state-and-offset
    model above (the Riccati recursion iterated to its fixed point) and the innovation
    variance there (n,); noise-free channels ``(1, 0)`` (the estimate is the measurement).
    Remembered per process (a sweep's seeds share their noise: 0.37 s a run otherwise)."""
    key = tuple(tuple(map(float, a)) for a in (process_std, bias_std, noise_std))
    K, S = _gains(*key, iterations)
    return K.copy(), S.copy()


@functools.lru_cache(maxsize=64)
def _gains(
    process: tuple[float, ...], bias: tuple[float, ...], noise: tuple[float, ...], iterations: int
) -> tuple[np.ndarray, np.ndarray]:
    process_std, bias_std, noise_std = np.array(process), np.array(bias), np.array(noise)
    n = process_std.size
    F = np.array([[1.0, 1.0], [0.0, 1.0]])
    Q = np.zeros((n, 2, 2))
    Q[:, 0, 0], Q[:, 1, 1] = process_std**2, bias_std**2
    r = noise_std**2
    noisy = r > 0.0
    r_safe = np.where(noisy, r, 1.0)
    P = np.tile(np.eye(2), (n, 1, 1)) * r_safe[:, None, None]
    K, S = np.zeros((n, 2)), r_safe
    for _ in range(iterations):
        P = F @ P @ F.T + Q  # prior
        S = P[:, 0, 0] + r_safe
        K = P[:, :, 0] / S[:, None]
        P = P - K[:, :, None] * P[:, 0:1, :]  # (I − K H) P with H = [1 0]
    return np.where(noisy[:, None], K, np.array([1.0, 0.0])), S


LEVELS = 10  # process-noise levels: standard deviations 1, 2, 4, … 512 × the configured
NIS_MEMORY = 0.2  # weight of the newest normalized innovation in its running mean
NIS_HIGH, NIS_LOW = 3.0, 0.5  # a mean above: one level up (the model misses more); below: down


class StateFilter:
    """The filter above on ``model`` (a controller's: its payload changes are seen), for the
    sensor noise ``noise_std`` (nx,) of the full measured state (the pose entries ignored).

    What the model misses is not known in advance (a payload not yet estimated moves the
    light wrist joints far from the model's prediction), so each channel adapts its process
    noise: the running mean of its normalized innovation ``e² / S`` (1 when the model is as
    good as assumed) above 3 raises that channel's level (process noise × 2, so the estimate
    follows the measurement more), below 0.5 lowers it; the gains of every level are the
    steady-state ones, computed once."""

    def __init__(
        self, model: Plant, n_arm: int, noise_std: np.ndarray, config: StateFilterConfig
    ) -> None:
        L = StateLayout(n_arm)
        self.model = model
        filtered = np.zeros(L.nx, dtype=bool)
        filtered[L.twist], filtered[L.q], filtered[L.qd] = True, True, True
        self.channels = np.flatnonzero(filtered & (noise_std > 0.0))
        process = np.zeros(L.nx)
        process[L.twist], process[L.q] = config.twist, config.joint
        process[L.qd] = config.joint_velocity
        process = process[self.channels]
        noise = noise_std[self.channels]
        levels = [
            steady_state_gains(scale * process, scale * config.bias_ratio * process, noise)
            for scale in 2.0 ** np.arange(LEVELS)
        ]
        self.gains = np.array([gains for gains, _ in levels])  # (LEVELS, n, 2)
        self.innovation_var = np.array([var for _, var in levels])  # (LEVELS, n)
        self.reset()

    def reset(self) -> None:
        self._last: np.ndarray | None = None
        self.bias = np.zeros(self.channels.size)
        self.level = np.zeros(self.channels.size, dtype=int)
        self.nis = np.ones(self.channels.size)

    def estimate(self, y: np.ndarray, u_applied: np.ndarray, dt: float) -> np.ndarray:
        """The state estimate from the measurement ``y`` and the input ``u_applied`` that
        acted over the last period ``dt`` [s] (:class:`Estimator
        <mmtrack.control.layers.estimated.Estimator>`)."""
        c = self.channels
        if self._last is None:
            self._last = y.copy()
            return y.copy()
        predicted = self.model.rk4(self._last, u_applied, dt)[c] + self.bias
        innovation = y[c] - predicted
        columns = np.arange(c.size)
        K = self.gains[self.level, columns]
        self.bias = self.bias + K[:, 1] * innovation
        estimate = y.copy()
        estimate[c] = predicted + K[:, 0] * innovation
        self._last = estimate
        self._adapt(innovation**2 / self.innovation_var[self.level, columns])
        return estimate.copy()

    def _adapt(self, normalized: np.ndarray) -> None:
        """One level up where the innovations have been too large, down where too small."""
        self.nis = (1.0 - NIS_MEMORY) * self.nis + NIS_MEMORY * normalized
        up = (self.nis > NIS_HIGH) & (self.level < LEVELS - 1)
        down = (self.nis < NIS_LOW) & (self.level > 0)
        self.level = self.level + up - down
        self.nis[up | down] = 1.0

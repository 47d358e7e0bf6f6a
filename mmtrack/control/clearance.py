"""Linearized obstacle-clearance rows for the LTV-MPC.

For every collision sphere ``s`` of the robot, stage ``i`` of the horizon and
obstacle ``o`` the controller has seen, with ``c_s`` the sphere centre and ``G_s``
its Jacobian with respect to the state deviation (taken along the reference, so
each sample is computed once), the row is

    d(c_s(x̂_i)) + n_sᵀ G_s (δx_{i+1} − δx̂_{i+1}) ≥ margin,

expanded about the previous prediction ``x̂`` (``n_s`` the distance gradient).
Only pairs closer than ``activation`` enter the QP.
"""

from __future__ import annotations

import numpy as np

from mmtrack.errors import ConfigError
from mmtrack.model.collision import Obstacle, distances, robot_spheres, sphere_centres
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout, state_to_tangent


class ClearanceRows:
    """Clearance constraints along a reference ``X`` sampled at times ``t``."""

    def __init__(
        self, robot: RobotModel, X: np.ndarray, t: np.ndarray, margin: float, activation: float
    ) -> None:
        self.robot, self.X, self.t = robot, X, t
        self.margin, self.activation = margin, activation
        self.layout = StateLayout(robot.n_arm)
        self.spheres = robot_spheres(robot) if robot.config.collision else None
        n_s = 0 if self.spheres is None else len(self.spheres.radii)
        self._C = np.empty((len(X), n_s, 3))  # sphere centres along the reference
        self._G = np.empty((len(X), n_s, 3, self.layout.nx))  # and their state Jacobians
        self._known = np.zeros(len(X), dtype=bool)
        self._closest = np.full(len(X), np.inf)  # closest pair along the reference [m]
        self.obstacles: list[Obstacle] = []

    def add(self, obstacle: Obstacle) -> None:
        if self.spheres is None:
            raise ConfigError("the robot file has no collision spheres: cannot avoid obstacles")
        if not self.obstacles:  # the first one: tabulate the spheres along the whole reference
            self._fill(np.arange(len(self.X)))
        self.obstacles.append(obstacle)
        assert self.spheres is not None
        n_s = len(self.spheres.radii)
        d, _ = distances(
            obstacle,
            np.repeat(self.t, n_s),
            self._C.reshape(-1, 3),
            np.tile(self.spheres.radii, len(self.X)),
        )
        self._closest = np.minimum(self._closest, d.reshape(len(self.X), n_s).min(axis=1))

    def closest(self, first: int, stop: int) -> float:
        """The smallest sphere–obstacle distance [m] along the reference over samples
        ``first … stop − 1`` (inf without obstacles)."""
        return float(self._closest[first:stop].min(initial=np.inf))

    def _fill(self, samples: np.ndarray) -> None:
        assert self.spheres is not None
        L = self.layout
        for j in samples[~self._known[samples]]:
            x = self.X[j]
            centres, J = sphere_centres(self.robot, self.spheres, x[:3], x[L.q], jacobians=True)
            assert J is not None
            self._C[j], self._G[j] = centres, J @ state_to_tangent(L, x)
            self._known[j] = True

    def rows(
        self, k: int, N: int, dX: np.ndarray, per_stage: int | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(stage, coefficient, lower)`` for the horizon starting at sample ``k``;
        ``dX`` (N, nx) is the predicted deviation at samples ``k + 1 … k + N``. With
        ``per_stage``, only that many pairs of each stage are kept, the closest (largest
        lower bound), in stage order."""
        assert self.spheres is not None
        radii = self.spheres.radii
        n_s = len(radii)
        samples = np.arange(k + 1, k + N + 1)
        self._fill(samples)
        G = self._G[samples]
        centres = self._C[samples] + np.einsum("iscx,ix->isc", G, dX)
        stage_idx, coeffs, lower = [], [], []
        for obstacle in self.obstacles:
            d, n = distances(
                obstacle, np.repeat(self.t[samples], n_s), centres.reshape(-1, 3), np.tile(radii, N)
            )
            near = np.flatnonzero(d < self.activation)
            if near.size == 0:
                continue
            i_stage, i_sphere = np.divmod(near, n_s)
            grad = np.einsum("rc,rcx->rx", n[near], G[i_stage, i_sphere])
            stage_idx.append(i_stage)
            coeffs.append(grad)
            lower.append(self.margin - d[near] + np.einsum("rx,rx->r", grad, dX[i_stage]))
        if not stage_idx:
            return np.zeros(0, dtype=int), np.zeros((0, self.layout.nx)), np.zeros(0)
        stage, coeff, low = np.concatenate(stage_idx), np.vstack(coeffs), np.concatenate(lower)
        if per_stage is None:
            return stage, coeff, low
        order = np.lexsort((-low, stage))  # by stage, closest first
        first = np.searchsorted(stage[order], stage[order])
        keep = order[np.arange(order.size) - first < per_stage]
        return stage[keep], coeff[keep], low[keep]


def collision_unavoidable(
    rows: np.ndarray | None,
    coeff: np.ndarray | None,
    lower: np.ndarray | None,
    dX: np.ndarray,
    margin: float,
    soon: int,
) -> bool:
    """Whether the optimal prediction ``dX`` (N, nx) still violates a clearance row
    (``stage, coefficient, lower`` as from :meth:`ClearanceRows.rows`) within the first
    ``soon`` stages: then no input keeps the robot clear within its limits."""
    if rows is None or coeff is None or lower is None or not len(rows):
        return False
    # predicted clearance of every row: margin − lower + grad · δx
    predicted = margin - lower + np.einsum("rx,rx->r", coeff, dX[rows])
    early = rows < soon
    return bool(early.any() and predicted[early].min() < 0.0)

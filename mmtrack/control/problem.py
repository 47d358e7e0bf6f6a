"""The tracking problem every MPC solver solves: built once per reference, solver-independent.

Over a horizon of ``N`` control periods from reference sample ``k``, stage ``i`` costs,
scaled by the non-decreasing ``w_i = growth^i`` (no terminal ingredient, Alamir 2018),

    w_i [ (δx_{i+1} − δx*_{i+1})ᵀ Q_{k+i+1} (δx_{i+1} − δx*_{i+1})
          + δu_iᵀ R δu_i + (δu_i − δu_{i−1})ᵀ R_Δ (δu_i − δu_{i−1}) ]

with ``δx = x − X_ref`` (heading wrapped), ``δu = u − U_ref``, ``δx*`` the end-effector
target shift towards the true part (zero until it is perceived). Inputs are bounded hard
at the actuator limits; ``v, ω, q, q̇`` softly (tightened by ``state_margin``; while a
known obstacle is near the horizon the joint speeds keep a braking reserve); the tool speed
by a soft linearized row where the reference uses it (:mod:`mmtrack.control.tool_speed`); obstacle
clearance by a soft linearized row per close sphere–obstacle pair
(:mod:`mmtrack.control.clearance`).

The problem holds the reference extended by ``N + 1`` samples at rest (the horizon runs
past the end), the stage weights along it and the scene the controller has learnt of
(obstacles, part target): a scenario event changes the problem, not the solver.
"""

from __future__ import annotations

import numpy as np

from mmtrack.control.clearance import ClearanceRows
from mmtrack.control.config import MPCConfig
from mmtrack.control.feedforward import consistent_reference
from mmtrack.control.part_target import part_target
from mmtrack.control.tables import cholesky_factors, stage_weight
from mmtrack.control.tool_speed import ToolSpeedRows
from mmtrack.model.collision import Obstacle
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout, reference_trajectory
from mmtrack.model.trajectory import PHASES, Reference
from mmtrack.sim.goal import AT_REST
from mmtrack.sim.plant import Plant


class TrackingProblem:
    """Costs, weights, bounds, windows, part target and clearance rows along one reference.

    Attributes
    ----------
    X, U : (K + N + 1, nx), (K + N + 1, nu) reference states and inputs, held at rest past
        the end, made consistent with the zero-order hold of ``model`` when it is given and
        ``config.feedforward_effort`` is set (:mod:`mmtrack.control.feedforward`; the
        reported errors stay against the planned reference); correction : (K + N + 1, nu)
        ``U`` less the planned inputs; t : (K + N + 1,) their times [s]
    Q : (K + N + 1, nx, nx) state weights (end-effector error through its Jacobian, ×
        ``grasp_factor`` in the grasp/place windows); Q_factor : their upper Cholesky factors
        ``U`` (``Q = UᵀU``), None when some weight is zero; R, R_rate : (nu, nu); w : (N,)
    u_max : (nu,) input bounds; bounded : indices of the softly bounded states;
        x_lo, x_hi : their bounds; target : (K + N + 1, nx) EE target shift or None
    """

    def __init__(
        self, robot: RobotModel, reference: Reference, config: MPCConfig, model: Plant | None
    ) -> None:
        self.robot, self.reference, self.config = robot, reference, config
        L = self.layout = StateLayout(robot.n_arm)
        N = self.horizon = config.horizon
        self.dt = reference.dt
        self.samples = len(reference.t)
        self.w = config.weight_growth ** np.arange(N)
        W = config.weights
        self.R = np.diag([W.base_acceleration] * 2 + [W.torque] * L.n)
        self.R_rate = np.diag([W.base_acceleration_rate] * 2 + [W.torque_rate] * L.n)
        self.u_max = robot.u_max
        self.bounded = np.arange(L.twist.start, L.nx)  # v, ω, q, q̇
        self.x_lo, self.x_hi, self.avoiding_bounds = _soft_bounds(robot, config, L)
        X, U = reference_trajectory(reference)
        hold = np.repeat(X[-1:], N + 1, axis=0)  # beyond the end: the last sample, at rest
        hold[:, np.r_[L.twist, L.qd]] = 0.0
        self.X = np.vstack((X, hold))
        self.U = np.vstack((U, np.repeat(U[-1:], N + 1, axis=0)))
        phases = np.concatenate((reference.phase, np.repeat(reference.phase[-1:], N + 1)))
        self.in_window = np.isin(phases, [PHASES.index("grasp"), PHASES.index("place")])
        self.Q = np.array(
            [stage_weight(robot, L, x, W, w) for x, w in zip(self.X, self.in_window, strict=True)]
        )
        self.correction = self._refine(model, reference.phase)
        self.Q_factor = cholesky_factors(self.Q)  # for the compiled condensing
        extra = np.arange(1, len(self.X) - self.samples + 1)
        self.t = np.concatenate((reference.t, reference.t[-1] + self.dt * extra))
        self.clearance = ClearanceRows(
            robot, self.X, self.t, config.obstacle_margin, config.obstacle_activation
        )
        self.target: np.ndarray | None = None
        self.screen = self.uses_range(self.X[:, self.bounded])
        self._screened = _bounds_along(self.screen, self.X, self.bounded, self.x_lo, self.x_hi)
        self.tool = ToolSpeedRows(robot, self.X, config.state_margin, config.constraint_screen)

    def _refine(self, model: Plant | None, phase: np.ndarray) -> np.ndarray:
        """Make ``X, U`` consistent with ``model``'s zero-order hold (when given and
        configured); the inputs' correction (K + N + 1, nu)."""
        planned, effort = self.U, self.config.feedforward_effort
        if model is None or effort is None:
            return np.zeros_like(planned)
        # the reference before a tail (held at rest) and, if it ends at rest, the horizon's
        # hold after it: a tail then only adds samples to what is tracked
        L, length = self.layout, int(np.count_nonzero(phase != PHASES.index("tail")))
        if np.abs(self.X[length - 1, np.r_[L.twist, L.qd]]).max() <= AT_REST:
            length += self.horizon + 1
        self.X, self.U = consistent_reference(
            model, self.X, self.U, self.Q, effort * self.R, self.dt, length
        )
        return self.U - planned

    # -- what the controller learns during the run --------------------------
    def set_part_offset(
        self, offset: np.ndarray, yaw: float, t_perceived: float, window: tuple[float, float]
    ) -> None:
        """The part is ``offset`` [m] / ``yaw`` [rad] from where the plan said, perceived at
        ``t_perceived`` [s]: the EE target moves to it through the grasp ``window``."""
        self.target = part_target(self.robot, self.X, self.t, offset, yaw, t_perceived, window)

    def add_obstacle(self, obstacle: Obstacle) -> None:
        """From now on the robot's collision spheres keep clear of ``obstacle``."""
        self.clearance.add(obstacle)

    @property
    def obstacles(self) -> list[Obstacle]:
        return self.clearance.obstacles

    def avoiding(self, k: int) -> bool:
        """Whether the horizon from ``k`` avoids an obstacle: one the controller knows comes
        within ``obstacle_activation`` of the robot's spheres along its reference. Only then
        is the motion expected to leave the reference (rows screened about the guess) and the
        joint speeds keep their braking reserve; an obstacle passed or far ahead costs none."""
        if not self.obstacles:  # the nominal step pays nothing for it
            return False
        stop = k + self.horizon + 1
        return self.clearance.closest(k + 1, stop) < self.config.obstacle_activation

    # -- one horizon ----------------------------------------------------------
    def clamp(self, k: int) -> int:
        """Sample ``k`` held at the reference's last sample."""
        return min(k, self.samples - 1)

    def stages(self, k: int) -> np.ndarray:
        """Reference samples ``k + 1 … k + N`` the horizon from ``k`` predicts."""
        return np.arange(k + 1, k + self.horizon + 1)

    def uses_range(self, x: np.ndarray) -> np.ndarray:
        """Whether bounded states ``x`` (…, k) use enough of their range to be constrained."""
        mid, half = 0.5 * (self.x_hi + self.x_lo), 0.5 * (self.x_hi - self.x_lo)
        return np.abs(x - mid) >= self.config.constraint_screen * half

    def state_rows(self, k: int, dX_guess: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Soft state bounds of the horizon from ``k``: ``(rows, lower, upper)`` with rows
        ``(stage i, state index)`` bounded on ``δx_{i+1}`` and the bounds as deviations.
        Only the states whose reference uses enough of its range are constrained; while
        :meth:`avoiding` also those the guess ``dX_guess`` (N, nx) takes there."""
        if not self.avoiding(k):  # the rows along the reference, found once
            first, last = np.searchsorted(self._screened[0], (k + 1, k + self.horizon + 1))
            stage, index, lower, upper = (a[first:last] for a in self._screened)
            return np.column_stack((stage - k - 1, index)), lower, upper
        stages = self.stages(k)  # avoiding: the motion leaves the reference, screen the guess
        mask = self.screen[stages] | self.uses_range(
            self.X[stages][:, self.bounded] + dX_guess[:, self.bounded]
        )
        rows = np.argwhere(mask)
        state_rows = np.column_stack((rows[:, 0], self.bounded[rows[:, 1]]))
        x_ref = self.X[stages][:, self.bounded][mask]
        lo, hi = self.avoiding_bounds
        lower = np.broadcast_to(lo, mask.shape)[mask] - x_ref
        upper = np.broadcast_to(hi, mask.shape)[mask] - x_ref
        return state_rows.astype(int), lower, upper

    def tool_rows(self, k: int, dX_guess: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(stage, coefficient, lower)`` tool-speed rows of the horizon from ``k``: about
        the reference, or about the guess ``dX_guess`` (N, nx) while :meth:`avoiding`."""
        return self.tool.rows(self.stages(k), dX_guess if self.avoiding(k) else None)

    def target_window(self, k: int) -> np.ndarray | None:
        """EE target shifts (N, nx) of the horizon from ``k``, None before the part is seen."""
        return None if self.target is None else self.target[k + 1 : k + self.horizon + 1]

    def clearance_rows(
        self, k: int, dX_guess: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(stage, coefficient, lower)`` clearance rows about the guess ``dX_guess``, the
        closest ``clearance_rows_per_stage`` of each stage."""
        per_stage = self.config.clearance_rows_per_stage
        return self.clearance.rows(k, self.horizon, dX_guess, per_stage=per_stage)


def _soft_bounds(
    robot: RobotModel, config: MPCConfig, L: StateLayout
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Soft bounds ``(lower, upper)`` of ``v, ω, q, q̇``, tightened by ``state_margin`` so
    that the slack never buys a real violation, and the same with the braking reserve
    ``avoid_speed_fraction`` on ``q̇`` (while avoiding)."""
    lim = robot.limits
    lo = np.concatenate(([-lim.base_v, -lim.base_omega], robot.q_lower, -robot.qd_max))
    hi = np.concatenate(([lim.base_v, lim.base_omega], robot.q_upper, robot.qd_max))
    shrink = config.state_margin * 0.5 * (hi - lo)
    reserve = np.ones(L.nx)
    reserve[L.qd] = config.avoid_speed_fraction
    reserve = reserve[L.twist.start :]
    return lo + shrink, hi - shrink, (reserve * (lo + shrink), reserve * (hi - shrink))


def _bounds_along(
    screen: np.ndarray, X: np.ndarray, bounded: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, ...]:
    """Every state bound the ``screen`` (K, len(bounded)) keeps along the reference ``X``, by
    sample then state: ``(sample, state index, lower, upper)``, the bounds as deviations."""
    sample, bound = np.nonzero(screen)
    x_ref = X[sample, bounded[bound]]
    return sample, bounded[bound], lo[bound] - x_ref, hi[bound] - x_ref

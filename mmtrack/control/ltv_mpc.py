"""Linear time-varying MPC with parametrized inputs and increasing stage weights.

At reference sample ``k`` the controller predicts the deviation from the
reference over ``N`` control periods with the RK4 discretization of the plant
model linearized along the reference (default: the linearization of each
reference sample is computed once, when it first enters the horizon, so a
step costs one linearization; tracking errors are small, so the reference is
an accurate expansion point) or along its own previous prediction (more
accurate far from the reference, ``N`` linearizations per step). The input
correction is ``δU = Φ θ`` with ``p`` basis functions per channel; stage costs
are scaled by ``w_i = growth^i`` with no terminal ingredient (Alamir 2018).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from mmtrack.control.base import ControlOutput
from mmtrack.control.basis import BASES, input_basis
from mmtrack.control.clearance import ClearanceRows, collision_unavoidable
from mmtrack.control.condense import SLACKS, LTVProblem, condense, predict
from mmtrack.control.governor import GOVERNOR_MARGIN, govern_joint_speeds, trusted
from mmtrack.control.linearize import linearize_along, rk4_step_jacobians
from mmtrack.control.part_target import part_target
from mmtrack.control.payload import GraspedPayload
from mmtrack.control.qp import QPSolver
from mmtrack.control.stop import controlled_stop
from mmtrack.control.tables import MPCWeights, input_map, stage_weight
from mmtrack.model.collision import Obstacle
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import reference_trajectory, state_difference
from mmtrack.model.trajectory import PHASES, Reference
from mmtrack.sim.plant import Plant, PlantConfig


@dataclass(frozen=True)
class MPCConfig:
    """LTV-MPC options (see ``configs/controllers/ltv_mpc.yaml``)."""

    horizon: int = 40
    basis: str = "linear"
    basis_size: int = 4
    laguerre_pole: float = 0.9
    knot_growth: float = 1.0
    weight_growth: float = 1.05
    linearize_about: str = "reference"
    solver: str = "daqp"
    slack_weight: float = 1e4
    slack_linear: float = 1e7
    constraint_screen: float = 0.5
    state_margin: float = 0.002
    disturbance_gain: float = 0.2
    obstacle_margin: float = 0.10
    obstacle_activation: float = 0.5
    clearance_rows_per_stage: int = 6
    stop_horizon: float = 0.3
    avoid_about_prediction: bool = False
    speed_governor: bool = True
    avoid_speed_fraction: float = 0.8
    estimate_payload: bool = True
    payload_tolerance: float = 0.1
    weights: MPCWeights = field(default_factory=MPCWeights)

    def __post_init__(self) -> None:
        if self.horizon < 1:
            raise ValueError("horizon must be at least 1")
        if self.basis not in BASES:
            raise ValueError(f"basis must be one of {', '.join(BASES)}")
        if self.basis != "identity" and not 1 <= self.basis_size <= self.horizon:
            raise ValueError(f"basis_size must be in 1..horizon ({self.horizon})")
        if self.knot_growth <= 0:
            raise ValueError("knot_growth must be positive")
        if self.weight_growth < 1.0:
            raise ValueError("weight_growth must be >= 1 (non-decreasing weights)")
        if self.linearize_about not in ("reference", "prediction"):
            raise ValueError("linearize_about must be 'reference' or 'prediction'")
        if not 0.0 <= self.constraint_screen < 1.0:
            raise ValueError("constraint_screen must be in [0, 1)")
        if not 0.0 <= self.state_margin < 0.5:
            raise ValueError("state_margin must be in [0, 0.5)")
        if not 0.0 <= self.disturbance_gain <= 1.0:
            raise ValueError("disturbance_gain must be in [0, 1]")
        if self.obstacle_margin < 0 or self.obstacle_activation <= self.obstacle_margin:
            raise ValueError("need 0 <= obstacle_margin < obstacle_activation")
        if self.clearance_rows_per_stage < 1:
            raise ValueError("clearance_rows_per_stage must be at least 1")
        if not 0.0 < self.avoid_speed_fraction <= 1.0:
            raise ValueError("avoid_speed_fraction must be in (0, 1]")
        if self.payload_tolerance <= 0:
            raise ValueError("payload_tolerance must be positive")


class LTVMPC:
    """The parametrized LTV-MPC controller.

    Parameters
    ----------
    robot
        The controller's model of the robot.
    config
        Options; ``basis = "identity"`` with ``basis_size = horizon`` is the
        ordinary (unparametrized) LTV-MPC.
    """

    def __init__(self, robot: RobotModel, config: MPCConfig | None = None) -> None:
        self.config = cfg = config or MPCConfig()
        self.robot = robot
        self.model = Plant(robot, PlantConfig(saturate=False))
        L = self.layout = self.model.layout
        self.name = "ltv_mpc" if cfg.basis != "identity" else "ltv_mpc_full"
        p = cfg.horizon if cfg.basis == "identity" else cfg.basis_size
        self.Phi = input_basis(cfg.basis, cfg.horizon, p, L.nu, cfg.laguerre_pole, cfg.knot_growth)
        self.w = cfg.weight_growth ** np.arange(cfg.horizon)
        W = cfg.weights
        self.R = np.diag([W.base_acceleration] * 2 + [W.torque] * L.n)
        self.R_rate = np.diag([W.base_acceleration_rate] * 2 + [W.torque_rate] * L.n)
        self.u_max = self.model.u_max
        self.solver = QPSolver(cfg.solver)
        lim = robot.limits
        lo = np.concatenate(([-lim.base_v, -lim.base_omega], robot.q_lower, -robot.qd_max))
        hi = np.concatenate(([lim.base_v, lim.base_omega], robot.q_upper, robot.qd_max))
        # soft state bounds, tightened by state_margin so the slack never buys a real violation
        shrink = cfg.state_margin * 0.5 * (hi - lo)
        self.x_lo, self.x_hi = lo + shrink, hi - shrink
        self.bounded = np.r_[3, 4, np.arange(5, L.nx)]  # v, ω, q, q̇
        # while avoiding, the prediction is least reliable: keep a braking reserve on q̇
        reserve = np.ones(L.nx)
        reserve[L.qd] = cfg.avoid_speed_fraction
        self.avoiding_bounds = reserve[self.bounded] * self.x_lo, reserve[self.bounded] * self.x_hi
        self.measured = True  # step() receives measured states (see observe)

    # -- preparation -------------------------------------------------------
    def reset(self, reference: Reference) -> None:
        self.reference = reference
        self.model.set_payload(0.0)
        self.dt = reference.dt
        X, U = reference_trajectory(reference)
        N = self.config.horizon
        # beyond the end the reference holds its last sample (at rest)
        hold = np.repeat(X[-1:], N + 1, axis=0)
        hold[:, self.layout.twist] = 0.0
        hold[:, self.layout.qd] = 0.0
        self.X = np.vstack((X, hold))
        self.U = np.vstack((U, np.repeat(U[-1:], N + 1, axis=0)))
        in_window = np.zeros(len(self.X), dtype=bool)
        phases = np.concatenate((reference.phase, np.repeat(reference.phase[-1:], N + 1)))
        in_window[np.isin(phases, [PHASES.index("grasp"), PHASES.index("place")])] = True
        self.in_window = in_window
        # linearizations along the reference, filled when a sample first enters the horizon
        L = self.layout
        self._A = np.empty((len(self.X) - 1, L.nx, L.nx))
        self._B = np.empty((len(self.X) - 1, L.nx, L.nu))
        self._r = np.empty((len(self.X) - 1, L.nx))
        self._linearized = np.zeros(len(self.X) - 1, dtype=bool)
        # tables of the reference (cheap: one Jacobian and one CRBA per sample)
        W = self.config.weights
        self.Q = np.array(
            [stage_weight(self.robot, L, x, W, w) for x, w in zip(self.X, in_window, strict=True)]
        )
        self._target: np.ndarray | None = None
        # offset-free tracking: a constant additive disturbance on the base pose and the
        # joint velocities, estimated from the one-step prediction error
        self._disturbance = np.zeros(L.nx)
        self._observed = np.zeros(L.nx, dtype=bool)
        self._observed[[0, 1, 2]] = True
        self._observed[L.qd] = True
        self._x_predicted: np.ndarray | None = None
        self._last: tuple[float, np.ndarray] | None = None  # time and state last observed
        grasp, place = reference.grasp_window, reference.place_window
        self.payload = GraspedPayload(
            self.robot,
            self.dt,
            (grasp[1] if grasp else np.inf, place[1] if place else np.inf),
            self.config.payload_tolerance,
        )
        self.t = np.concatenate(
            (
                reference.t,
                reference.t[-1] + self.dt * np.arange(1, len(self.X) - len(reference.t) + 1),
            )
        )
        self.clearance = ClearanceRows(
            self.robot, self.X, self.t, self.config.obstacle_margin, self.config.obstacle_activation
        )
        self._dX = np.zeros((self.config.horizon, L.nx))  # last predicted deviations
        self.stopped_at: float | None = None
        self._hold: np.ndarray | None = None  # posture held after a controlled stop
        self.S = np.array([input_map(self.robot, L, x) for x in self.X])
        self._dU = np.zeros((N, self.layout.nu))
        self.screen = self._used(self.X[:, self.bounded])

    def _used(self, x: np.ndarray) -> np.ndarray:
        """Whether bounded states ``x`` (…, k) use enough of their range to be constrained."""
        mid, half = 0.5 * (self.x_hi + self.x_lo), 0.5 * (self.x_hi - self.x_lo)
        return np.abs(x - mid) >= self.config.constraint_screen * half

    def _linearize(self, j: int) -> None:
        x_next, self._A[j], self._B[j] = rk4_step_jacobians(
            self.model, self.X[j], self.U[j], self.dt
        )
        self._r[j] = state_difference(x_next, self.X[j + 1])
        self._linearized[j] = True

    def set_part_offset(
        self, offset: np.ndarray, yaw: float, t_perceived: float, window: tuple[float, float]
    ) -> None:
        """The part is ``offset`` [m] / ``yaw`` [rad] from where the plan said, perceived at
        ``t_perceived`` [s]: the EE target moves to it through the grasp ``window``
        (:func:`mmtrack.control.part_target.part_target`)."""
        self._target = part_target(self.robot, self.X, self.t, offset, yaw, t_perceived, window)

    def add_obstacle(self, obstacle: Obstacle) -> None:
        """From now on the controller keeps its collision spheres clear of ``obstacle``."""
        self.clearance.add(obstacle)

    @property
    def obstacles(self) -> list[Obstacle]:
        return self.clearance.obstacles

    def _stop(self, x: np.ndarray) -> ControlOutput:
        """Controlled stop, holding the posture the arm had when it began."""
        if self._hold is None:
            self._hold = x[self.layout.q].copy()
        return controlled_stop(self.model, self.robot, x, self._hold, self.dt)

    def set_payload(self, mass: float, radius: float) -> None:
        """The controller's model carries (or drops) a known payload from now on."""
        rotational = 0.4 * mass * radius**2
        self.payload.tell(mass, rotational)
        self._carry(mass, rotational)

    def _carry(self, mass: float, rotational: float) -> None:
        """The model's payload changes: the linearizations along the reference are stale.
        (The disturbance estimate is kept: resetting it tracked worse under model mismatch.)"""
        self.model.set_payload_inertia(mass, rotational)
        self._linearized[:] = False

    def observe(self, k: int, x: np.ndarray, u_prev: np.ndarray) -> None:
        """The *measured* state at sample ``k`` after ``u_prev`` was applied over the last
        period: folded into the payload estimate (while holding a part it was not told of).
        :meth:`step` calls it itself unless a wrapper feeds it predicted states
        (``measured = False``, :class:`mmtrack.control.delay.DelayCompensated`): an
        estimate fed by its own model's predictions chases itself."""
        t = float(self.t[min(k, len(self.t) - 1)])
        if self.config.estimate_payload and self._last is not None:
            carry = self.payload.observe(t, self._last[1], u_prev, x, self._last[0])
            if carry is not None:
                self._carry(*carry)
        self._last = (t, x)

    def _horizon_model(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cfg = self.config
        about_prediction = cfg.linearize_about == "prediction" or (
            bool(self.obstacles) and cfg.avoid_about_prediction
        )
        if about_prediction:
            # while avoiding, the robot leaves the reference: expand about the prediction
            try:
                with np.errstate(all="ignore"):
                    A, B, r = linearize_along(
                        self.model,
                        self.X[k : k + cfg.horizon + 1],
                        self.U[k : k + cfg.horizon],
                        self._dx0,
                        np.vstack((self._dU[1:], self._dU[-1:])),  # the last plan, one stage on
                        self.dt,
                    )
            except np.linalg.LinAlgError:  # the rollout left the model's domain
                A = np.full(1, np.nan)
            if np.isfinite(A).all() and np.isfinite(B).all() and np.isfinite(r).all():
                return A, B, r
            # the predicted rollout diverged: fall back to the reference
        N = cfg.horizon
        for j in np.flatnonzero(~self._linearized[k : k + N]) + k:
            self._linearize(int(j))
        return self._A[k : k + N], self._B[k : k + N], self._r[k : k + N]

    def _update_disturbance(self, x: np.ndarray) -> None:
        """Offset-free tracking: integrate the one-step prediction error of the observed states."""
        gain = self.config.disturbance_gain
        if self._x_predicted is not None and gain > 0:
            innovation = state_difference(x, self._x_predicted)
            self._disturbance[self._observed] += gain * innovation[self._observed]

    def _collision_unavoidable(
        self,
        rows: np.ndarray | None,
        coeff: np.ndarray | None,
        lower: np.ndarray | None,
        dX: np.ndarray,
    ) -> bool:
        """:func:`collision_unavoidable` within this controller's stop horizon."""
        soon = max(1, round(self.config.stop_horizon / self.dt))
        return collision_unavoidable(rows, coeff, lower, dX, self.config.obstacle_margin, soon)

    # -- the step ----------------------------------------------------------
    def step(self, k: int, x: np.ndarray, u_prev: np.ndarray) -> ControlOutput:
        cfg, L = self.config, self.layout
        N = cfg.horizon
        k = min(k, len(self.reference.t) - 1)
        if self.stopped_at is not None:
            return self._stop(x)
        self._dx0 = dx0 = state_difference(x, self.X[k])
        self._update_disturbance(x)
        if self.measured:
            self.observe(k, x, u_prev)
        if self.payload.opens(float(self.t[k])):  # the gripper opens when this command acts
            self._carry(0.0, 0.0)
        A, B, r = self._horizon_model(k)
        r = r + self._disturbance
        Q = self.Q[k + 1 : k + N + 1]
        stages = np.arange(k + 1, k + N + 1)
        mask = self.screen[stages]
        shifted = np.vstack((self._dX[1:], self._dX[-1:]))  # last prediction, one stage on
        if self.obstacles:  # avoiding: the motion leaves the reference, screen the prediction
            mask = mask | self._used(self.X[stages][:, self.bounded] + shifted[:, self.bounded])
        rows = np.argwhere(mask)
        state_rows = np.column_stack((rows[:, 0], self.bounded[rows[:, 1]]))
        x_ref = self.X[stages][:, self.bounded][mask]
        lo, hi = self.avoiding_bounds if self.obstacles else (self.x_lo, self.x_hi)
        U = self.U[k : k + N]
        S = self.S[k : k + N]
        ntheta = self.Phi.shape[1]
        Phi = np.matmul(S, self.Phi.reshape(N, L.nu, ntheta)).reshape(-1, ntheta)
        problem = LTVProblem(
            A=A,
            B=B,
            r=r,
            Q=Q,
            R=self.R,
            R_rate=self.R_rate,
            w=self.w,
            Phi=Phi,
            dx0=dx0,
            du_prev=u_prev - self.U[max(k - 1, 0)],
            du_lb=-self.u_max - U,
            du_ub=self.u_max - U,
            state_rows=state_rows.astype(int),
            state_lb=np.broadcast_to(lo, mask.shape)[mask] - x_ref,
            state_ub=np.broadcast_to(hi, mask.shape)[mask] - x_ref,
            slack_weight=cfg.slack_weight,
            slack_linear=cfg.slack_linear,
            x_target=None if self._target is None else self._target[k + 1 : k + N + 1],
        )
        if self.obstacles:
            stage, coeff, lower = self.clearance.rows(
                k, N, shifted, per_stage=cfg.clearance_rows_per_stage
            )
            problem = dataclasses.replace(
                problem, lin_stage=stage, lin_coeff=coeff, lin_lower=lower
            )
        prediction = predict(problem)
        result = self.solver.solve(condense(problem, prediction))
        if result.ok and self._collision_unavoidable(
            problem.lin_stage,
            problem.lin_coeff,
            problem.lin_lower,
            prediction.psi + prediction.Psi @ result.z[:-SLACKS],
        ):
            # no input keeps the robot clear within the limits: stop in place
            self.stopped_at = float(self.reference.t[k])
            return self._stop(x)
        if result.ok:
            theta = result.z[:-SLACKS]
            self._dU = (Phi @ theta).reshape(N, L.nu)
            self._dX = prediction.psi + prediction.Psi @ theta
            dx1 = self._dX[0]
        else:
            self._dU = np.vstack((self._dU[1:], np.zeros((1, L.nu))))  # shifted previous plan
            dx1 = A[0] @ dx0 + B[0] @ self._dU[0] + r[0]
        u = U[0] + self._dU[0]
        if cfg.speed_governor and not trusted(self.layout, dx0, self.X[k + 1] + dx1, self.robot):
            governed, changed = govern_joint_speeds(
                self.model, x, u, self.dt, (1.0 - GOVERNOR_MARGIN) * self.robot.qd_max
            )
            if changed:  # the prediction and the plan follow the command actually sent
                dx1 = dx1 + B[0] @ (governed - u)
                self._dU[0] += governed - u
                u = governed
        self._x_predicted = self.X[k + 1] + dx1
        return ControlOutput(
            u, self.X[k + 1] + dx1, result.seconds, result.iterations, result.status, result.ok
        )

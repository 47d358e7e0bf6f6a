"""Time-optimal retiming of a plan with TOPP-RA (the only module that imports toppra).

Constraints along the path ``s`` (chord length of the plan):

* first order (bounds on ``ṡ²``): arm joint velocities, base ``v`` and ``ω``,
  wheel speeds, tool speed relative to the arm base, and the slower bounds of
  the grasp/place windows;
* second order (``a(s) s̈ + b(s) ṡ² + c(s)`` bounded): arm joint accelerations,
  base ``v̇`` and ``ω̇``, and arm torques from the whole-body inverse dynamics
  with the base motion imposed (``a = M u``, ``b = RNEA(q, u, u') − g``,
  ``c = g``).

TOPP-RA enforces them at its gridpoints only; between gridpoints the delivered
motion (constant ``s̈`` per segment) can overshoot by a few percent. The retimer
therefore samples the result at ``check_rate``, and while any limit is
exceeded it shrinks every limit by the measured overshoot and solves again.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import toppra
import toppra.algorithm
import toppra.constraint

from mmtrack.errors import InfeasibleError, InputError
from mmtrack.model.limits import (
    MotionSamples,
    WindowLimits,
    active_limits,
    peak_usage,
    usage_series,
)
from mmtrack.model.robot import RobotModel
from mmtrack.model.trajectory import PHASES, Plan, Reference
from mmtrack.plan.path import PlanPath, lateral_ratio, path_rates

logging.getLogger("toppra").setLevel(logging.ERROR)


@dataclass(frozen=True)
class RetimeConfig:
    """Retiming options.

    Attributes
    ----------
    dt : period of the delivered reference (the control period) [s]
    gridpoints : TOPP-RA gridpoints along the path
    check_rate : rate of the dense limit check of the result [Hz]
    max_iterations : solves allowed to remove overshoot between gridpoints
    lateral_tolerance : largest sideways/total base speed ratio of the spline path
    angle_weight : length one radian counts for in the chord-length parameter [m/rad]
    window : slower bounds inside the grasp and place windows
    headroom : fraction of every rate limit the reference leaves unused, so the feedback
        has authority left (a reference at 100 % of the base speed cannot make up wheel
        slip); 0 is time-optimal. Usage is still reported against the full limits.
    """

    dt: float = 0.02
    gridpoints: int = 1000
    check_rate: float = 1000.0
    max_iterations: int = 8
    lateral_tolerance: float = 0.05
    angle_weight: float = 0.05
    window: WindowLimits = field(default_factory=WindowLimits)
    headroom: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.headroom < 0.9:
            raise ValueError("headroom must be in [0, 0.9)")
        if self.dt <= 0 or self.check_rate <= 0:
            raise ValueError("dt and check_rate must be positive")
        if self.gridpoints < 10:
            raise ValueError("gridpoints must be at least 10")
        if self.angle_weight <= 0:
            raise ValueError("angle_weight must be positive")
        if self.max_iterations < 1:
            raise ValueError("max_iterations must be at least 1")


@dataclass(frozen=True)
class RetimeResult:
    """The delivered reference and what it took to get it."""

    reference: Reference
    duration_plain: float  # duration of the first TOPP-RA solve (no shrinking) [s]
    iterations: int
    check_usage: dict[str, float]  # peak usage on the check_rate resampling
    active: list[tuple[float, float, str]]  # (t_start, t_end, limit) where a limit is ≥ 98 %


class _PathAdapter(toppra.interpolator.AbstractGeometricPath):
    def __init__(self, path: PlanPath) -> None:
        self._path = path

    def __call__(self, path_positions, order=0):  # type: ignore[no-untyped-def]
        s = np.atleast_1d(path_positions)
        out = self._path(s, order)
        return out if np.ndim(path_positions) else out[0]

    @property
    def dof(self) -> int:
        return 3 + self._path.n_arm

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([0.0, self._path.length])


class _Precomputed(toppra.constraint.LinearConstraint):
    """Canonical linear constraint with coefficients computed by :class:`_Coefficients`."""

    def __init__(self, a, b, c, g, xbound) -> None:  # type: ignore[no-untyped-def]
        super().__init__()
        self.identical = True
        # enforce at both ends of each segment: far less overshoot between gridpoints
        self.discretization_type = toppra.constraint.DiscretizationType.Interpolation
        self._a, self._b, self._c, self._xbound = a, b, c, xbound
        m = a.shape[1]
        self._F = np.vstack((np.eye(m), -np.eye(m)))
        self._g = np.concatenate((g, g))

    def compute_constraint_params(self, path, gridpoints):  # type: ignore[no-untyped-def]
        # the helper returns its two bound arguments in order, and toppra expects
        # (..., ubound, xbound): pass them in that order
        return toppra.constraint.canlinear_colloc_to_interpolate(
            self._a,
            self._b,
            self._c,
            self._F,
            self._g,
            None,
            self._xbound,
            gridpoints,
            identical=True,
        )


class _Coefficients:
    """Constraint coefficients at the gridpoints, computed once per plan."""

    def __init__(
        self, robot: RobotModel, path: PlanPath, plan: Plan, s: np.ndarray, window: WindowLimits
    ) -> None:
        rates = path_rates(path, s)
        n = robot.n_arm
        rows = path.row_at(s)
        self.in_window = _window_mask(plan, rows)
        # second order: arm acceleration (n), base v_dot, omega_dot, torques (n)
        a = np.zeros((s.size, 2 * n + 2))
        b = np.zeros_like(a)
        c = np.zeros_like(a)
        a[:, :n], b[:, :n] = rates.u[:, 3:], rates.du[:, 3:]
        a[:, n], b[:, n] = rates.u[:, 0], rates.du[:, 0]
        a[:, n + 1], b[:, n + 1] = rates.u[:, 2], rates.du[:, 2]
        # torques: tau = (M u) s_ddot + (RNEA(q, u, u') - g) s_dot^2 + g
        zero = np.zeros_like(rates.u)
        gravity = robot.inverse_dynamics_batch(rates.pose, rates.q, zero, zero)[:, 3:]
        inertial = robot.inverse_dynamics_batch(rates.pose, rates.q, zero, rates.u)[:, 3:]
        coupled = robot.inverse_dynamics_batch(rates.pose, rates.q, rates.u, rates.du)[:, 3:]
        a[:, n + 2 :], b[:, n + 2 :], c[:, n + 2 :] = inertial - gravity, coupled - gravity, gravity
        # first order: the speed-limit usage of the motion at unit s-dot, from the one place
        # that knows every limit (the acceleration and torque entries are zero here)
        zeros = np.zeros_like(rates.u[:, 3:])
        unit = MotionSamples(
            v=rates.u[:, 0],
            omega=rates.u[:, 2],
            v_dot=np.zeros(s.size),
            omega_dot=np.zeros(s.size),
            qd=rates.u[:, 3:],
            tau=zeros,
            wheel_speed=np.column_stack(robot.wheel_speeds(rates.u[:, 0], rates.u[:, 2])),
            qdd=zeros,
            tool_speed=robot.tool_speeds(rates.pose, rates.q, rates.u[:, 3:]),
            in_window=self.in_window,
        )
        series = usage_series(robot.limits, robot.joint_names, unit, window)
        worst = np.max(np.vstack(list(series.values())), axis=0)
        lim = robot.limits
        self.x_max = 1.0 / np.maximum(worst, 1e-12) ** 2
        self.a, self.b, self.c = a, b, c
        self.g = np.concatenate(
            (robot.qdd_max, [lim.base_v_dot, lim.base_omega_dot], robot.tau_max)
        )
        self.names = (
            [f"joint_acceleration:{j}" for j in robot.joint_names]
            + ["base_v_dot", "base_omega_dot"]
            + [f"joint_torque:{j}" for j in robot.joint_names]
        )

        # local shrink factors, lowered where the dense check finds overshoot
        self.row_scale = np.ones_like(a)
        self.x_scale = np.ones(s.size)

    def constraint(self) -> _Precomputed:
        """The constraint with the local shrink factors applied.

        ``(a u + b x + c) / σ ≤ g`` is ``a u + b x + c ≤ σ g``; velocity bounds
        enter as ``ṡ² ≤ σ_x x_max``.
        """
        xbound = np.column_stack((np.zeros_like(self.x_max), self.x_scale * self.x_max))
        r = self.row_scale
        return _Precomputed(self.a / r, self.b / r, self.c / r, self.g, xbound)

    def shrink(self, k: np.ndarray, name: str, factor: float) -> None:
        """Lower limit ``name`` around gridpoints ``k`` by ``factor`` (< 1)."""
        near = np.unique(np.clip(np.concatenate([k - 1, k, k + 1, k + 2]), 0, self.x_max.size - 1))
        if name in self.names:
            self.row_scale[near, self.names.index(name)] *= factor
        else:
            self.x_scale[near] *= factor**2

    def diagnose(self, k: int) -> str:
        """Name the constraint that makes gridpoint ``k`` infeasible even at rest."""
        g = self.g * self.row_scale[k]
        lo, hi = -np.inf, np.inf
        for j, name in enumerate(self.names):
            a, c = self.a[k, j], self.c[k, j]
            if abs(a) < 1e-12:
                if abs(c) > g[j]:
                    return f"{name} (needs {abs(c):.1f} at rest, limit {g[j]:.1f})"
                continue
            bounds = sorted(((-g[j] - c) / a, (g[j] - c) / a))
            lo, hi = max(lo, bounds[0]), min(hi, bounds[1])
            if lo > hi:
                return f"{name} together with the other acceleration/torque limits"
        return "the acceleration and torque limits along this stretch (path too sharp)"


def _window_mask(plan: Plan, rows: np.ndarray) -> np.ndarray:
    mask = np.zeros(rows.size, dtype=bool)
    for window in (plan.grasp_window, plan.place_window):
        if window is not None:
            mask |= (rows >= window[0]) & (rows <= window[1])
    return mask


class _Timing:
    """Piecewise-constant s̈ between gridpoints: ``s(t)``, ``ṡ(t)``, ``s̈(t)``."""

    def __init__(self, s: np.ndarray, sd: np.ndarray) -> None:
        ds = np.diff(s)
        self.s, self.sd = s, sd
        self.sdd = (sd[1:] ** 2 - sd[:-1] ** 2) / (2 * ds)
        dt = 2 * ds / np.maximum(sd[1:] + sd[:-1], 1e-12)
        self.t = np.concatenate(([0.0], np.cumsum(dt)))

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.sdd.size - 1)
        tau = t - self.t[k]
        sdd = self.sdd[k]
        return self.s[k] + self.sd[k] * tau + 0.5 * sdd * tau**2, self.sd[k] + sdd * tau, sdd


def _solve(path: PlanPath, coeffs: _Coefficients, grid: np.ndarray, plan: Plan) -> _Timing:
    instance = toppra.algorithm.TOPPRA(
        [coeffs.constraint()],
        _PathAdapter(path),
        gridpoints=grid,
        parametrizer="ParametrizeConstAccel",
    )
    _sdd, sd, _, K = instance.compute_parameterization(0.0, 0.0, return_data=True)
    if sd is None:
        bad = np.flatnonzero(np.isnan(K).any(axis=1) | (K[:, 0] > K[:, 1] + 1e-9))
        k = int(bad[-1]) if bad.size else 0
        row = int(path.row_at(grid[k : k + 1])[0])
        when = f", plan time {plan.t[row]:.2f} s" if plan.t is not None else ""
        raise InfeasibleError(
            f"{plan.source}: retiming infeasible near row {row}{when} "
            f"(s = {grid[k]:.3f} of {path.length:.3f}): {coeffs.diagnose(k)}"
        )
    return _Timing(grid, np.maximum(sd, 0.0))


def sample(
    robot: RobotModel,
    path: PlanPath,
    plan: Plan,
    timing: _Timing,
    t: np.ndarray,
    window: WindowLimits,
    with_ee: bool = True,
) -> tuple[dict[str, np.ndarray], MotionSamples]:
    """Evaluate the timed motion at times ``t``: reference arrays and limit samples."""
    s, sd, sdd = timing.at(t)
    rates = path_rates(path, s)
    vel = rates.u * sd[:, None]
    acc = rates.u * sdd[:, None] + rates.du * (sd**2)[:, None]
    tau = robot.inverse_dynamics_batch(rates.pose, rates.q, vel, acc)[:, 3:]
    tool = robot.tool_speeds(rates.pose, rates.q, vel[:, 3:])
    ee = np.full((t.size, 7), np.nan)
    if with_ee:
        for k in range(t.size):
            m = robot.ee_pose(rates.pose[k], rates.q[k])
            ee[k, :3] = m.translation
            ee[k, 3:] = pin.Quaternion(m.rotation).coeffs()  # (x, y, z, w)
    rows = path.row_at(s)
    in_window = _window_mask(plan, rows)
    arrays = {
        "s": s,
        "base": rates.pose,
        "v": vel[:, 0],
        "omega": vel[:, 2],
        "v_dot": acc[:, 0],
        "omega_dot": acc[:, 2],
        "q": rates.q,
        "qd": vel[:, 3:],
        "qdd": acc[:, 3:],
        "tau": tau,
        "ee": ee,
        "gripper": plan.gripper[rows],
        "phase": np.array([PHASES.index(plan.phase[r]) for r in rows], dtype=np.int8),
    }
    wheels = np.column_stack(robot.wheel_speeds(vel[:, 0], vel[:, 2]))
    samples = MotionSamples(
        vel[:, 0],
        vel[:, 2],
        acc[:, 0],
        acc[:, 2],
        vel[:, 3:],
        tau,
        wheels,
        acc[:, 3:],
        tool,
        in_window,
    )
    return arrays, samples


def retime(robot: RobotModel, plan: Plan, cfg: RetimeConfig | None = None) -> RetimeResult:
    """Retime ``plan`` time-optimally under every limit of ``robot``.

    Raises
    ------
    InputError
        If the interpolated base path is not admissible for a unicycle.
    InfeasibleError
        If no timing satisfies the limits (names the constraint and the row).
    """
    cfg = cfg or RetimeConfig()
    path = PlanPath(plan, cfg.angle_weight)
    grid = np.linspace(0.0, path.length, cfg.gridpoints)
    rates = path_rates(path, grid)
    ratio = lateral_ratio(rates)
    if ratio.max() > cfg.lateral_tolerance:
        k = int(np.argmax(ratio))
        row = int(path.row_at(grid[k : k + 1])[0])
        raise InputError(
            f"{plan.source}: near row {row} the interpolated base path moves sideways "
            f"({100 * ratio[k]:.1f}% of its speed): heading does not follow the path tangent"
        )
    if not plan.allow_reverse and (rates.u[:, 0] < -1e-6).any():
        row = int(path.row_at(grid[np.argmax(rates.u[:, 0] < -1e-6)][None])[0])
        raise InputError(
            f"{plan.source}: near row {row} the base path reverses; allow_reverse is off"
        )
    limited = robot.derated(1.0 - cfg.headroom) if cfg.headroom else robot
    coeffs = _Coefficients(limited, path, plan, grid, cfg.window)
    timing = _solve(path, coeffs, grid, plan)
    duration_plain = timing.duration
    for iteration in range(1, cfg.max_iterations + 1):
        n_check = int(np.ceil(timing.duration * cfg.check_rate)) + 1
        t_check = np.linspace(0.0, timing.duration, n_check)
        _, checked = sample(robot, path, plan, timing, t_check, cfg.window, with_ee=False)
        series = usage_series(limited.limits, robot.joint_names, checked, cfg.window)
        usage = peak_usage(series)
        worst = max(usage.values())
        if worst <= 1.0:
            break
        if iteration == cfg.max_iterations:
            name = max(usage, key=usage.get)  # type: ignore[arg-type]
            raise InfeasibleError(
                f"{plan.source}: retimed motion still exceeds {name} by "
                f"{100 * (worst - 1):.2f}% after {iteration} solves; raise retime.gridpoints"
            )
        s_check = timing.at(t_check)[0]
        for name, values in series.items():
            over = values > 1.0
            if not over.any():
                continue
            near = np.unique(np.clip(np.searchsorted(grid, s_check[over]) - 1, 0, grid.size - 1))
            coeffs.shrink(
                near,
                name.split(":")[0] if name.startswith("window") else name,
                0.995 / float(values[over].max()),
            )
        timing = _solve(path, coeffs, grid, plan)
    n_samples = int(np.floor(timing.duration / cfg.dt + 1e-9)) + 1
    t = np.arange(n_samples) * cfg.dt
    if timing.duration - t[-1] > 1e-9:
        t = np.append(t, timing.duration)
    arrays, samples = sample(robot, path, plan, timing, t, cfg.window)
    right, left = robot.wheel_speeds(arrays["v"], arrays["omega"])

    def window_times(window: tuple[int, int] | None) -> tuple[float, float] | None:
        if window is None:
            return None
        s_lo, s_hi = path.row_s[window[0]], path.row_s[window[1]]
        return float(np.interp(s_lo, timing.s, timing.t)), float(
            np.interp(s_hi, timing.s, timing.t)
        )

    reference = Reference(
        dt=cfg.dt,
        t=t,
        wheel_speed=np.column_stack((right, left)),
        joint_names=robot.joint_names,
        grasp_window=window_times(plan.grasp_window),
        place_window=window_times(plan.place_window),
        usage=peak_usage(usage_series(robot.limits, robot.joint_names, samples, cfg.window)),
        **arrays,
    )
    if limited is not robot:  # report against the full limits
        usage = peak_usage(usage_series(robot.limits, robot.joint_names, checked, cfg.window))
    return RetimeResult(reference, duration_plain, iteration, usage, active_limits(t_check, series))

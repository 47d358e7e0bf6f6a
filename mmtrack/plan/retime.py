"""Time-optimal retiming of a plan under every limit of the robot (TOPP-RA, :mod:`.topp`).

TOPP-RA enforces them at its gridpoints only; between gridpoints the delivered
motion (constant ``s̈`` per segment) can overshoot by a few percent. The retimer
therefore samples the result at ``check_rate``, and while any limit is
exceeded it shrinks every limit by the measured overshoot and solves again.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Self

import numpy as np
import pinocchio as pin
from pydantic import Field, model_validator

from mmtrack.config import ConfigModel
from mmtrack.errors import InfeasibleError, InputError
from mmtrack.model.limits import (
    MotionSamples,
    WindowLimits,
    active_limits,
    jerk_usage,
    peak_usage,
    usage_series,
)
from mmtrack.model.robot import RobotModel
from mmtrack.model.trajectory import PHASES, Plan, Reference
from mmtrack.plan.path import PlanPath, lateral_ratio, path_rates
from mmtrack.plan.topp import Coefficients, Timing, solve, window_mask

MAX_GRIDPOINTS = 200_000  # TOPP-RA's memory and time are linear in them


class RetimeConfig(ConfigModel):
    """Retiming options.

    Attributes
    ----------
    dt : period of the delivered reference (the control period) [s]
    gridpoints : TOPP-RA gridpoints along the path, at least
    grid_step : largest gridpoint spacing [path parameter: m, plus angle_weight m per rad];
        a long path gets more gridpoints, so a limit is resolved as finely on a 600 m plan
        as on a 5 m one (1000 gridpoints on a 150 m plan are 16 cm apart)
    check_rate : rate of the dense limit check of the result [Hz]
    max_iterations : solves allowed to remove overshoot between gridpoints
    lateral_tolerance : largest sideways/total base speed ratio of the spline path
    angle_weight : length one radian counts for in the chord-length parameter [m/rad]
    window : slower bounds inside the grasp and place windows
    headroom : fraction of every rate limit the reference leaves unused, so the feedback
        has authority left (a reference at 100 % of the base speed cannot make up wheel
        slip); 0 is time-optimal. Usage is still reported against the full limits.
    settle_time : the reference holds its final state, at rest, this long [s] after the
        motion (phase ``settle``): the run ends with the robot at rest, not while it still
        catches up (the base was still at 0.08 m/s at the last sample)
    feedback_margin : fraction of the limits the controller bounds as *states*
        (:data:`FEEDBACK_LIMITS`: base speed and turn rate, joint and tool speeds) the
        reference leaves to the feedback on top of ``headroom``. A reference riding such a
        limit leaves the controller no room to make up an error along it: on a long plan
        the base then falls behind for good, and the tool overshoots its speed limit.
    """

    dt: float = 0.02
    gridpoints: int = 1000
    grid_step: float = 0.01
    check_rate: float = 1000.0
    max_iterations: int = 8
    lateral_tolerance: float = 0.05
    angle_weight: float = 0.05
    window: WindowLimits = Field(default_factory=WindowLimits)
    headroom: float = 0.0
    feedback_margin: float = 0.02
    settle_time: float = 1.0

    @model_validator(mode="after")
    def _check(self) -> Self:
        if not 0.0 <= self.headroom < 0.9 or not 0.0 <= self.feedback_margin < 0.5:
            raise ValueError("headroom must be in [0, 0.9) and feedback_margin in [0, 0.5)")
        if not 10 <= self.gridpoints <= MAX_GRIDPOINTS or not 1e-4 <= self.grid_step <= 10.0:
            raise ValueError(
                f"gridpoints must be in 10..{MAX_GRIDPOINTS} and grid_step in [0.0001, 10]"
            )
        if not 1e-4 <= self.dt <= 1.0 or not 0.0 < self.check_rate <= 1e5:
            raise ValueError("dt must be in [0.0001, 1] s and check_rate in (0, 100000] Hz")
        if self.angle_weight <= 0:
            raise ValueError("angle_weight must be positive")
        if not 0.0 <= self.settle_time <= 60.0:
            raise ValueError("settle_time must be in [0, 60] s")
        if not 1 <= self.max_iterations <= 100:
            raise ValueError("max_iterations must be in 1..100")
        return self


FEEDBACK_LIMITS = ("base_v", "base_omega", "joint_velocity", "tool_speed")
"""The limits the tracking controller bounds on its predicted states (the inputs it
saturates have their authority in the dynamics)."""


@dataclass(frozen=True)
class RetimeResult:
    """The delivered reference and what it took to get it."""

    reference: Reference
    duration_plain: float  # duration of the first TOPP-RA solve (no shrinking) [s]
    duration: float  # duration of the delivered motion, the settle phase excluded [s]
    iterations: int
    check_usage: dict[str, float]  # peak usage on the check_rate resampling
    active: list[tuple[float, float, str]]  # (t_start, t_end, limit) where a limit is ≥ 98 %


def sample(
    robot: RobotModel,
    path: PlanPath,
    plan: Plan,
    timing: Timing,
    t: np.ndarray,
    window: WindowLimits,
    with_ee: bool = True,
) -> tuple[dict[str, np.ndarray], MotionSamples]:
    """Evaluate the timed motion at times ``t``: reference arrays and limit samples. From the
    motion's end on (``t ≥ duration``) the robot is at rest: no speed, no acceleration."""
    s, sd, sdd = timing.at(t)
    rest = t >= timing.duration
    sd, sdd = np.where(rest, 0.0, sd), np.where(rest, 0.0, sdd)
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
    in_window = window_mask(plan, rows)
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


def _check_admissible(plan: Plan, path: PlanPath, grid: np.ndarray, cfg: RetimeConfig) -> None:
    """The interpolated base path must be a unicycle's: heading along the tangent, forwards
    unless the plan allows reversing."""
    rates = path_rates(path, grid)
    ratio = lateral_ratio(rates)
    if ratio.max() > cfg.lateral_tolerance:
        k = int(np.argmax(ratio))
        row = int(path.row_at(grid[k : k + 1])[0])
        raise InputError(
            f"{plan.where(row)}: near here the interpolated base path moves sideways "
            f"({100 * ratio[k]:.1f}% of its speed): heading does not follow the path tangent"
        )
    if not plan.allow_reverse and (rates.u[:, 0] < -1e-6).any():
        row = int(path.row_at(grid[np.argmax(rates.u[:, 0] < -1e-6)][None])[0])
        raise InputError(
            f"{plan.where(row)}: near here the base path reverses; allow_reverse is off"
        )


@dataclass
class _Checked:
    """The last dense check of a timing: its times, samples, usage series and peaks."""

    t: np.ndarray
    samples: MotionSamples
    series: dict[str, np.ndarray]
    usage: dict[str, float]
    iteration: int


def grid_size(length: float, cfg: RetimeConfig, plan: Plan) -> int:
    """``gridpoints``, or more for a long path: spacing at most ``grid_step``."""
    needed = max(cfg.gridpoints, int(np.ceil(length / cfg.grid_step)) + 1)
    if needed > MAX_GRIDPOINTS:
        raise InputError(
            f"{plan.source}: a path of {length:.0f} m needs {needed} gridpoints at "
            f"retime.grid_step {cfg.grid_step} (at most {MAX_GRIDPOINTS}): raise grid_step"
        )
    return needed


def _check_times(duration: float, cfg: RetimeConfig) -> np.ndarray:
    """Times [s] of the dense check: ``check_rate`` over the motion and every sample of the
    delivered reference (so what is delivered is what was checked)."""
    dense = np.linspace(0.0, duration, int(np.ceil(duration * cfg.check_rate)) + 1)
    return np.union1d(dense, np.minimum(_sample_times(duration, cfg.dt), duration))


def _sample_times(duration: float, dt: float) -> np.ndarray:
    """The reference's uniform time grid [s]: the last sample, up to one period after the
    motion ends, holds its final state (the controller and the plant step whole periods)."""
    return np.arange(int(np.ceil(duration / dt - 1e-9)) + 1) * dt


def _refine(
    robot: RobotModel,
    limited: RobotModel,
    path: PlanPath,
    plan: Plan,
    grid: np.ndarray,
    cfg: RetimeConfig,
) -> tuple[Timing, Timing, _Checked]:
    """Solve, check densely against ``limited``'s limits, shrink the limits where the motion
    overshoots, solve again. Returns the first and the final timing and the final check."""
    coeffs = Coefficients(limited, path, plan, grid, cfg.window)
    first = timing = solve(path, coeffs, grid, plan)
    for iteration in range(1, cfg.max_iterations + 1):
        t_check = _check_times(timing.duration, cfg)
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
        timing = solve(path, coeffs, grid, plan)
    return first, timing, _Checked(t_check, checked, series, usage, iteration)


def _window_times(
    path: PlanPath, timing: Timing, window: tuple[int, int] | None
) -> tuple[float, float] | None:
    """The times [s] of a window of plan rows on the retimed motion."""
    if window is None:
        return None
    s_lo, s_hi = path.row_s[window[0]], path.row_s[window[1]]
    return float(np.interp(s_lo, timing.s, timing.t)), float(np.interp(s_hi, timing.s, timing.t))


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
    grid = np.linspace(0.0, path.length, grid_size(path.length, cfg, plan))
    _check_admissible(plan, path, grid, cfg)
    limited = robot
    if cfg.headroom or cfg.feedback_margin:
        limits = robot.limits.scaled(1.0 - cfg.headroom)
        limited = robot.with_limits(limits.scaled(1.0 - cfg.feedback_margin, FEEDBACK_LIMITS))
    first, timing, check = _refine(robot, limited, path, plan, grid, cfg)
    t = _sample_times(timing.duration + cfg.settle_time, cfg.dt)
    arrays, samples = sample(robot, path, plan, timing, np.minimum(t, timing.duration), cfg.window)
    arrays["phase"][t > timing.duration] = PHASES.index("settle")  # held at rest
    right, left = robot.wheel_speeds(arrays["v"], arrays["omega"])
    base_acceleration = np.column_stack((arrays["v_dot"], arrays["omega_dot"]))
    jerk = jerk_usage(robot.limits, robot.joint_names, cfg.dt, base_acceleration, arrays["qdd"])
    reference = Reference(
        dt=cfg.dt,
        t=t,
        wheel_speed=np.column_stack((right, left)),
        joint_names=robot.joint_names,
        grasp_window=_window_times(path, timing, plan.grasp_window),
        place_window=_window_times(path, timing, plan.place_window),
        usage={
            **peak_usage(usage_series(robot.limits, robot.joint_names, samples, cfg.window)),
            **peak_usage(jerk),  # over a control period: reported, not yet enforced
        },
        **arrays,
    )
    usage = check.usage
    if limited is not robot:  # report against the full limits
        usage = peak_usage(usage_series(robot.limits, robot.joint_names, check.samples, cfg.window))
    return RetimeResult(
        reference,
        first.duration,
        timing.duration,
        check.iteration,
        usage,
        active_limits(check.t, check.series),
    )

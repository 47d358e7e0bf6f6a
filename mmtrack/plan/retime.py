"""Retiming of a plan under every limit of the robot: time-optimal (TOPP-RA, :mod:`.topp`),
then jerk-limited (:mod:`.timing`).

TOPP-RA enforces the limits at its gridpoints only; between gridpoints the delivered
motion (constant ``s̈`` per segment) can overshoot by a few percent, and its path
acceleration switches between its bounds from one gridpoint to the next (unbounded jerk).
The retimer therefore samples the result at ``check_rate`` and, while any limit is
exceeded, lowers it where it is and solves again (:mod:`.refine`); with jerk limits the
time law is smoothed over a sliding window and, where the jerk is still exceeded, the path
speed and the acceleration the jerk is the rate of are lowered there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Self

import numpy as np
from pydantic import Field, model_validator

from mmtrack.config import ConfigModel
from mmtrack.errors import InputError
from mmtrack.model.limits import WindowLimits, active_limits, jerk_usage, peak_usage, usage_series
from mmtrack.model.robot import RobotModel
from mmtrack.model.trajectory import PHASES, Plan, Reference
from mmtrack.plan.path import PlanPath, lateral_ratio, path_rates
from mmtrack.plan.refine import MAX_DURATION, refine, rescore, sample, sample_times
from mmtrack.plan.timing import SmoothedTiming, TimeLaw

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
    max_iterations : dense checks allowed to remove overshoot between gridpoints and to
        find the jerk-limiting window
    lateral_tolerance : largest sideways/total base speed ratio of the spline path
    angle_weight : length one radian counts for in the chord-length parameter [m/rad]
    window : slower bounds inside the grasp and place windows
    headroom : fraction of every rate limit the reference leaves unused, so the feedback
        has authority left (a reference at 100 % of the base speed cannot make up wheel
        slip); 0 is time-optimal. Usage is still reported against the full limits.
    settle_time : the reference holds its final state, at rest, this long [s] after the
        motion (phase ``settle``): the run ends with the robot at rest, not while it still
        catches up (the base was still at 0.08 m/s at the last sample)
    limit_jerk : respect the robot's jerk limits (``joint_jerk``, ``base_v_ddot``,
        ``base_omega_ddot``, when its file has them): the time-optimal law smoothed over a
        sliding window (:mod:`mmtrack.plan.timing`, 0.22 s with the shipped limits) and
        slowed where the path's own jerk still exceeds them (:mod:`mmtrack.plan.refine`;
        9–11 % longer on the shipped plans); false: time-optimal, the jerk only reported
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
    max_iterations: int = 12
    limit_jerk: bool = True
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
    jerk_window: float  # window of the jerk-limiting smoothing (0: none) [s]
    iterations: int  # TOPP-RA solves
    check_usage: dict[str, float]  # peak usage on the check_rate resampling, jerk included
    active: list[tuple[float, float, str]]  # (t_start, t_end, limit) where a limit is ≥ 98 %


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


def limited_robot(robot: RobotModel, cfg: RetimeConfig) -> RobotModel:
    """``robot`` with the limits a reference is retimed to: less the headroom, and less the
    feedback margin on the limits the controller bounds as states."""
    if not (cfg.headroom or cfg.feedback_margin):
        return robot
    limits = robot.limits.scaled(1.0 - cfg.headroom)
    return robot.with_limits(limits.scaled(1.0 - cfg.feedback_margin, FEEDBACK_LIMITS))


def grid_size(length: float, cfg: RetimeConfig, plan: Plan) -> int:
    """``gridpoints``, or more for a long path: spacing at most ``grid_step``."""
    needed = max(cfg.gridpoints, int(np.ceil(length / cfg.grid_step)) + 1)
    if needed > MAX_GRIDPOINTS:
        raise InputError(
            f"{plan.source}: a path of {length:.0f} m needs {needed} gridpoints at "
            f"retime.grid_step {cfg.grid_step} (at most {MAX_GRIDPOINTS}): raise grid_step"
        )
    return needed


def _window_times(
    path: PlanPath, law: TimeLaw, window: tuple[int, int] | None
) -> tuple[float, float] | None:
    """The times [s] of a window of plan rows on the retimed motion."""
    if window is None:
        return None
    return float(law.time_at(path.row_s[window[0]])), float(law.time_at(path.row_s[window[1]]))


def retime(
    robot: RobotModel, plan: Plan, cfg: RetimeConfig | None = None, longest: float = MAX_DURATION
) -> RetimeResult:
    """Retime ``plan`` time-optimally under every limit of ``robot`` (infeasible if the
    fastest motion lasts longer than ``longest`` [s]).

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
    limited = limited_robot(robot, cfg)
    first, law, check, solves = refine(robot, limited, path, plan, grid, cfg, longest)
    t = sample_times(law.duration + cfg.settle_time, cfg.dt)
    arrays, samples = sample(robot, path, plan, law, np.minimum(t, law.duration), cfg.window)
    arrays["phase"][t > law.duration] = PHASES.index("settle")  # held at rest
    right, left = robot.wheel_speeds(arrays["v"], arrays["omega"])
    base_acceleration = np.column_stack((arrays["v_dot"], arrays["omega_dot"]))
    jerk = jerk_usage(robot.limits, robot.joint_names, cfg.dt, base_acceleration, arrays["qdd"])
    reference = Reference(
        dt=cfg.dt,
        t=t,
        wheel_speed=np.column_stack((right, left)),
        joint_names=robot.joint_names,
        grasp_window=_window_times(path, law, plan.grasp_window),
        place_window=_window_times(path, law, plan.place_window),
        usage={
            **peak_usage(usage_series(robot.limits, robot.joint_names, samples, cfg.window)),
            **peak_usage(jerk),  # over a control period
        },
        **arrays,
    )
    if limited is not robot:  # report against the full limits
        check = rescore(check, robot.joint_names, robot.limits, cfg)
    return RetimeResult(
        reference,
        first.duration,
        law.duration,
        law.window if isinstance(law, SmoothedTiming) else 0.0,
        solves,
        check.peaks(),
        active_limits(check.t, check.series),
    )

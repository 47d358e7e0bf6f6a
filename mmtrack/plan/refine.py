"""The dense check of a retimed motion and the loop that refines it until every limit holds.

A time law (:mod:`.timing`) is sampled at ``check_rate`` (and at the delivered samples);
wherever a limit is exceeded it is lowered there by the overshoot and TOPP-RA solves
again; with jerk limits the law is smoothed over :func:`jerk_window`, and where the jerk is
still exceeded the path speed and the acceleration it is the rate of are lowered there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from mmtrack.errors import InfeasibleError
from mmtrack.interrupts import reraise_pending
from mmtrack.model.limits import (
    MotionSamples,
    WindowLimits,
    is_jerk_limit,
    jerk_usage,
    peak_usage,
    usage_series,
)
from mmtrack.model.robot import Limits, RobotModel
from mmtrack.model.trajectory import PHASES, Plan
from mmtrack.plan.path import PlanPath, path_rates
from mmtrack.plan.timing import SmoothedTiming, TimeLaw, Timing
from mmtrack.plan.topp import Coefficients, solve, window_mask

if TYPE_CHECKING:
    from mmtrack.plan.retime import RetimeConfig


def sample(
    robot: RobotModel,
    path: PlanPath,
    plan: Plan,
    timing: TimeLaw,
    t: np.ndarray,
    window: WindowLimits,
    with_ee: bool = True,
    with_tool: bool = True,
) -> tuple[dict[str, np.ndarray], MotionSamples]:
    """Evaluate the timed motion at times ``t``: reference arrays and limit samples. From the
    motion's end on (``t ≥ duration``) the robot is at rest: no speed, no acceleration.
    ``with_tool`` false leaves the tool speed out of the samples (a caller that knows it
    cannot have grown)."""
    s, sd, sdd = timing.at(t)
    rest = t >= timing.duration
    sd, sdd = np.where(rest, 0.0, sd), np.where(rest, 0.0, sdd)
    rates = path_rates(path, s)
    vel = rates.u * sd[:, None]
    acc = rates.u * sdd[:, None] + rates.du * (sd**2)[:, None]
    tau = robot.arm.torques(rates.q, vel, acc)
    tool = robot.arm.tool_speeds(rates.q, vel[:, 3:]) if with_tool else None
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


def check_times(duration: float, cfg: RetimeConfig) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] of the dense check: the uniform ``check_rate`` grid over the motion, and
    that grid with every sample of the delivered reference (so what is delivered is what
    was checked)."""
    dense = np.linspace(0.0, duration, int(np.ceil(duration * cfg.check_rate)) + 1)
    return dense, np.union1d(dense, np.minimum(sample_times(duration, cfg.dt), duration))


def sample_times(duration: float, dt: float) -> np.ndarray:
    """The reference's uniform time grid [s]: the last sample, up to one period after the
    motion ends, holds its final state (the controller and the plant step whole periods)."""
    return np.arange(int(np.ceil(duration / dt - 1e-9)) + 1) * dt


@dataclass
class Checked:
    """The dense check of a time law: its times, samples, usage series and peaks (the jerk
    series from the uniform 1 kHz part of the check)."""

    t: np.ndarray
    samples: MotionSamples
    series: dict[str, np.ndarray]
    jerk: dict[str, np.ndarray]
    jerk_t: np.ndarray  # the uniform times of the jerk series

    def peaks(self) -> dict[str, float]:
        return {**peak_usage(self.series), **peak_usage(self.jerk)}


def check_law(
    robot: RobotModel, limits: Limits, path: PlanPath, plan: Plan, law: TimeLaw, cfg: RetimeConfig
) -> Checked:
    """Sample ``law`` at ``check_rate`` (and at the delivered samples) against ``limits``."""
    dense, t = check_times(law.duration, cfg)
    _, samples = sample(robot, path, plan, law, t, cfg.window, with_ee=False)
    return rescore(Checked(t, samples, {}, {}, dense), robot.joint_names, limits, cfg)


def rescore(check: Checked, joints: tuple[str, ...], limits: Limits, cfg: RetimeConfig) -> Checked:
    """The usage series of ``check``'s samples against ``limits`` (no new sampling)."""
    samples, t, dense = check.samples, check.t, check.jerk_t
    series = usage_series(limits, joints, samples, cfg.window)
    jerk: dict[str, np.ndarray] = {}
    if cfg.limit_jerk and dense.size > 1 and samples.qdd is not None:
        k = np.searchsorted(t, dense)  # jerk over one control period, at every phase of it
        lag = max(1, round(cfg.dt / (dense[1] - dense[0])))
        base = np.column_stack((samples.v_dot[k], samples.omega_dot[k]))
        period = lag * (dense[1] - dense[0])
        jerk = jerk_usage(limits, joints, period, base, samples.qdd[k], lag)
    return Checked(t, samples, series, jerk, dense)


def _shrink(
    coeffs: Coefficients, grid: np.ndarray, law: TimeLaw, check: Checked, window: float
) -> bool:
    """Lower every limit the check finds exceeded around the gridpoints where it is, by the
    overshoot (and 0.5 %). Where a jerk limit is exceeded, over every gridpoint the
    smoothing window averages there, the path speed is lowered by the cube root of the
    overshoot (the path's own jerk ``q‴ ṡ³ + 3 q″ ṡ s̈`` falls with ``ṡ³``, whatever the
    smoothing; a cubic spline's ``q‴`` jumps at every plan row) and the acceleration the
    jerk is the rate of by the overshoot (a switch of it across a smaller range is gentler).
    Returns whether any limit was lowered."""
    shrunk = False
    for name, values in check.series.items():
        over = values > 1.0
        if over.any():
            s = law.at(check.t[over])[0]
            near = np.unique(np.clip(np.searchsorted(grid, s) - 1, 0, grid.size - 1))
            limit = name.split(":")[0] if name.startswith("window") else name
            coeffs.shrink(near, limit, 0.995 / float(values[over].max()))
            shrunk = True
    for name, values in check.jerk.items():
        over = values > 1.0
        if over.any():
            near = _covered(grid, law, check.jerk_t[over], window)
            factor = 0.99 / float(values[over].max())
            coeffs.shrink(near, "path_speed", factor ** (1 / 3))  # not a row: the speed bound
            kind, _, joint = name.partition(":")
            coeffs.shrink(near, JERK_OF[kind] + (f":{joint}" if joint else ""), factor)
            shrunk = True
    return shrunk


MAX_DURATION = 3600.0  # s, the longest retimed motion (checked at 1 kHz: 3.6 M samples)
JERK_OF = {
    "joint_jerk": "joint_acceleration",
    "base_v_ddot": "base_v_dot",
    "base_omega_ddot": "base_omega_dot",
}
"""The acceleration each jerk limit is the rate of (jerk names keep the joint suffix)."""


def _covered(grid: np.ndarray, law: TimeLaw, t: np.ndarray, window: float) -> np.ndarray:
    """The gridpoints the law passes within ``window`` [s] of the times ``t``."""
    lo = np.clip(np.searchsorted(grid, law.at(t - window)[0]) - 1, 0, grid.size)
    hi = np.clip(np.searchsorted(grid, law.at(t + window)[0]) + 1, 0, grid.size)
    mark = np.zeros(grid.size + 1, dtype=int)
    np.add.at(mark, lo, 1)
    np.add.at(mark, hi, -1)
    return np.flatnonzero(np.cumsum(mark)[:-1] > 0)


def jerk_window(limits: Limits, margin: float = 0.1) -> float:
    """The smoothing window [s] that bounds the jerk of a path-acceleration switch across the
    whole acceleration range, ``2 a_max / j_max`` of the slowest channel, widened by
    ``margin`` so that the path's own jerk has room; 0 for a robot without jerk limits."""
    pairs = [
        (limits.base_v_dot, limits.base_v_ddot),
        (limits.base_omega_dot, limits.base_omega_ddot),
    ]
    if limits.joint_jerk is not None:
        pairs += list(zip(limits.joint_acceleration, limits.joint_jerk, strict=True))
    swings = [2.0 * a / j for a, j in pairs if j is not None]
    return (1.0 + margin) * max(swings, default=0.0)


def _within(timing: Timing, longest: float, plan: Plan) -> Timing:
    """``timing``, if it lasts ``longest`` [s] at most (a check at the check rate takes
    duration × rate samples); else :class:`InfeasibleError`."""
    if timing.duration > longest:
        why = ": a limit of the robot is far too small for it" if longest == MAX_DURATION else ""
        raise InfeasibleError(
            f"{plan.source}: the fastest motion within the limits lasts "
            f"{timing.duration:.3g} s (more than {longest:g} s){why}"
        )
    return timing


def refine(
    robot: RobotModel,
    limited: RobotModel,
    path: PlanPath,
    plan: Plan,
    grid: np.ndarray,
    cfg: RetimeConfig,
    longest: float = MAX_DURATION,
) -> tuple[Timing, TimeLaw, Checked, int]:
    """Solve, smooth the law over the jerk window (with jerk limits), check it densely against
    ``limited``'s limits, lower them where the motion exceeds them (:func:`_shrink`), solve
    again, until none is exceeded. Returns the first solve, the final law, its check and
    the number of solves. A solve longer than ``longest`` [s] is infeasible."""
    coeffs = Coefficients(limited, path, plan, grid, cfg.window)
    first = plain = _within(solve(path, coeffs, grid, plan), longest, plan)
    window = jerk_window(limited.limits) if cfg.limit_jerk else 0.0
    law: TimeLaw = SmoothedTiming(plain, window) if window else plain
    solves = 1
    for iteration in range(1, cfg.max_iterations + 1):
        reraise_pending()  # a signal a foreign call (TOPP-RA's) took in without raising
        check = check_law(robot, limited.limits, path, plan, law, cfg)
        usage = check.peaks()
        worst = max(usage.values())
        if worst <= 1.0:
            return first, law, check, solves
        if iteration == cfg.max_iterations:
            break
        if _shrink(coeffs, grid, law, check, window):
            plain, solves = _within(solve(path, coeffs, grid, plan), longest, plan), solves + 1
        law = SmoothedTiming(plain, window) if window else plain
    name = max(usage, key=usage.get)  # type: ignore[arg-type]
    raise InfeasibleError(
        f"{plan.source}: retimed motion still exceeds {name} by {100 * (worst - 1):.2f}% "
        f"after {cfg.max_iterations} checks; raise retime.gridpoints"
        + (" or set retime.limit_jerk false" if is_jerk_limit(name) else "")
    )

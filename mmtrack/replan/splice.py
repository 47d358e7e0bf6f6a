"""The replanned span of a reference: deformed rows, the arm re-solved, retimed, spliced in.

The span is the old reference's samples ``start … stop − 1`` (``start`` the splice, where
the robot will be when the new reference takes over). Its base poses are moved by the
detour (:func:`mmtrack.replan.detour.deform`); inside the grasp and place windows the arm
is re-solved (:func:`mmtrack.plan.ik.solve_ik`) so the tool stays where the plan put it,
blending back to the plan's joints over ``hold_blend`` around them (elsewhere the arm keeps
its joints: the carried part moves with the base). The rows become a plan, its path a
:class:`mmtrack.plan.path.PlanPath`, its time law the old one slowed down (:mod:`.warp`,
searched by :mod:`.pace`) and checked densely against every limit (:class:`SpanMotion`);
the rest of the old reference follows, shifted by the whole periods lost (:func:`spliced`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mmtrack.errors import InputError
from mmtrack.model.robot import RobotModel
from mmtrack.model.trajectory import PHASES, Plan, Reference
from mmtrack.plan.ik import solve_ik
from mmtrack.plan.path import PlanPath, lateral_ratio, path_rates
from mmtrack.plan.refine import Checked, rescore, sample
from mmtrack.plan.retime import RetimeConfig
from mmtrack.plan.timing import TimeLaw
from mmtrack.replan.context import MIN_SPEED
from mmtrack.replan.detour import Offset, smoothstep
from mmtrack.replan.warp import Slowdown, WarpedLaw, rate_slopes

PAD = 10  # old samples on each side of the span the splines run through (no end effects)
# the span's law is a C² spline of the old law's 50 Hz samples: where the old law rides a
# limit (time-optimal), the spline's accelerations differ from it by up to ~1 %
TOLERANCE = 1.02


class Unreachable(Exception):
    """The tool's task cannot be kept along the detour (the part out of reach)."""


class Blocked(Exception):
    """No way past the obstacle within the limits: the reason is the message."""


@dataclass(frozen=True)
class Detour:
    """A replanned reference: the old samples ``span`` replanned (it takes over at
    ``span.start``), the time it loses against the old one [s], the largest fraction of the
    plan's speed it gives up (1: it stops), the lateral offset (None: the path kept, the
    robot gives way), the sample of the new reference from which it is the old one shifted
    (``rejoin``) and the compute budget [s] of the replan beyond its latency (a stop:
    until the robot is at rest)."""

    reference: Reference
    time_lost: float
    speed_lost: float
    span: Span
    rejoin: int
    offset: Offset | None = None
    budget: float = 0.0


def span_motion(
    robot: RobotModel,
    limited: RobotModel,
    reference: Reference,
    span: Span,
    base: np.ndarray,
    q: np.ndarray,
    cfg: RetimeConfig,
) -> SpanMotion:
    """The span's motion along the base poses ``base`` and joints ``q`` of its rows."""
    plan = rows_plan(reference, span.rows, base, q)
    if not (np.diff(plan.base[:, :2], axis=0) ** 2).sum(axis=1).min() > 0.0:
        raise Blocked("the base pauses inside the replanned span")
    motion = SpanMotion(robot, limited, reference, span, plan, cfg)
    if not motion.admissible():
        raise Blocked("the deformed path is not a unicycle's")
    return motion


def finish(
    motion: SpanMotion,
    reference: Reference,
    span: Span,
    timed: tuple[Slowdown, Checked],
    offset: Offset | None = None,
) -> Detour:
    """The detour of ``motion`` timed by ``timed`` (its slowdown and dense check), spliced
    into ``reference`` with its usage against the robot's full limits."""
    slowdown, check = timed
    robot, cfg = motion.robot, motion.cfg
    usage = rescore(check, robot.joint_names, robot.limits, cfg).peaks()
    arrays = motion.arrays(reference, span, slowdown)
    new = spliced(reference, span, arrays, slowdown, usage)
    rejoin = min(len(new.t), span.stop + round(slowdown.lost / reference.dt))
    return Detour(new, slowdown.lost, slowdown.alpha, span, rejoin, offset)


@dataclass(frozen=True)
class Span:
    """Old samples ``start … stop − 1`` replanned; the splines run through the samples
    ``rows_start … rows_stop − 1`` (a few more on both sides: no end effects where the
    reference is delivered)."""

    start: int
    stop: int
    rows_start: int
    rows_stop: int

    @property
    def rows(self) -> np.ndarray:
        return np.arange(self.rows_start, self.rows_stop)


def hold_weight(t: np.ndarray, reference: Reference, blend: float) -> np.ndarray:
    """1 inside the grasp and place windows, falling smoothly to 0 ``blend`` [s] away."""
    weight = np.zeros_like(t)
    for window in (reference.grasp_window, reference.place_window):
        if window is not None:
            gap = np.maximum(np.maximum(window[0] - t, t - window[1]), 0.0)
            weight = np.maximum(weight, smoothstep(1.0 - gap / blend)[0])
    return weight


def hold_tool(
    robot: RobotModel, reference: Reference, rows: np.ndarray, base: np.ndarray, blend: float
) -> np.ndarray:
    """Arm joints (len(rows), n) along the moved ``base``: the plan's, re-solved where the
    tool must stay put. Raises :class:`Unreachable`."""
    planned_q = reference.q[rows]
    q = planned_q.copy()
    weight = hold_weight(reference.t[rows], reference, blend)
    for i in np.flatnonzero(weight > 0.0):
        kept = robot.ee_pose(base[i], q[i])  # the tool if the arm kept its joints
        planned = pin.XYZQUATToSE3(reference.ee[rows[i]])
        target = kept * pin.exp6(weight[i] * pin.log6(kept.actInv(planned)))
        # from the last row's solution, moved as the plan's joints move (one branch)
        seed = q[i - 1] + planned_q[i] - planned_q[i - 1] if i and weight[i - 1] > 0 else q[i]
        try:
            q[i] = solve_ik(robot, base[i], target, seed, tol=1e-7)
        except InputError as exc:
            raise Unreachable(str(exc)) from exc
    return q


def _rows_in(window: tuple[float, float] | None, t: np.ndarray) -> tuple[int, int] | None:
    if window is None:
        return None
    inside = np.flatnonzero((t >= window[0] - 1e-9) & (t <= window[1] + 1e-9))
    return (int(inside[0]), int(inside[-1])) if inside.size else None


def rows_plan(reference: Reference, rows: np.ndarray, base: np.ndarray, q: np.ndarray) -> Plan:
    """The samples ``rows`` of ``reference`` with base poses ``base`` and joints ``q`` as a
    plan (windows as row ranges)."""
    t = reference.t[rows]
    return Plan(
        base=base,
        q=q,
        gripper=reference.gripper[rows],
        joint_names=reference.joint_names,
        phase=tuple(PHASES[int(p)] for p in reference.phase[rows]),
        grasp_window=_rows_in(reference.grasp_window, t),
        place_window=_rows_in(reference.place_window, t),
        source="replan",
    )


class SpanMotion:
    """The span's path and its check against ``limits`` (a robot with the retimer's margins)."""

    def __init__(
        self,
        robot: RobotModel,
        limited: RobotModel,
        reference: Reference,
        span: Span,
        plan: Plan,
        cfg: RetimeConfig,
    ) -> None:
        self.robot, self.limited, self.cfg, self.plan = robot, limited, cfg, plan
        self.path = PlanPath(plan, cfg.angle_weight)
        self.old_t = reference.t[span.rows] - reference.t[span.start]
        self.reference, self.span = reference, span
        # the joints as planned: the slowed law's tool speed is ẇ ≤ 1 times the plan's,
        # within its limit already (the per-sample Jacobians are most of a check's time)
        self.arm_moved = not np.array_equal(plan.q, reference.q[span.rows])
        self.samples = span.stop - span.start
        self.dt = reference.dt

    def admissible(self) -> bool:
        """Heading along the path's tangent (a unicycle's path), forwards."""
        grid = np.linspace(0.0, self.path.length, 4 * len(self.plan.base))
        rates = path_rates(self.path, grid)
        return bool(lateral_ratio(rates).max() <= self.cfg.lateral_tolerance) and bool(
            (rates.u[:, 0] >= -1e-6).all()
        )

    def slope(self, w: np.ndarray, braking: float, unslowed: Checked | None = None) -> np.ndarray:
        """How fast [1/s] the rate may change at old times ``w`` [s]
        (:func:`mmtrack.replan.warp.rate_slopes`): the base braking with ``braking`` [m/s²]
        at most and every other rate with the same share of its limit, from the span's
        ``unslowed`` check (its times are the old ones), else from the old reference."""
        lim = self.robot.limits
        if unslowed is not None:
            t, m = unslowed.t, unslowed.samples
            assert m.qdd is not None
            motion = (m.v, m.omega, m.qd), (m.v_dot, m.omega_dot, m.qdd)
        else:
            t, ref, rows = self.old_t, self.reference, self.span.rows
            motion = (
                (ref.v[rows], ref.omega[rows], ref.qd[rows]),
                (ref.v_dot[rows], ref.omega_dot[rows], ref.qdd[rows]),
            )
        (v, omega, qd), (v_dot, omega_dot, qdd) = motion
        channels = [
            (v, v_dot, (lim.base_v, lim.base_v_dot, lim.base_v_ddot), MIN_SPEED),
            (omega, omega_dot, (lim.base_omega, lim.base_omega_dot, lim.base_omega_ddot), 1e-3),
        ]
        jerk = lim.joint_jerk or (None,) * len(lim.joint_acceleration)
        for j, bounds in enumerate(zip(lim.joint_velocity, lim.joint_acceleration, jerk)):
            channels.append((qd[:, j], qdd[:, j], bounds, 1e-3))
        return rate_slopes(w, t, channels, braking / lim.base_v_dot)

    def law(self, slowdown: Slowdown) -> WarpedLaw:
        return WarpedLaw(self.old_t, self.path.row_s, slowdown)

    def delivered(self, slowdown: Slowdown) -> np.ndarray:
        """The new reference's sample times on the span [s from the splice]."""
        lost = round(slowdown.lost / self.dt)
        return np.arange(self.samples + lost) * self.dt

    def check(self, slowdown: Slowdown, rate: float) -> Checked:
        return self.check_law(self.law(slowdown), self.delivered(slowdown), rate)

    def check_law(self, law: TimeLaw, delivered: np.ndarray, rate: float) -> Checked:
        """The dense check at ``rate`` [Hz] of the span driven by ``law``, delivered at
        times ``delivered`` [s from the splice]."""
        end = float(delivered[-1])
        dense = np.arange(int(end * rate) + 1) / rate
        t = np.union1d(dense, delivered)
        robot, window = self.robot, self.cfg.window
        _, samples = sample(robot, self.path, self.plan, law, t, window, False, self.arm_moved)
        checked = Checked(t, samples, {}, {}, dense)
        return rescore(checked, self.robot.joint_names, self.limited.limits, self.cfg)

    def feasible(self, slowdown: Slowdown, rate: float) -> bool:
        return self.checked(slowdown, rate) is not None

    def checked(self, slowdown: Slowdown, rate: float) -> Checked | None:
        """The dense check at ``rate`` [Hz] if every limit holds on it, else None."""
        check = self.check(slowdown, rate)
        return check if max(check.peaks().values()) <= TOLERANCE else None

    def arrays(self, reference: Reference, span: Span, slowdown: Slowdown) -> dict[str, np.ndarray]:
        """The new reference's fields on the span."""
        t = self.delivered(slowdown)
        return self.law_arrays(self.law(slowdown), t, slowdown(t)[0])

    def law_arrays(self, law: TimeLaw, t: np.ndarray, old_t: np.ndarray) -> dict[str, np.ndarray]:
        """The new reference's fields at times ``t`` [s from the splice] driven by ``law``,
        at old times ``old_t`` [s from the splice] (for the plan's path parameter)."""
        arrays, _ = sample(self.robot, self.path, self.plan, law, t, self.cfg.window)
        right, left = self.robot.wheel_speeds(arrays["v"], arrays["omega"])
        arrays["wheel_speed"] = np.column_stack((right, left))
        ref = self.reference
        arrays["s"] = np.interp(old_t + ref.t[self.span.start], ref.t, ref.s)
        return arrays


def spliced(
    reference: Reference,
    span: Span,
    arrays: dict[str, np.ndarray],
    slowdown: Slowdown,
    usage: dict[str, float],
) -> Reference:
    """``reference`` with its span replaced by ``arrays`` and the rest shifted."""
    a, b = span.start, span.stop
    lost = len(arrays["s"]) - (b - a)
    fields = {
        name: np.concatenate(
            (getattr(reference, name)[:a], arrays[name], getattr(reference, name)[b:])
        )
        for name in arrays
    }

    def moved(window: tuple[float, float] | None) -> tuple[float, float] | None:
        if window is None:
            return None
        t0 = float(reference.t[a])
        return tuple(  # type: ignore[return-value]
            float(w)
            if w < t0
            else float(w + lost * reference.dt)
            if w >= reference.t[b]
            else float(t0 + slowdown.inverse(np.array([w - t0]))[0])
            for w in window
        )

    windows = (moved(reference.grasp_window), moved(reference.place_window))
    return replaced(reference, fields, usage, windows)


def merged_usage(*usages: dict[str, float]) -> dict[str, float]:
    """The larger usage per limit of ``usages``."""
    out: dict[str, float] = {}
    for usage in usages:
        for name, value in usage.items():
            out[name] = max(out.get(name, 0.0), value)
    return out


def replaced(
    reference: Reference,
    fields: dict[str, np.ndarray],
    usage: dict[str, float],
    windows: tuple[tuple[float, float] | None, tuple[float, float] | None],
) -> Reference:
    """``reference`` with the arrays ``fields`` (its times continued at its period), its
    usage merged with ``usage`` (the larger per limit) and the (grasp, place) ``windows``."""
    merged = merged_usage(reference.usage, usage)
    t = reference.t[0] + np.arange(len(fields["s"])) * reference.dt
    out = dataclasses.replace(
        reference, t=t, usage=merged, grasp_window=windows[0], place_window=windows[1]
    )
    return dataclasses.replace(out, **fields)  # type: ignore[arg-type]

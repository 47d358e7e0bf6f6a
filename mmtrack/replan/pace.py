"""How fast the replanned span is driven: the slowdown (:mod:`.warp`) a detour needs to keep
every limit, or the one that makes the robot give way to an obstacle crossing its path.

Both search a rate profile (:func:`mmtrack.replan.warp.rate_profile`) on the coarse dense
check (``check_rate / COARSE``), round the time lost up to whole control periods and
confirm the result on the full-rate check.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from mmtrack.plan.refine import Checked
from mmtrack.replan.splice import SpanMotion
from mmtrack.replan.warp import Slowdown, rate_caps, rate_profile

BISECTION_STEPS = 6  # safety factors resolved to 0.7 / 2^6
COARSE = 10  # the searches check at check_rate / COARSE; the result at the full rate
PROFILE_STEP = 0.01  # s, the grid of the rate profile
WINDOW = 0.1  # s, the rate profile's smoothing boxes (a sliding minimum of three first)
C_MIN = 0.3  # the smallest safety factor on the caps tried
BACK_OFF, RETRIES = 0.85, 3  # the factor found, then smaller ones, on the full-rate check


def _grid(horizon: float) -> np.ndarray:
    return np.arange(int(horizon / PROFILE_STEP) + 1) * PROFILE_STEP


def within_limits(
    motion: SpanMotion, horizon: float, braking: float, max_slowdown: float
) -> tuple[Slowdown, Checked] | None:
    """The slowdown over the old times ``0 … horizon`` [s] that keeps every limit: the
    rate under the caps of the unslowed detour's check (:func:`rate_caps`), scaled by the
    largest safety factor that passes, the base braking and speeding up with ``braking``
    [m/s²] at most, never below ``1 − max_slowdown``; with its full-rate check. None if
    none passes."""
    unslowed = Slowdown.none(horizon)
    first = motion.check(unslowed, motion.cfg.check_rate)
    if max(first.peaks().values()) <= 1.0:
        return unslowed, first
    dense = first.jerk_t
    cap = np.minimum(rate_caps(first.t, first.series, dense), rate_caps(dense, first.jerk, dense))
    w = _grid(horizon)
    cap = np.minimum.reduceat(cap, np.searchsorted(dense, w).clip(0, dense.size - 1))
    floor, slope = 1.0 - max_slowdown, motion.slope(w, braking, first)

    def profile(c: float) -> Slowdown:
        return Slowdown(w, rate_profile(w, np.maximum(c * cap, floor), slope, WINDOW))

    coarse = motion.cfg.check_rate / COARSE
    low = 1.0
    if not motion.feasible(profile(1.0), coarse):
        if not motion.feasible(profile(C_MIN), coarse):
            return None
        low, high = C_MIN, 1.0  # the largest safety factor that passes
        for _ in range(BISECTION_STEPS):
            mid = 0.5 * (low + high)
            low, high = (mid, high) if motion.feasible(profile(mid), coarse) else (low, mid)
    # a factor just passing the coarse check may fail between its samples: back off
    for c in low * BACK_OFF ** np.arange(RETRIES):
        timed = whole_periods(motion, profile(float(c)))
        if timed is not None:
            return timed
    return None


def giving_way(
    motion: SpanMotion,
    horizon: float,
    until: float,
    passes: Callable[[Slowdown], bool],
    braking: float,
    max_slowdown: float,
) -> tuple[Slowdown, Checked] | None:
    """The least slowdown after which ``passes`` (a crossing obstacle is clear) and every
    limit holds: slowed over the old times ``0 … until`` [s] (the robot approaching the
    crossing) as little as will do; if the deepest slowdown ``max_slowdown`` is not enough
    there, held on past ``until`` (creeping into the crossing) as briefly as will do, up to
    the span's ``horizon`` less the time to speed up again. None if nothing passes."""
    w = _grid(horizon)
    slope = motion.slope(w, braking)

    def profile(level: float, end: float) -> Slowdown:
        cap = np.where(w <= end, 1.0 - level, 2.0)
        return Slowdown(w, rate_profile(w, cap, slope, WINDOW))

    latest = horizon - max_slowdown / float(slope[-1]) - 3 * WINDOW
    if passes(profile(max_slowdown, until)):
        level = _least(lambda x: passes(profile(x, until)), 0.0, max_slowdown)
        best = profile(level, until)
    elif latest > until and passes(profile(max_slowdown, latest)):
        end = _least(lambda x: passes(profile(max_slowdown, x)), until, latest)
        best = profile(max_slowdown, end)
    else:
        return None
    if not motion.feasible(best, motion.cfg.check_rate / COARSE):
        return None
    return whole_periods(motion, best)


def _least(
    holds: Callable[[float], bool], low: float, high: float, steps: int = 3 * BISECTION_STEPS
) -> float:
    """The least ``x`` in ``[low, high]`` for which ``holds`` (monotone, true at ``high``);
    ``low`` itself when it holds there."""
    if holds(low):
        return low
    for _ in range(steps):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if not holds(mid) else (low, mid)
    return high


def whole_periods(motion: SpanMotion, best: Slowdown) -> tuple[Slowdown, Checked] | None:
    """``best`` with its speed loss scaled up until the time lost is whole control periods
    (the rest of the reference then shifts by whole samples), checked at the full rate."""
    for extra in range(4):
        lost = (math.ceil(best.lost / motion.dt - 1e-9) + extra) * motion.dt
        scale = _scale_losing(best, lost)
        if scale is None:
            return None
        check = motion.checked(best.scaled(scale), motion.cfg.check_rate)
        if check is not None:
            return best.scaled(scale), check
    return None


def _scale_losing(slowdown: Slowdown, lost: float) -> float | None:
    """The least factor ≥ 1 on ``slowdown``'s speed loss that loses ``lost`` [s] (the time
    lost grows with it); None if none keeps the rate positive."""
    top = 0.999 / slowdown.alpha if slowdown.alpha > 0.0 else 1.0
    if slowdown.lost_scaled(top) < lost:
        return None
    return _least(lambda x: slowdown.lost_scaled(x) >= lost, 1.0, top, 40)

"""Retiming the detour from the moving state: the plan's own time law, slowed down smoothly
where the detour needs it.

On the replanned span the reference keeps its time law as a function of the *old* time
``w``: the new path position is ``S(w(t))``, with ``S`` the path positions of the old
samples over their times (a C² spline). The old time runs at the rate ``dw/dt = r(w) ≤ 1``.
``r`` comes from the limits: the detour driven on the old time law uses each limit ``L``
with some usage ``u_L(w)``; driven ``r`` times slower, speeds scale with ``r``,
accelerations with ``r²`` and jerks with ``r³``, so ``r ≤ c · min_L u_L^(−1/order)``
(:func:`rate_caps`; ``c ≤ 1`` a safety factor the replanner lowers until the dense check
holds). The profile (:func:`rate_profile`) keeps the caps' lower envelope with a bounded
slope (the base brakes and speeds up within its acceleration limit), smoothed by three box
filters after a sliding minimum (C², never above the caps), and equals 1 with its
derivatives at both ends (where it cannot also keep the caps, the dense check says so):
the moving state at the splice (speed, acceleration, jerk) is kept, and after the span the
motion is the old one shifted by the time lost, ``∫ (1 / r − 1) dw``.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline
from scipy.ndimage import minimum_filter1d, uniform_filter1d

from mmtrack.plan.timing import inverse_table

GRID = 2000.0  # Hz, the old-time grid t(w) is integrated on
ORDERS = {
    "joint_velocity": 1,
    "base_v": 1,
    "base_omega": 1,
    "wheel_speed": 1,
    "tool_speed": 1,
    "window_base_v": 1,
    "window_joint_velocity": 1,
    "joint_acceleration": 2,
    "base_v_dot": 2,
    "base_omega_dot": 2,
    "base_v_ddot": 3,
    "base_omega_ddot": 3,
    "joint_jerk": 3,
}
"""How each limit's usage scales with the rate of the time law (joint positions do not;
torques only in part: the dense check sees to them)."""


def rate_caps(times: np.ndarray, usage: dict[str, np.ndarray], at: np.ndarray) -> np.ndarray:
    """The highest rate ``r`` (≤ 1 where a limit is exceeded) each limit allows at times
    ``at`` [s], from ``usage`` series over ``times`` (the old time law's dense check)."""
    cap = np.full(at.size, np.inf)
    for name, series in usage.items():
        order = ORDERS.get(name.split(":", 1)[0])
        if order is None or len(series) != len(times):
            continue
        allowed = np.where(series > 1e-9, np.maximum(series, 1e-9) ** (-1.0 / order), np.inf)
        cap = np.minimum(cap, np.interp(at, times, allowed))
    return cap


# a change of the rate by ṙ [1/s] adds about (3 |ẋ| + 0.75 |x| / SMOOTHING) ṙ to the jerk
# of a motion x (the profile's box filters turn a kink of slope ṙ into ẍ ≈ 0.75 ṙ / window):
# JERK_SHARE of the jerk limit at most
JERK_SHARE, SMOOTHING = 0.8, 0.1


def rate_slopes(
    w: np.ndarray,
    t: np.ndarray,
    channels: list[tuple[np.ndarray, np.ndarray, tuple[float, float, float | None], float]],
    share: float,
) -> np.ndarray:
    """How fast [1/s] the rate may change at old times ``w`` [s] for every motion of
    ``channels`` = (x, ẋ at times ``t`` on the old law, its (speed, acceleration, jerk or
    None) limits, the smallest |x| counted) to keep ``share`` of its acceleration limit and
    ``JERK_SHARE`` of its jerk limit for the rate's change (``x r ṙ`` is added to ẋ; ``x r``
    and ``ẋ r²`` are within their limits where the rate keeps them)."""
    slope = np.full(w.shape, np.inf)
    for x, x_dot, (top, accel, jerk), least in channels:
        speed = np.clip(np.abs(np.interp(w, t, x)), least, top)
        slope = np.minimum(slope, share * accel / speed)
        if jerk is not None:
            rising = np.minimum(np.abs(np.interp(w, t, x_dot)), accel)
            slope = np.minimum(slope, JERK_SHARE * jerk / (3.0 * rising + 0.75 * speed / SMOOTHING))
    return slope


def rate_profile(
    w: np.ndarray, cap: np.ndarray, slope: np.ndarray | float, window: float
) -> np.ndarray:
    """A smooth rate ``r(w)`` on the uniform grid ``w`` [s] below ``min(1, cap)`` where
    that leaves room, changing by at most ``slope`` [1/s] (per grid point or one value),
    exactly 1 with zero derivatives at both ends (the grid's first and last ``3 window``
    [s] held at 1 before the smoothing, the rate leaving and regaining 1 at ``slope``)."""
    h = w[1] - w[0]
    size = 2 * round(window / (2 * h)) + 1  # odd: the filters stay centred
    hold = 3 * size  # the sliding minimum and the boxes reach 3 size / 2 each way
    r = np.minimum(1.0, cap)
    S = np.concatenate(([0.0], np.cumsum(np.broadcast_to(slope, w.shape)[1:] * h)))  # ∫ slope
    r = S + np.minimum.accumulate(r - S)  # r[i] ≤ r[j] + (S_i − S_j), j < i
    r = -S + np.minimum.accumulate((r + S)[::-1])[::-1]  # r[i] ≤ r[j] + (S_j − S_i), j > i
    first, last = S[min(hold, w.size - 1)], S[max(w.size - 1 - hold, 0)]
    r = np.maximum(r, 1.0 - np.maximum(S - first, 0.0))  # leaves 1 after the first hold
    r = np.maximum(r, 1.0 - np.maximum(last - S, 0.0))  # and is back before the last
    r = minimum_filter1d(r, 3 * size, mode="constant", cval=1.0)
    for _ in range(3):  # three box filters of a third of the sliding minimum: C²
        r = uniform_filter1d(r, size, mode="constant", cval=1.0)
    return np.minimum(r, 1.0)


class Slowdown:
    """``w(t)`` on a span starting at ``t = w = 0``: the rate ``dw/dt`` given on the old
    times ``w`` (uniform, ``rate`` 1 at both ends); past them the old law shifted."""

    def __init__(self, w: np.ndarray, rate: np.ndarray) -> None:
        self.w, self.rate = w, rate
        self.r = CubicSpline(w, rate, bc_type="clamped")
        self.alpha = float(1.0 - rate.min())  # the most speed lost, as a fraction
        self._w = np.linspace(0.0, w[-1], max(int(w[-1] * GRID), 2) + 1)
        self._rate = self.r(self._w)  # on the integration grid
        self._t = np.concatenate(([0.0], np.cumsum(_steps(self._w, 1.0 / self._rate))))
        dtdw = 1.0 / self._rate
        self._T = CubicHermiteSpline(self._w, self._t, dtdw)  # t(w), its slope exact

    @classmethod
    def none(cls, horizon: float) -> Slowdown:
        w = np.linspace(0.0, horizon, 3)
        return cls(w, np.ones_like(w))

    def scaled(self, factor: float) -> Slowdown:
        """The same profile, its speed loss ``1 − r`` times ``factor``."""
        return Slowdown(self.w, 1.0 - factor * (1.0 - self.rate))

    @property
    def lost(self) -> float:
        """Time lost against the old law once the slowdown is over [s]."""
        return float(self._t[-1] - self._w[-1])

    def lost_scaled(self, factor: float) -> float:
        """:attr:`lost` of :meth:`scaled` ``(factor)`` without building it (the clamped
        spline is linear in its data: the scaled profile's rate is ``1 − factor (1 − r)``)."""
        rate = 1.0 - factor * (1.0 - self._rate)
        return float(np.cumsum(_steps(self._w, 1.0 / rate))[-1] - self._w[-1])

    def __call__(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``w, ẇ, ẅ`` at new times ``t`` [s]."""
        inside = t <= self._t[-1]
        w = np.where(inside, np.interp(t, self._t, self._w), t - self.lost)
        for _ in range(2):  # Newton on t(w) = t: w consistent with its rates below
            w = np.where(inside, w - (self._T(w) - t) * self.r(w), w)
        wd = np.where(inside, self.r(w), 1.0)
        return w, wd, np.where(inside, self.r(w, 1) * wd, 0.0)

    def inverse(self, w: np.ndarray) -> np.ndarray:
        """New times [s] of old times ``w``."""
        return np.where(w <= self._w[-1], np.interp(w, self._w, self._t), w + self.lost)


def _steps(w: np.ndarray, dtdw: np.ndarray) -> np.ndarray:
    """The trapezoid steps of ``∫ dt/dw dw`` over the grid ``w``."""
    return 0.5 * (dtdw[1:] + dtdw[:-1]) * np.diff(w)


class WarpedLaw:
    """The span's time law (:class:`mmtrack.plan.timing.TimeLaw`): path position
    ``S(w(t))`` from the old samples' times ``old_t`` [s, from the splice] and path
    positions ``s``."""

    def __init__(self, old_t: np.ndarray, s: np.ndarray, slowdown: Slowdown) -> None:
        self.S = CubicSpline(old_t, s)
        self.slowdown = slowdown
        self._duration = float(old_t[-1]) + slowdown.lost

    @property
    def duration(self) -> float:
        return self._duration

    def at(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w, wd, wdd = self.slowdown(t)
        S1 = self.S(w, 1)
        return self.S(w), S1 * wd, self.S(w, 2) * wd**2 + S1 * wdd

    @functools.cached_property
    def _table(self) -> tuple[np.ndarray, np.ndarray]:
        return inverse_table(self)

    def time_at(self, s: np.ndarray | float) -> np.ndarray:
        return np.asarray(np.interp(s, *self._table))

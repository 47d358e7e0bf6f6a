"""Where the detour's offset rises and falls along the base path (arc lengths from the
splice), given the offsets the obstacle needs at each sample of the conflict.

The offset is full over the samples that need all of it; each ramp is as long as the
base's turn-rate limits want (:func:`mmtrack.replan.detour.ramp_length`) or shorter where
the room is short (after the splice, before the plan's end, outside the grasp and place
windows, where the tool holds the part), and placed as close to the obstacle as the needed
offsets allow (the robot leaves its path late and rejoins it early).
"""

from __future__ import annotations

import numpy as np

from mmtrack.replan.detour import smoothstep

MIN_RAMP = 0.3  # m, the shortest ramp in or out
RAMP_LENGTHS = 8  # ramp lengths tried, from the wanted one down to MIN_RAMP


def place_ramps(
    at: np.ndarray,
    need: np.ndarray,
    size: float,
    want: tuple[float, float],
    room: tuple[float, float],
    windows: list[tuple[float, float]],
    early: bool = False,
) -> tuple[float, float, float, float] | None:
    """``(a0, a1, b0, b1)`` [m]: the offset of ``size`` [m] starts rising at ``a0``, is full
    at ``a1``, starts falling at ``b0`` and is gone at ``b1``, at least ``need`` [m] at the
    arc lengths ``at``; ramps of ``want`` = (in, out) [m] or shorter, within ``room`` =
    (first, last) [m], kept out of the ``windows`` (arc-length ranges) where that leaves
    room; ``early``: the ramp-in as early as the room allows instead. None if nothing
    fits."""
    low, high = room
    bounded_low, bounded_high = low, high
    for w0, w1 in windows:
        if w1 <= at[0]:  # a window before the obstacle: rise after it
            bounded_low = max(bounded_low, w1)
        if w0 >= at[-1]:  # one after it: rejoin before it
            bounded_high = min(bounded_high, w0)
    for lo, hi in ((bounded_low, bounded_high), (low, high)):
        rising = _rise(at, need, size, lo, want[0], early)
        falling = _fall(at, need, size, hi, want[1])
        if rising is not None and falling is not None:
            return (*rising, *falling)
    return None


def _rise(
    at: np.ndarray, need: np.ndarray, size: float, low: float, want: float, from_low: bool
) -> tuple[float, float] | None:
    """The ramp-in ``(a0, a1)``: as long as ``want`` [m] or as close to it as the offsets
    ``need``-ed at arc lengths ``at`` allow with ``a0 ≥ low``, and as late as they allow
    (``from_low``: from ``low``)."""

    def above(a1: float, length: float) -> bool:
        return bool((size * smoothstep((at - a1 + length) / length)[0] >= need - 1e-6).all())

    for length in np.geomspace(max(want, MIN_RAMP), MIN_RAMP, RAMP_LENGTHS):
        if not above(low + length, length):
            continue
        if from_low:
            return low, low + length
        early = low + length  # the earliest full point, and the latest the need allows
        late = max(float(at[int(np.argmax(need))]), early)
        if above(late, length):
            return late - length, late
        for _ in range(20):
            mid = 0.5 * (early + late)
            early, late = (mid, late) if above(mid, length) else (early, mid)
        return early - length, early
    return None


def _fall(
    at: np.ndarray, need: np.ndarray, size: float, high: float, want: float
) -> tuple[float, float] | None:
    """The ramp-out ``(b0, b1)``: as long as ``want`` or as close to it as the offsets
    allow with ``b1 ≤ high``, and as early as they allow."""

    def above(b0: float, length: float) -> bool:
        return bool((size * (1.0 - smoothstep((at - b0) / length)[0]) >= need - 1e-6).all())

    for length in np.geomspace(max(want, MIN_RAMP), MIN_RAMP, RAMP_LENGTHS):
        if not above(high - length, length):
            continue
        late = high - length  # the latest start of the fall, and the earliest the need allows
        early = min(float(at[len(need) - 1 - int(np.argmax(need[::-1]))]), late)
        if above(early, length):
            return early, early + length
        for _ in range(20):
            mid = 0.5 * (early + late)
            early, late = (early, mid) if above(mid, length) else (mid, late)
        return late, late + length
    return None

"""Where a reference runs into an obstacle, and how far sideways the robot must move to pass.

The robot's collision spheres (:func:`mmtrack.model.collision.robot_spheres`) are swept
along the reference: their centres at each sample, computed once per reference and only
where asked (:class:`SweptSpheres`). A *conflict* is a run of samples where a sphere of the
base comes within ``margin`` of an obstacle. The offset needed to pass on one side moves
every sphere rigidly along the path's normal until the margin holds over the conflict
(bisection); the replanner then checks the deformed reference itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mmtrack.model.collision import (
    Obstacle,
    RobotSpheres,
    distances,
    sphere_centres_along,
    sphere_mounts,
)
from mmtrack.model.robot import RobotModel
from mmtrack.model.trajectory import Reference

BISECTION_STEPS = 24  # offset resolved to max_offset / 2^24
CHUNK = 50  # samples a conflict is followed by at a time


class SweptSpheres:
    """The sphere centres (K, n, 3) [m] of ``reference``'s samples, computed on demand."""

    def __init__(self, robot: RobotModel, spheres: RobotSpheres, reference: Reference) -> None:
        self.robot, self.spheres, self.reference = robot, spheres, reference
        K = len(reference.t)
        self._centres = np.empty((K, len(spheres.radii), 3))
        self._done = np.zeros(K, dtype=bool)
        self._mounts = sphere_mounts(robot, spheres)

    def centres(self, first: int, stop: int) -> np.ndarray:
        """Centres of samples ``first … stop − 1``."""
        todo = first + np.flatnonzero(~self._done[first:stop])
        ref = self.reference
        if todo.size:
            self._centres[todo] = sphere_centres_along(
                self.robot, self._mounts, ref.base[todo], ref.q[todo]
            )
        self._done[todo] = True
        return self._centres[first:stop]


def sphere_clearance(
    obstacle: Obstacle, t: np.ndarray, centres: np.ndarray, radii: np.ndarray
) -> np.ndarray:
    """Signed distances [m] (K, n) of spheres ``centres`` (K, n, 3) at times ``t`` (K,)."""
    K, n = centres.shape[:2]
    d, _ = distances(obstacle, np.repeat(t, n), centres.reshape(-1, 3), np.tile(radii, K))
    return d.reshape(K, n)


@dataclass(frozen=True)
class Conflict:
    """Samples ``first … last`` of the reference where the base comes within the margin of
    ``obstacle``; ``clearance`` the least there [m]."""

    obstacle: Obstacle
    first: int
    last: int
    clearance: float


def find_conflict(
    obstacle: Obstacle,
    swept: SweptSpheres,
    base: np.ndarray,
    first: int,
    stop: int,
    margin: float,
) -> Conflict | None:
    """The first conflict of ``obstacle`` with the ``base`` spheres (mask) in samples
    ``first … stop − 1``, followed to its end even past ``stop``, and widened to where any
    sphere (the arm's too: it moves with the base) is within the margin."""
    t, radii = swept.reference.t, swept.spheres.radii
    d = sphere_clearance(obstacle, t[first:stop], swept.centres(first, stop)[:, base], radii[base])
    close = np.flatnonzero(d.min(axis=1) < margin)
    if close.size == 0:
        return None
    hit = first + int(close[0])
    every = np.ones_like(base)
    start = _follow(obstacle, swept, every, hit, -1, first, margin)
    end = _follow(
        obstacle, swept, every, _follow(obstacle, swept, base, hit, 1, 0, margin), 1, 0, margin
    )
    d = sphere_clearance(obstacle, t[start : end + 1], swept.centres(start, end + 1), radii)
    return Conflict(obstacle, start, end, float(d.min()))


def _follow(
    obstacle: Obstacle,
    swept: SweptSpheres,
    mask: np.ndarray,
    k: int,
    step: int,
    floor: int,
    margin: float,
) -> int:
    """The last sample from ``k`` on in direction ``step`` (±1, not before ``floor``) up to
    which the ``mask`` spheres stay within ``margin`` of ``obstacle`` (in chunks)."""
    t, radii = swept.reference.t, swept.spheres.radii
    end = len(t) - 1 if step > 0 else floor
    while k != end:
        a, b = (k + 1, min(end, k + CHUNK) + 1) if step > 0 else (max(end, k - CHUNK), k)
        centres = swept.centres(a, b)[:, mask]
        d = sphere_clearance(obstacle, t[a:b], centres, radii[mask]).min(axis=1)
        order = np.arange(b - a) if step > 0 else np.arange(b - a)[::-1]
        clear = order[d[order] >= margin]
        if clear.size:
            return a + int(clear[0]) - step
        k = b - 1 if step > 0 else a
    return k


def required_offsets(
    conflict: Conflict,
    swept: SweptSpheres,
    first: int,
    stop: int,
    side: int,
    margin: float,
    max_offset: float,
) -> np.ndarray:
    """The least sideways move [m] of every sphere towards ``side`` (+1 left) that clears
    the obstacle by ``margin``, at each of samples ``first … stop − 1`` (the robot moved
    rigidly along the path's normal; bisection per sample); inf where ``max_offset`` does
    not."""
    ref = swept.reference
    k = np.arange(first, stop)
    centres = swept.centres(first, stop)
    theta = ref.base[k, 2]
    normal = side * np.column_stack((-np.sin(theta), np.cos(theta), np.zeros(k.size)))
    radii = swept.spheres.radii

    def clear(offset: np.ndarray) -> np.ndarray:
        moved = centres + offset[:, None, None] * normal[:, None, :]
        return sphere_clearance(conflict.obstacle, ref.t[k], moved, radii).min(axis=1) >= margin

    low, high = np.zeros(k.size), np.full(k.size, max_offset)
    done = clear(low)
    high[done] = 0.0
    reachable = clear(high)
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (low + high)
        ok = clear(mid)
        high, low = np.where(ok, mid, high), np.where(ok, low, mid)
    return np.where(reachable, high, np.inf)


def tool_side(reference: Reference, k: int) -> int:
    """Which side of the base (+1 left, −1 right) the tool is on at sample ``k``."""
    ee = reference.ee[k, :2] - reference.base[k, :2]
    theta = reference.base[k, 2]
    lateral = -np.sin(theta) * ee[0] + np.cos(theta) * ee[1]
    return 1 if lateral >= 0.0 else -1


def clearance_deficit(
    swept: SweptSpheres, first: int, stop: int, obstacles: list[Obstacle], margin: float
) -> float:
    """How much [m] the spheres at samples ``first … stop − 1`` come closer than ``margin``
    to any of ``obstacles`` (≤ 0: none does)."""
    ref, radii = swept.reference, swept.spheres.radii
    centres, t = swept.centres(first, stop), ref.t[first:stop]
    return max(
        (float(margin - sphere_clearance(o, t, centres, radii).min()) for o in obstacles),
        default=-np.inf,
    )

"""Stopping, then going around from rest (mmtrack.replan.restart): the braking law, a detour
from a standstill and one that brakes first, re-checked against every limit."""

from __future__ import annotations

import numpy as np
import pytest

from mmtrack.jobs.plan import PlanJobConfig, run_plan
from mmtrack.model.collision import Anchor, Obstacle, base_spheres, robot_spheres
from mmtrack.model.trajectory import Reference
from mmtrack.plan.retime import RetimeConfig
from mmtrack.replan import ReplanConfig
from mmtrack.replan.conflict import SweptSpheres, find_conflict, required_offsets, sphere_clearance
from mmtrack.replan.context import ReplanContext
from mmtrack.replan.detour import Offset
from mmtrack.replan.ramps import place_ramps
from mmtrack.replan.restart import Braking, braking_rate, stop_and_go
from mmtrack.replan.swerve import swerve
from mmtrack.replan.warp import SMOOTHING
from mmtrack.sim.placement import place
from tests.test_replan import _limits_hold, _post


@pytest.mark.parametrize(
    ("v0", "a0", "limit"), [(0.8, 0.1, 1.0), (1.0, -0.5, 1.0), (0.3, 1.0, 2.0)]
)
def test_braking_keeps_the_moving_state_and_stops_within_the_limit(
    v0: float, a0: float, limit: float
) -> None:
    old_t = np.linspace(-0.5, 1.5, 101)
    s = v0 * old_t + 0.5 * a0 * old_t**2  # the old law: v0 [m/s] at the splice, a0 [m/s²]
    velocity, acceleration = (v0 + a0 * old_t)[None], np.full((1, old_t.size), a0)
    rate = braking_rate(old_t, velocity, acceleration, np.array([limit]), SMOOTHING)
    law = Braking(old_t, s, rate, SMOOTHING)
    pos, sd, sdd = law.at(np.zeros(1))  # the old law's state at the splice
    np.testing.assert_allclose([pos[0], sd[0], sdd[0]], [0.0, v0, a0], atol=1e-6)
    t = np.linspace(0.0, 0.01, 5)  # and its jerk: the rate leaves 1 as a cubic
    np.testing.assert_allclose(law.at(t)[2], a0, atol=0.02)
    # at rest from its duration on, where it says, the acceleration within the limit
    pos, sd, _ = law.at(np.array([law.duration, law.duration + 1.0]))
    np.testing.assert_allclose(pos, v0 * law.stop + 0.5 * a0 * law.stop**2, atol=1e-6)
    np.testing.assert_array_equal(sd, 0.0)
    dense = np.linspace(0.0, law.duration, 4001)
    _, sd, sdd = law.at(dense)
    assert (sd >= -1e-6).all() and np.abs(sdd).max() <= 1.02 * limit
    # as fast as the limit allows, but for the smoothing's spread of the decelerations
    assert law.duration < 3 * SMOOTHING + 1.3 * (v0 + max(a0, 0.0) * 0.5) / limit


@pytest.fixture(scope="module")
def straight() -> tuple[object, Reference]:
    job = run_plan("trajectories/straight_pass.yaml", PlanJobConfig())
    return job.robot, job.result.reference


def _detour(robot, reference: Reference, post: Obstacle, k: int, side: int):  # type: ignore[no-untyped-def]
    ctx = ReplanContext.of(robot, ReplanConfig(), RetimeConfig())  # type: ignore[arg-type]
    swept = SweptSpheres(ctx.robot, ctx.spheres, reference)
    base = base_spheres(ctx.robot, ctx.spheres)
    margin = ctx.config.margin
    conflict = find_conflict(post, swept, base, k + 1, len(reference.t), margin)
    assert conflict is not None
    need = required_offsets(
        conflict, swept, conflict.first, conflict.last + 1, side, margin, ctx.config.max_offset
    )
    start = k + 10
    return ctx, swerve(ctx, reference, start, conflict, side, need, [post], stop_and_go(k), False)


def _check(robot, reference: Reference, new: Reference, post: Obstacle, a: int) -> None:  # type: ignore[no-untyped-def]
    for name in ("base", "v", "omega", "v_dot", "omega_dot", "q", "qd", "qdd"):
        np.testing.assert_array_equal(getattr(new, name)[:a], getattr(reference, name)[:a])
    _limits_hold(robot, new, a)
    spheres = robot_spheres(robot)
    swept = SweptSpheres(robot, spheres, new)
    clearance = sphere_clearance(post, new.t[a:], swept.centres(a, len(new.t)), spheres.radii)
    assert clearance.min() >= ReplanConfig().margin - 1e-3
    np.testing.assert_allclose(new.base[-1], reference.base[-1], atol=1e-6)  # the same goal
    # the tool where the plan puts it through the grasp and place windows, moved in time
    for old, moved in (
        (reference.grasp_window, new.grasp_window),
        (reference.place_window, new.place_window),
    ):
        if old is None:
            continue
        target = reference.ee[round(np.mean(old) / reference.dt), :3]
        for t in np.linspace(*moved, 5):
            assert np.linalg.norm(new.ee[round(t / new.dt), :3] - target) < 0.02


def test_a_standing_robot_holds_its_pose_then_goes_around(straight) -> None:  # type: ignore[no-untyped-def]
    robot, reference = straight
    anchor = Anchor(frame="path", arc_length=1.24, offset=(0.0, -0.08, 0.0))
    post = Obstacle(name="post", shape="cylinder", radius=0.22, height=1.5, anchor=anchor)
    post = place(post, reference)
    ctx, detour = _detour(robot, reference, post, 0, 1)
    new = detour.reference
    assert detour.span.start == 1 and detour.speed_lost == 1.0
    hold = round(ctx.config.rest_latency / new.dt)
    np.testing.assert_array_equal(new.base[1 : 1 + hold], np.repeat(new.base[:1], hold, axis=0))
    assert np.abs(new.v[1 : 1 + hold]).max() == 0.0
    assert detour.budget == pytest.approx(hold * new.dt)
    _check(robot, reference, new, post, 1)
    assert detour.time_lost == pytest.approx((len(new.t) - len(reference.t)) * new.dt)


def test_a_moving_robot_brakes_on_its_path_then_goes_around() -> None:
    job = run_plan("trajectories/pick_and_place.yaml", PlanJobConfig())
    robot, reference = job.robot, job.result.reference
    post = _post(reference)
    k = int(np.searchsorted(reference.t, post.appears_at))
    assert reference.v[k] > 0.2
    _, detour = _detour(robot, reference, post, k, -1)
    new, a = detour.reference, k + 10
    assert detour.span.start == a
    # the braking starts from the old motion (no jump in speed or acceleration) and rests
    assert abs(new.v[a] - reference.v[a]) < 1e-3
    assert abs(new.v_dot[a] - reference.v_dot[a]) < 0.05
    rest = a + int(np.argmax(np.abs(new.v[a:]) < 1e-9))
    assert rest > a and np.abs(new.qd[rest]).max() < 1e-9
    # on the plan's path (within 1 mm of its samples 20 ms apart), before the post
    gap = np.linalg.norm(reference.base[:, :2] - new.base[rest, :2], axis=1).min()
    assert gap < 0.5 * np.abs(reference.v).max() * reference.dt
    assert np.linalg.norm(new.base[rest, :2] - np.asarray(post.position[:2])) > 0.8
    _check(robot, reference, new, post, a)


def test_ramps_leave_late_or_early_and_always_cover_the_offsets_needed() -> None:
    at = np.linspace(2.0, 3.0, 51)  # arc lengths [m] of the conflict's samples
    need = 0.4 * np.sin(np.pi * (at - 2.0)) + 0.1
    late = place_ramps(at, need, 0.5, (0.6, 0.6), (0.0, 6.0), [])
    early = place_ramps(at, need, 0.5, (2.0, 0.6), (0.0, 6.0), [], early=True)
    assert late is not None and early is not None
    assert early[0] == 0.0 and early[1] - early[0] > late[1] - late[0]  # the longest rise
    assert late[0] > 0.5  # as late as the offsets needed allow
    for a0, a1, b0, b1 in (late, early):
        offset = Offset(1, 0.5, (a0, a1), (b0, b1))
        assert (offset(at)[0] >= need - 1e-6).all()

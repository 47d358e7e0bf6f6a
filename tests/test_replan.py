"""The replanning stage (mmtrack.replan): detour geometry, the slowdown's time law, the
replanned reference against every limit, side hysteresis, blocked paths and latency."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mmtrack.jobs.plan import PlanJobConfig, run_plan
from mmtrack.jobs.simulate import SimulateConfig, run_simulate
from mmtrack.model.collision import Anchor, Obstacle, base_spheres, robot_spheres
from mmtrack.model.trajectory import Reference
from mmtrack.plan.retime import RetimeConfig
from mmtrack.replan import ReplanConfig, Replanner
from mmtrack.replan.conflict import SweptSpheres, sphere_clearance
from mmtrack.replan.detour import (
    CURVATURE_PEAK,
    CURVATURE_RATE_PEAK,
    SLOPE_PEAK,
    Offset,
    deform,
    smoothstep,
)
from mmtrack.replan.warp import JERK_SHARE, Slowdown, rate_caps, rate_profile, rate_slopes
from mmtrack.sim.placement import place
from mmtrack.sim.scenario import Scenario


def test_smoothstep_and_its_peaks() -> None:
    x = np.linspace(0.0, 1.0, 200_001)
    p, d1, d2 = smoothstep(x)
    assert p[0] == 0.0 and p[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(np.gradient(p, x), d1, atol=1e-6)
    np.testing.assert_allclose(np.gradient(d1, x), d2, atol=1e-4)
    d3 = np.gradient(d2, x)
    assert np.abs(d1).max() == pytest.approx(SLOPE_PEAK, rel=1e-6)
    assert np.abs(d2).max() == pytest.approx(CURVATURE_PEAK, rel=1e-4)
    assert np.abs(d3).max() == pytest.approx(CURVATURE_RATE_PEAK, rel=1e-3)


def test_deformed_straight_path_is_a_unicycle_path() -> None:
    sigma = np.linspace(0.0, 6.0, 3001)
    base = np.column_stack((sigma, np.zeros_like(sigma), np.zeros_like(sigma)))
    offset = Offset(-1, 0.3, (1.0, 2.5), (3.0, 4.5))
    moved = deform(base, np.zeros_like(sigma), sigma, offset)
    assert moved[0, 1] == 0.0 and moved[-1, 1] == 0.0
    assert moved[np.searchsorted(sigma, 2.75), 1] == pytest.approx(-0.3)
    # the heading is the tangent of the moved path
    tangent = np.arctan2(np.gradient(moved[:, 1]), np.gradient(moved[:, 0]))
    np.testing.assert_allclose(moved[:, 2], tangent, atol=1e-5)


def test_rate_profile_stays_under_the_caps_and_is_one_at_both_ends() -> None:
    w = np.arange(801) * 0.01
    cap = np.full(w.size, 2.0)
    cap[(w > 2.0) & (w < 3.0)] = 0.5  # a limit exceeded twice over (order 1)
    cap[(w > 5.0) & (w < 5.5)] = 0.7
    r = rate_profile(w, cap, slope=1.0, window=0.1)
    assert (r <= np.minimum(cap, 1.0) + 1e-12).all()
    assert r[0] == pytest.approx(1.0) and r[-1] == pytest.approx(1.0)
    assert r.min() == pytest.approx(0.5, abs=1e-9)
    assert np.abs(np.diff(r)).max() / 0.01 <= 1.0 + 1e-9  # the slope bound survives smoothing
    assert r[(w > 3.8) & (w < 4.2)].min() == pytest.approx(1.0)  # full speed between the dips


def test_rate_caps_scale_each_limit_by_its_order() -> None:
    t = np.linspace(0.0, 1.0, 11)
    usage = {
        "base_v": np.full(11, 2.0),  # a speed twice over: half the rate
        "base_omega_dot": np.full(11, 4.0),  # an acceleration 4× over: half the rate
        "base_omega_ddot": np.full(11, 27.0),  # a jerk 27× over: a third
        "joint_torque:elbow_joint": np.full(11, 9.0),  # does not scale: ignored
    }
    np.testing.assert_allclose(rate_caps(t, usage, t), 1.0 / 3.0)
    assert rate_caps(t, {"base_v": np.full(11, 0.5)}, t)[0] == pytest.approx(2.0)


def test_slowdown_keeps_the_moving_state_and_loses_its_integral() -> None:
    w = np.arange(801) * 0.01
    cap = np.where((w > 2.0) & (w < 4.0), 0.6, 2.0)
    slow = Slowdown(w, rate_profile(w, cap, 1.0, 0.1))
    t = np.linspace(0.0, 9.0, 90_001)
    ws, wd, wdd = slow(t)
    assert ws[0] == 0.0 and wd[0] == pytest.approx(1.0) and wdd[0] == pytest.approx(0.0)
    np.testing.assert_allclose(np.gradient(ws, t), wd, atol=1e-6)
    np.testing.assert_allclose(np.gradient(wd, t), wdd, atol=1e-3)
    grid = np.linspace(0.0, 8.0, 400_001)
    lost = np.trapezoid(1.0 / slow.r(grid), grid) - 8.0
    assert slow.lost == pytest.approx(lost, abs=1e-6)
    late = t > 8.0 + slow.lost
    np.testing.assert_allclose(ws[late], t[late] - slow.lost, atol=1e-6)
    assert wd.min() == pytest.approx(0.6, abs=1e-3)
    np.testing.assert_allclose(slow.inverse(ws[::1000]), t[::1000], atol=1e-4)
    assert slow.scaled(0.0).lost == pytest.approx(0.0, abs=1e-9)
    for factor in (0.0, 0.5, 1.0, 1.4):  # the time lost of a scaled profile, not built
        assert slow.lost_scaled(factor) == pytest.approx(slow.scaled(factor).lost, abs=1e-12)


@pytest.mark.parametrize("bounded", [True, False])
def test_rate_slopes_keep_a_moving_joints_acceleration_and_jerk(bounded: bool) -> None:
    """A joint turning at 2 rad/s whose rate must fall to 0.3: slowed with the slopes of
    :func:`rate_slopes` its acceleration (finite differences at 1 kHz) keeps the share of
    the limit asked and its jerk the limit; with the base's braking slope alone it does not."""
    a_max, j_max, share = 4.0, 40.0, 0.8
    w = np.arange(601) * 0.01
    old_t = np.linspace(0.0, 6.0, 61)
    qd, qdd = np.full(61, 2.0), np.zeros(61)
    cap = np.where((w > 2.0) & (w < 4.0), 0.3, 2.0)
    slope = rate_slopes(w, old_t, [(qd, qdd, (3.14, a_max, j_max), 1e-3)], share)
    if not bounded:
        slope = np.full(w.shape, 0.8 / 0.1)  # a still base braking at 0.8 m/s²
    slow = Slowdown(w, rate_profile(w, cap, slope, 0.1))
    t = np.arange(0.0, 8.0, 1e-3)
    q = 2.0 * slow(t)[0]
    acceleration = np.gradient(np.gradient(q, t), t)
    jerk = np.gradient(acceleration, t)[5:-5]
    if bounded:
        assert np.abs(acceleration).max() <= share * a_max * 1.02
        assert np.abs(jerk).max() <= j_max
        assert slow.rate.min() == pytest.approx(0.3, abs=1e-6)
    else:
        assert np.abs(jerk).max() > j_max
    assert 0.0 < JERK_SHARE <= 1.0


@pytest.fixture(scope="module")
def pick() -> tuple[object, Reference]:
    job = run_plan("trajectories/pick_and_place.yaml", PlanJobConfig())
    return job.robot, job.result.reference


def _post(reference: Reference, left: float = 0.5, lead: float = 2.34) -> Obstacle:
    anchor = Anchor(frame="path", arc_length=4.2, offset=(0.0, left, 0.0), lead_time=lead)
    post = Obstacle(name="post", shape="cylinder", radius=0.15, height=1.5, anchor=anchor)
    return place(post, reference)


def _first_replan(robot: object, reference: Reference, post: Obstacle, config: ReplanConfig):  # type: ignore[no-untyped-def]
    replanner = Replanner(robot, config, RetimeConfig())  # type: ignore[arg-type]
    replanner.reset(reference)
    for k in range(len(reference.t)):
        if reference.t[k] + 1e-9 >= post.appears_at:
            decision = replanner.consider(k, [post])
            if decision is not None:
                return replanner, k, decision
    raise AssertionError("no replan")


def test_replanned_reference_keeps_every_limit_and_the_clearance(pick) -> None:  # type: ignore[no-untyped-def]
    robot, reference = pick
    post = _post(reference)
    config = ReplanConfig()
    _, _, decision = _first_replan(robot, reference, post, config)
    new = decision.reference
    assert new is not None, decision.events
    (event,) = decision.events
    assert event["event"] == "replan" and event["side"] == "right"
    # up to the splice the reference is the old one, sample for sample
    a = round(event["splice_at"] / reference.dt)
    assert a <= decision.takes_over
    for name in ("base", "v", "omega", "v_dot", "omega_dot", "q", "qd", "qdd"):
        np.testing.assert_array_equal(getattr(new, name)[:a], getattr(reference, name)[:a])
    # after the detour, the old motion shifted by whole periods
    lost = len(new.t) - len(reference.t)
    assert lost == round(event["time_lost_s"] / reference.dt)
    np.testing.assert_allclose(new.base[-200:], reference.base[-200:], atol=1e-9)
    # every rate limit on every sample, the jerk over a period from the moving start on
    lim = robot.limits
    assert np.abs(new.v).max() <= lim.base_v + 1e-9
    assert np.abs(new.omega).max() <= lim.base_omega + 1e-9
    assert np.abs(new.v_dot).max() <= lim.base_v_dot + 1e-9
    assert np.abs(new.omega_dot).max() <= lim.base_omega_dot + 1e-9
    assert (np.abs(new.qd) <= robot.qd_max + 1e-9).all()
    assert (np.abs(new.qdd) <= robot.qdd_max + 1e-9).all()
    jerk = np.abs(np.diff(new.omega_dot[a - 5 :])) / reference.dt
    assert jerk.max() <= lim.base_omega_ddot * 1.01
    jerk = np.abs(np.diff(new.v_dot[a - 5 :])) / reference.dt
    assert jerk.max() <= lim.base_v_ddot * 1.01
    # the poses are a unicycle's: finite differences of x, y along the heading only
    dxy = np.diff(new.base[:, :2], axis=0) / reference.dt
    mid = 0.5 * (new.base[1:, 2] + new.base[:-1, 2])
    lateral = -np.sin(mid) * dxy[:, 0] + np.cos(mid) * dxy[:, 1]
    assert np.abs(lateral).max() < 2e-3
    along = np.cos(mid) * dxy[:, 0] + np.sin(mid) * dxy[:, 1]
    np.testing.assert_allclose(along, 0.5 * (new.v[1:] + new.v[:-1]), atol=5e-3)
    # the whole robot keeps the margin from the post
    spheres = robot_spheres(robot)
    swept = SweptSpheres(robot, spheres, new)
    clearance = sphere_clearance(post, new.t, swept.centres(0, len(new.t)), spheres.radii)
    assert clearance[a:].min() >= config.margin - 1e-3
    # the tool stays where the plan puts it through the place window (moved by the slowdown)
    assert new.place_window[0] > reference.place_window[0]
    for old_t, new_t in zip(reference.place_window, new.place_window, strict=True):
        old_k, new_k = round(old_t / new.dt), round(new_t / new.dt)
        assert np.linalg.norm(new.ee[new_k, :3] - reference.ee[old_k, :3]) < 0.01


def test_side_is_kept_for_an_obstacle_near_the_centre_line(pick) -> None:  # type: ignore[no-untyped-def]
    robot, reference = pick
    sides = set()
    for left in (0.02, -0.02, 0.0):
        post = _post(reference, left=left).model_copy(update={"radius": 0.05})
        replanner = Replanner(robot, ReplanConfig(), RetimeConfig())
        replanner.reset(reference)
        replanner.sides = {"post": -1}  # chosen before, e.g. on the first sighting
        from mmtrack.replan.conflict import find_conflict

        k = int(np.searchsorted(reference.t, post.appears_at))
        base = base_spheres(robot, replanner.ctx.spheres)
        conflict = find_conflict(post, replanner.swept, base, k, len(reference.t), 0.15)
        assert conflict is not None
        sides.update(side for side, _ in replanner._sides(conflict))
    assert sides == {-1}


def test_wall_across_the_path_is_a_stated_stop_before_contact() -> None:
    cfg = SimulateConfig()
    job = run_simulate("trajectories/straight_pass.yaml", cfg, scenarios=["obstacle_wall"])
    stats = job.statistics.scenario
    assert stats.collision_count == 0
    assert stats.controlled_stop_s is not None
    failed = [e for e in job.run.events if e["event"] == "replan_failed"]
    assert failed and failed[0]["reason"] == "blocked"
    assert stats.controlled_stop_reason.startswith("blocked")


def test_detour_reaches_the_goal_and_its_latency_is_simulated() -> None:
    cfg = SimulateConfig()
    job = run_simulate("trajectories/pick_and_place.yaml", cfg, scenarios=["obstacle_path"])
    stats = job.statistics
    assert stats.goal.reached, stats.goal.reason
    assert stats.scenario.collision_count == 0 and stats.scenario.grasp_success
    assert stats.scenario.min_clearance_mm >= 95.0
    assert not stats.violations
    (event,) = [e for e in job.run.events if e["event"] == "replan"]
    assert event["latency_s"] == pytest.approx(cfg.replan.latency)  # the budget
    assert event["takes_over_at"] == pytest.approx(event["t"] + cfg.replan.latency)
    assert event["over_budget"] == (event["compute_ms"] > 1e3 * cfg.replan.latency)
    assert stats.scenario.replans == 1
    old = np.asarray(event["old_path_xy"])  # the top view draws the path as planned
    assert len(old) >= 10 and np.abs(old[:, 1]).max() < 1e-6  # straight on y = 0
    assert stats.scenario.time_lost_s == pytest.approx(event["time_lost_s"])
    # the run tracked the replanned reference: longer by the time lost
    assert job.run.reference.duration > job.reference.duration


def test_measured_latency_takes_over_after_the_compute() -> None:
    slow = ReplanConfig(latency=0.0, measured_latency=True)
    cfg = SimulateConfig().model_copy(update={"replan": slow})
    job = run_simulate("trajectories/pick_and_place.yaml", cfg, scenarios=["obstacle_path"])
    (event,) = [e for e in job.run.events if e["event"] == "replan"]
    assert event["latency_s"] >= 1e-3 * event["compute_ms"] - 1e-9
    assert event["over_budget"]


def test_disabled_replanning_leaves_the_run_as_before() -> None:
    off = SimulateConfig().model_copy(update={"replan": ReplanConfig(enabled=False)})
    job = run_simulate("trajectories/straight_pass.yaml", off, scenarios=["obstacle_path"])
    assert not [e for e in job.run.events if e["event"].startswith("replan")]
    assert Scenario().obstacles == ()


def _limits_hold(robot, new: Reference, a: int) -> None:  # type: ignore[no-untyped-def]
    """Every rate limit on every sample from ``a`` on, the base jerk over a period, the
    feedback margin's 2 % and the spline tolerance's 2 % allowed for."""
    lim, slack = robot.limits, 1.0 + 1e-6
    assert np.abs(new.v[a:]).max() <= lim.base_v * slack
    assert np.abs(new.omega[a:]).max() <= lim.base_omega * slack
    assert np.abs(new.v_dot[a:]).max() <= lim.base_v_dot * 1.02
    assert np.abs(new.omega_dot[a:]).max() <= lim.base_omega_dot * 1.02
    assert (np.abs(new.qd[a:]) <= robot.qd_max * slack).all()
    jerk = np.abs(np.diff(new.omega_dot[a - 1 :])) / new.dt
    assert jerk.max() <= lim.base_omega_ddot * 1.03
    jerk = np.abs(np.diff(new.v_dot[a - 1 :])) / new.dt
    assert jerk.max() <= lim.base_v_ddot * 1.03


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    along=st.floats(0.6, 2.0),
    left=st.floats(-0.6, 0.6),
    radius=st.floats(0.1, 0.3),
    lead=st.floats(1.5, 3.0),
)
def test_random_posts_get_a_detour_within_the_limits_or_a_stated_verdict(
    pick, along: float, left: float, radius: float, lead: float
) -> None:  # type: ignore[no-untyped-def]
    robot, reference = pick
    anchor = Anchor(frame="path", from_grasp=True, arc_length=along, offset=(0.0, left, 0.0))
    post = Obstacle(name="post", shape="cylinder", radius=radius, height=1.5, anchor=anchor)
    post = place(
        post.model_copy(update={"anchor": anchor.model_copy(update={"lead_time": lead})}), reference
    )
    config = ReplanConfig()
    try:
        _, _, decision = _first_replan(robot, reference, post, config)
    except AssertionError:  # never in the way: nothing to do
        return
    (event,) = decision.events
    if decision.reference is None:
        assert event["reason"] in ("blocked", "part unreachable")
        assert decision.stop_reason.startswith(event["reason"])
        return
    new = decision.reference
    a = round(event["splice_at"] / reference.dt)
    _limits_hold(robot, new, a)
    spheres = robot_spheres(robot)
    swept = SweptSpheres(robot, spheres, new)
    clearance = sphere_clearance(post, new.t[a:], swept.centres(a, len(new.t)), spheres.radii)
    assert clearance.min() >= config.margin - 1e-3
    assert event["side"] == ("right" if left > 0.05 else event["side"])


def test_a_crossing_person_is_given_way_to() -> None:
    job = run_simulate(
        "trajectories/pick_and_place.yaml", SimulateConfig(), scenarios=["obstacle_crossing"]
    )
    stats = job.statistics
    (event,) = [e for e in job.run.events if e["event"] == "replan"]
    assert event["kind"] == "give_way" and event["time_lost_s"] > 0.5
    assert stats.goal.reached and stats.scenario.grasp_success
    assert stats.scenario.collision_count == 0 and stats.scenario.min_clearance_mm >= 100.0
    assert not stats.violations
    # the path is the plan's: only the timing changed
    np.testing.assert_allclose(job.run.reference.base[-1], job.reference.base[-1], atol=1e-9)


@pytest.mark.parametrize("left, stops", [(0.0, True), (0.78, False)])
def test_a_blocked_obstacle_stops_the_robot_only_if_the_plan_would_come_too_close(
    pick, left: float, stops: bool
) -> None:  # type: ignore[no-untyped-def]
    """With no detour allowed (max_offset 1 cm): a post on the path stops the robot in time
    to be at rest before the plan reaches its margin; one the plan passes 0.10-0.15 m from
    is left to the controller."""
    robot, reference = pick
    post = _post(reference, left=left)
    _, k, decision = _first_replan(robot, reference, post, ReplanConfig(max_offset=0.01))
    (event,) = decision.events
    assert decision.reference is None and event["reason"] == "blocked"
    assert (decision.stop_at is not None) == stops
    assert (event["plan_clearance_m"] < 0.10) == stops
    assert event["plan_clearance_m"] < 0.15  # in the way: within the replanner's margin
    if stops:
        assert reference.t[k] < decision.stop_at < post.appears_at + 2.34

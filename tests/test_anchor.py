"""Obstacles anchored to the plan: placed on any reference, the same scenario on every plan."""

import dataclasses

import numpy as np
import pytest

from mmtrack.errors import ConfigError
from mmtrack.jobs.simulate import scenario_path
from mmtrack.model.collision import Anchor, Obstacle
from mmtrack.sim.placement import place
from mmtrack.sim.scenario import load_scenarios


def arc_lengths(reference):
    xy = reference.base[:, :2]
    return np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))))


def test_shipped_obstacles_land_where_they_were_laid_out(shipped_reference):
    """On straight_pass the anchors give the world positions the scenarios had before."""
    scenario = load_scenarios([scenario_path("everything")]).placed(
        shipped_reference("straight_pass.yaml")
    )
    post, lamp = scenario.obstacles
    assert post.anchor is None and lamp.anchor is None
    np.testing.assert_allclose(post.position, (4.2, 0.5, 0.0), atol=2e-3)
    assert post.appears_at == pytest.approx(7.0, abs=0.02)
    np.testing.assert_allclose(lamp.position, (2.05, 0.42, 1.12), atol=2e-3)
    assert lamp.appears_at == pytest.approx(1.5, abs=0.02)


def test_path_anchor_on_a_curve(shipped_reference):
    ref = shipped_reference("curved_pass.yaml")
    arc = arc_lengths(ref)
    anchor = Anchor(frame="path", arc_length=4.2, offset=(0.3, 0.5, 0.2), lead_time=1.0)
    placed = place(Obstacle(name="p", anchor=anchor, yaw=0.1), ref)
    k = int(np.searchsorted(arc, 4.2))
    x, y, theta = ref.base[k]
    forward, left = (
        np.array([np.cos(theta), np.sin(theta)]),
        np.array([-np.sin(theta), np.cos(theta)]),
    )
    d = np.array(placed.position[:2]) - (x, y)
    assert d @ forward == pytest.approx(0.3, abs=0.02) and d @ left == pytest.approx(0.5, abs=0.02)
    assert placed.position[2] == pytest.approx(0.2)
    assert placed.yaw == pytest.approx(0.1 + theta, abs=0.01)
    assert placed.appears_at == pytest.approx(np.interp(4.2, arc, ref.t) - 1.0)
    from_end = place(Obstacle(anchor=Anchor(arc_length=-1.0)), ref)
    end = place(Obstacle(anchor=Anchor(arc_length=arc[-1] - 1.0)), ref)
    assert from_end.position == end.position
    early = place(Obstacle(anchor=Anchor(arc_length=0.1, lead_time=100.0)), ref)
    assert early.appears_at == 0.0  # never before the run starts


def test_anchor_errors(shipped_reference):
    ref = shipped_reference("straight_pass.yaml")
    with pytest.raises(ConfigError, match="off the base path"):
        place(Obstacle(name="far", anchor=Anchor(arc_length=99.0)), ref)
    no_grasp = dataclasses.replace(ref, grasp_window=None)
    with pytest.raises(ConfigError, match="anchored at the grasp"):
        place(Obstacle(anchor=Anchor(frame="grasp")), no_grasp)
    with pytest.raises(ValueError, match="anchor frame"):
        Anchor(frame="station")


@pytest.mark.parametrize("arc_length, left", [(0.0, 0.0), (0.4, 0.3), (-1.5, -0.2)])
def test_anchored_obstacle_is_never_placed_on_the_robot_at_its_start(
    shipped_reference, arc_length, left
):
    from mmtrack.model.collision import footprint_reach
    from mmtrack.model.robot import load_robot
    from mmtrack.sim.placement import CLEARANCE as START_CLEARANCE

    ref = shipped_reference("straight_pass.yaml")
    reach = footprint_reach(load_robot())
    anchor = Anchor(arc_length=arc_length, from_grasp=arc_length < 0, offset=(0.0, left, 0.0))
    # (1.5 m before the grasp, which starts 2.36 m along: 0.86 m from the start)
    obstacle = Obstacle(shape="cylinder", radius=0.25, anchor=anchor)
    placed = place(obstacle, ref, reach)
    gap = np.hypot(*(np.array(placed.position[:2]) - ref.base[0, :2]))
    assert gap >= reach + 0.25 + START_CLEARANCE - 1e-9
    assert gap <= reach + 0.25 + START_CLEARANCE + 0.06  # pushed no further than needed
    far = Obstacle(shape="cylinder", radius=0.25, anchor=Anchor(arc_length=3.0))
    assert place(far, ref, reach).position == place(far, ref).position  # clear: untouched


@pytest.mark.parametrize("left", [-0.6, 0.0, 0.45])
def test_free_fraction_keeps_the_obstacle_off_the_start_goal_and_held_part(shipped_reference, left):
    """``free_fraction`` places an obstacle only where it stands clear of the robot at its
    start and goal and wherever the plan has the base and tool while the tool holds the
    part; the fraction runs monotonically along those stretches; a plan without one is
    refused as not applicable."""
    from mmtrack.errors import NotApplicable
    from mmtrack.model.collision import footprint_reach
    from mmtrack.model.robot import load_robot
    from mmtrack.sim.placement import CLEARANCE

    ref = shipped_reference("pick_and_place.yaml")
    reach = footprint_reach(load_robot())
    held = np.zeros(len(ref.t), dtype=bool)
    for t0, t1 in (ref.grasp_window, ref.place_window):
        held |= (ref.t >= t0) & (ref.t <= t1)
    arc, previous = arc_lengths(ref), -1.0
    for fraction in np.linspace(0.0, 1.0, 9):
        anchor = Anchor(free_fraction=float(fraction), offset=(0.0, left, 0.0))
        placed = place(Obstacle(shape="cylinder", radius=0.2, anchor=anchor), ref, reach)
        xy = np.array(placed.position[:2])
        base = np.vstack((ref.base[[0, -1], :2], ref.base[held, :2]))
        assert np.hypot(*(base - xy).T).min() >= reach + 0.2 + CLEARANCE - 1e-6
        assert np.hypot(*(ref.ee[held, :2] - xy).T).min() >= 0.2 + CLEARANCE - 1e-6
        # the foot of the obstacle on the path moves on as the fraction grows
        along = float(arc[np.argmin(np.hypot(*(ref.base[:, :2] - xy).T))])
        assert along >= previous - 0.05
        previous = along
    huge = Obstacle(shape="cylinder", radius=1.5, anchor=Anchor(free_fraction=0.5))
    with pytest.raises(NotApplicable, match="no stretch of the base path"):
        place(huge, shipped_reference("straight_pass.yaml"), reach)

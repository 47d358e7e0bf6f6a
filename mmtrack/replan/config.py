"""Options of the replanning stage (``replan:`` in a simulate config)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from mmtrack.config import ConfigModel, NonNegative, Positive


class ReplanConfig(ConfigModel):
    """When and how the base path is deformed around an obstacle in the way.

    enabled : replan around static obstacles in the way (false: the controller alone deals
        with them, as before: it stops beside a post it cannot pass)
    look_ahead : how far ahead along the remaining reference obstacles are checked [s]
    margin : clearance the detour keeps between the robot's collision spheres and the
        obstacle [m]; above the controller's ``mpc.obstacle_margin`` (0.10) so that the
        tracking error does not eat into that
    latency : simulated time from the trigger to the new reference [s]: the robot tracks the
        old reference meanwhile. It is the budget the measured compute must fit; every
        replan records both, and one over the budget is flagged (``over_budget``)
    measured_latency : a replan that takes longer than ``latency`` takes over only after
        its measured compute (the run then depends on the machine's speed and load: the
        same seed no longer gives the same run)
    max_offset : largest lateral offset of the base path [m]
    side_hysteresis : offsets within this of each other are a tie [m]: the side is then the
        one away from where the arm reaches (an obstacle near the centre line does not make
        the side depend on rounding)
    max_slowdown : largest fraction of its speed the plan may lose on the detour
    hold_blend : time over which the arm blends from holding the tool on the part (grasp
        and place windows) back to the plan's joints [s]
    min_speed : the base speed below which no detour is planned [m/s] (a unicycle turning
        in place has no path to deform)
    max_wait : the longest the robot may give way to a moving obstacle [s] (it slows down
        before the crossing so that the obstacle has passed when it gets there)
    stop_and_go : where no slowdown of the plan's own pace gets around a static obstacle (seen
        too late at speed, or from a standstill where the plan accelerates at its limits),
        brake to rest on the plan's path and go around from rest, the rest of the plan
        retimed by TOPP-RA (false: such an obstacle is ``blocked``)
    max_stop_delay : the most time a stop and go around may take longer than the plan's
        rest from where the robot comes to rest [s] (a detour it would crawl around is
        ``blocked``)
    rest_latency : a robot standing still when it must replan holds its pose this long [s]:
        the budget of a replan from rest (one that brakes first has its braking's duration)
    stop_below : where no replan gets around a static obstacle, the robot is stopped before
        it only if the plan would bring it closer than this [m] (the controller's
        ``mpc.obstacle_margin``); a plan that keeps this much, and a moving obstacle, are
        left to the controller
    """

    enabled: bool = True
    look_ahead: Positive = 5.0
    margin: NonNegative = 0.15
    latency: NonNegative = 0.2
    measured_latency: bool = False
    max_offset: Positive = 1.2
    side_hysteresis: NonNegative = 0.05
    max_slowdown: Annotated[float, Field(gt=0.0, lt=1.0)] = 0.9
    hold_blend: Positive = 0.6
    min_speed: Positive = 0.05
    max_wait: Positive = 6.0
    stop_and_go: bool = True
    max_stop_delay: Positive = 15.0
    rest_latency: NonNegative = 0.5
    stop_below: NonNegative = 0.10

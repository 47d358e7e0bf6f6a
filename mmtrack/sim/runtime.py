"""A scenario at run time: the events, noise, delay and collision checks of one run.

All random draws come from one ``numpy.random.Generator`` seeded by the caller,
so the same seed gives the same run bit for bit.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mmtrack.model.collision import Obstacle, clearances, robot_spheres
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout
from mmtrack.model.trajectory import Reference
from mmtrack.sim.controller import (
    CarriesPayload,
    Controller,
    SeesObstacles,
    SeesPart,
    Stops,
    declares,
)
from mmtrack.sim.plant import Plant
from mmtrack.sim.scenario import Payload, Scenario

PICK_REACH = 0.02  # m: the gripper closes on the part only with the tool this close to it
STOP_REASON = (
    "no input within the limits kept the robot clear of the obstacles within the stop horizon"
)


def scenario_plant(robot: RobotModel, scenario: Scenario, config: Any) -> Plant:
    """The simulated robot of ``scenario``: slip and model mismatch built in."""
    return Plant(
        robot,
        config,
        scenario.slip.longitudinal,
        scenario.slip.lateral_gain,
        scenario.link_mass_scale,
        scenario.link_inertia_scale,
    )


@dataclass
class ScenarioRuntime:
    """Applies a :class:`Scenario` to one closed-loop run.

    Call :meth:`before_step` with the true state at every control instant: it fires
    the events due (obstacles appearing, perception of the part, payload attach/
    release), records clearances and collisions, and returns the measured state.
    :meth:`delayed` turns the controller's command into the one applied now.
    """

    scenario: Scenario
    robot: RobotModel
    plant: Plant
    controller: Controller
    reference: Reference
    rng: np.random.Generator
    events: list[dict[str, Any]] = field(default_factory=list)
    collisions: list[dict[str, Any]] = field(default_factory=list)
    known: list[Obstacle] = field(default_factory=list)  # the obstacles that have appeared
    stop_reason: str = STOP_REASON  # what a controlled stop is put down to

    def __post_init__(self) -> None:
        s, ref = self.scenario, self.reference
        self.part_offset = np.zeros(3)
        self.part_yaw = 0.0
        if s.part is not None and ref.grasp_window is not None:
            p = s.part
            self.part_offset = np.asarray(p.offset) + self.rng.normal(0.0, p.position_std, 3) * [
                1,
                1,
                0,
            ]
            self.part_yaw = p.yaw + self.rng.normal(0.0, p.yaw_std)
        self.retarget(ref)
        self._fired: set[str] = set()
        self._queue: deque[np.ndarray] = deque()
        self.spheres = robot_spheres(self.robot) if s.obstacles else None
        self.noise_std = s.noise.std(self.robot.n_arm)

    def retarget(self, reference: Reference) -> None:
        """The events' times from ``reference``'s windows (a replan moves them)."""
        s = self.scenario
        self.reference = reference
        grasp, place = reference.grasp_window, reference.place_window
        self.perceive_at = np.inf
        if s.part is not None and grasp is not None:
            self.perceive_at = max(0.0, grasp[0] - s.part.perceived_before)
        # the station carries the part's weight while the flange holds it in place during
        # the grasp window: the payload acts on the arm from the lift on
        self.attach_at = grasp[1] if (s.payload and grasp) else np.inf
        self.release_at = place[1] if (s.payload and place) else np.inf

    @property
    def stopped(self) -> bool:
        """Whether the controlled stop has been recorded (an event, from the next step on)."""
        return "stop" in self._fired

    def _once(self, key: str, t: float, due: float) -> bool:
        if key in self._fired or t + 1e-9 < due:
            return False
        self._fired.add(key)
        return True

    def before_step(self, t: float, x: np.ndarray) -> tuple[np.ndarray, float]:
        """Fire due events at time ``t`` [s]; return the measured state and the min clearance [m]."""
        s = self.scenario
        for j, obstacle in enumerate(s.obstacles):
            if self._once(f"obstacle{j}", t, obstacle.appears_at):
                self.events.append({"t": t, "event": "obstacle_appears", "name": obstacle.name})
                self.known.append(obstacle)
                if declares(self.controller, SeesObstacles):
                    self.controller.add_obstacle(obstacle)
        if self._once("perceive", t, self.perceive_at):
            assert s.part is not None and self.reference.grasp_window is not None
            noise = self.rng.normal(0.0, s.part.perception_noise_std, 3) * [1, 1, 0]
            perceived = self.part_offset + noise
            self.events.append(
                {
                    "t": t,
                    "event": "part_perceived",
                    "offset_m": perceived.tolist(),
                    "yaw_rad": self.part_yaw,
                }
            )
            if declares(self.controller, SeesPart):
                self.controller.set_part_offset(
                    perceived, self.part_yaw, t, self.reference.grasp_window
                )
        if s.payload is not None:
            self._payload_events(t, x, s.payload)
        stopped = self.controller.stopped_at if declares(self.controller, Stops) else None
        if stopped is not None and self._once("stop", t, stopped):
            self.events.append(
                {"t": stopped, "event": "controlled_stop", "reason": self.stop_reason}
            )
        clearance = self._clearance(t, x)
        measured = (
            x + self.rng.normal(0.0, 1.0, x.size) * self.noise_std if self.noise_std.any() else x
        )
        return measured, clearance

    def _payload_events(self, t: float, x: np.ndarray, payload: Payload) -> None:
        """The payload on the arm from the grasp window's end if the tool is then within
        ``PICK_REACH`` of the true part (else ``part_not_picked``), off it at the place's."""
        if self._once("attach", t, self.attach_at):
            miss = tool_to_part(self.robot, self.reference, self.part_offset, t, x)
            if miss > PICK_REACH:
                self._fired.add("release")  # nothing to let go of
                self.events.append({"t": t, "event": "part_not_picked", "distance_m": miss})
                return
            self._carry(t, "attach", payload.mass, payload.radius)
        if self._once("release", t, self.release_at):
            self._carry(t, "release", 0.0, payload.radius)

    def _carry(self, t: float, key: str, mass: float, radius: float) -> None:
        self.plant.set_payload(mass, radius)
        told = self.scenario.payload is not None and self.scenario.payload.known_to_controller
        if told and isinstance(self.controller, CarriesPayload):
            self.controller.set_payload(mass, radius)
        self.events.append({"t": t, "event": f"payload_{key}", "mass_kg": mass})

    def _clearance(self, t: float, x: np.ndarray) -> float:
        if self.spheres is None:
            return float("inf")
        L = self.plant.layout
        d = clearances(self.robot, self.spheres, self.scenario.obstacles, t, x[:3], x[L.q])
        if not np.isfinite(d).any():
            return float("inf")
        k, j = np.unravel_index(int(np.argmin(d)), d.shape)
        if d[k, j] < 0:
            sphere, obstacle = self.spheres.names[k], self.scenario.obstacles[j].name
            hit = {"t": t, "sphere": sphere, "obstacle": obstacle, "depth_m": float(-d[k, j])}
            self.collisions.append(hit)
        return float(d[k, j])

    def delayed(self, u: np.ndarray, u_initial: np.ndarray) -> np.ndarray:
        """The command applied now: ``u`` delayed by ``delay_periods`` control periods."""
        d = self.scenario.delay_periods
        if d == 0:
            return u
        if not self._queue:
            self._queue.extend([u_initial.copy()] * d)
        self._queue.append(u)
        return self._queue.popleft()

    def true_part_error(self, ee_positions: np.ndarray) -> np.ndarray:
        """End-effector distance [m] to the true part pose (reference EE + true offset), at
        the reference's first ``len(ee_positions)`` samples."""
        reference = self.reference.ee[: len(ee_positions), :3]
        return np.linalg.norm(ee_positions - reference - self.part_offset, axis=1)


def tool_to_part(
    robot: RobotModel, reference: Reference, part_offset: np.ndarray, t: float, x: np.ndarray
) -> float:
    """Distance [m] from the tool at the true state ``x`` to the true part at time ``t``
    (the reference's end effector there, moved by ``part_offset``)."""
    k = int(np.clip(np.rint((t - reference.t[0]) / reference.dt), 0, len(reference.t) - 1))
    q = x[StateLayout(robot.n_arm).q]
    tool = robot.ee_pose(x[:3], q).translation
    return float(np.linalg.norm(tool - reference.ee[k, :3] - part_offset))

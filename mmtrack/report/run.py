"""A run as a file holds it: the reference, the ``run/`` datasets and the root metadata.

:func:`run_datasets` lays a simulated :class:`~mmtrack.sim.loop.Run` out as those datasets,
so statistics computed before writing and after reading a file are the same by construction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mmtrack.config import from_dict, to_dict
from mmtrack.model.robot import Limits, RobotModel
from mmtrack.model.state import StateLayout
from mmtrack.model.trajectory import Reference
from mmtrack.sim.goal import NOT_REACHED, REACHED
from mmtrack.sim.loop import Run
from mmtrack.sim.metrics import ERROR_NAMES, ERROR_UNITS, SIGNED_ERRORS

Datasets = dict[str, tuple[np.ndarray, str | list[str], list[str]]]  # array, units, names


@dataclass(frozen=True)
class RunData:
    """A run file's content: the reference, the ``run/`` datasets and the root metadata
    (``limits``, ``controller``, ``scenario``, ``seed``, ``events``, ``collisions``, …)."""

    reference: Reference
    data: dict[str, np.ndarray]
    meta: dict[str, Any]

    @property
    def joints(self) -> tuple[str, ...]:
        return self.reference.joint_names

    @property
    def limits(self) -> Limits:
        return from_dict(Limits, self.meta["limits"], "limits")

    @property
    def events(self) -> list[dict[str, Any]]:
        return list(self.meta.get("events", []))

    @property
    def collisions(self) -> list[dict[str, Any]]:
        return list(self.meta.get("collisions", []))

    @property
    def goal_event(self) -> dict[str, Any] | None:
        """``goal_reached`` or ``goal_not_reached`` (:mod:`mmtrack.sim.goal`); None in files
        written before runs recorded it."""
        return next((e for e in self.events if e["event"] in (REACHED, NOT_REACHED)), None)


STATION_FOOTPRINT = (0.4, 0.4)  # m, a station's length and width when its file gives no size


def station_box(station: dict[str, Any]) -> tuple[np.ndarray, tuple[float, float, float]]:
    """Centre [m] and size [m] of the box a station (as ``scene`` records it) stands for:
    under its top surface at ``position``, down to the floor when no size is given."""
    length, width, height = station.get("size") or (*STATION_FOOTPRINT, station["position"][2])
    size = (float(length), float(width), float(height))
    centre = np.asarray(station["position"], dtype=float) - np.array([0.0, 0.0, size[2] / 2])
    return centre, size


def run_datasets(robot: RobotModel, run: Run) -> Datasets:
    """The ``run/`` group of ``run``: name → (array, units, column names)."""
    L = StateLayout(robot.n_arm)
    state_names, input_names = L.names(robot.joint_names)
    state_units, input_units = L.units()
    joints = list(robot.joint_names)
    twist = run.setpoint[:, L.twist]
    right, left = robot.wheel_speeds(twist[:, 0], twist[:, 1])
    return {
        "t": (run.t, "s", ["t"]),
        "state": (run.state, state_units, state_names),
        "command": (run.command, input_units, input_names),
        "base_twist_cmd": (twist, ["m/s", "rad/s"], ["v", "omega"]),
        "wheel_speed_cmd": (np.column_stack((right, left)), "rad/s", ["right", "left"]),
        "joint_position_setpoint": (run.setpoint[:, L.q], "rad", joints),
        "joint_velocity_setpoint": (run.setpoint[:, L.qd], "rad/s", joints),
        "torque_cmd": (run.command[:, L.tau], "N m", joints),
        "errors": (run.errors, list(ERROR_UNITS), list(ERROR_NAMES)),
        **{
            name: (values, list(SIGNED_ERRORS[name][1]), list(SIGNED_ERRORS[name][0]))
            for name, values in run.tracking.signed().items()
        },
        "min_clearance": (run.min_clearance, "m", ["min_clearance"]),
        "true_part_error": (run.true_part_error, "m", ["true_part_error"]),
        "controller_time": (run.controller_seconds, "s", ["controller_time"]),
        "solve_time": (run.solve_seconds, "s", ["solve_time"]),
        "iterations": (run.iterations, "1", ["iterations"]),
        "solver_ok": (run.ok.astype(np.int8), "1", ["solver_ok"]),
        "solver_status": (np.array(run.status, dtype=object), "", ["solver_status"]),
        "limit_usage": (run.limit_usage, "1", list(run.limit_usage_names)),
    }


def run_metadata(robot: RobotModel, run: Run) -> dict[str, Any]:
    """What the root of a run file records about the run itself (beside the job's config)."""
    return {
        "controller": run.controller,
        "robot": robot.name,
        "seed": run.seed,
        "limits": to_dict(robot.limits),
        "footprint_m": list(robot.config.base.size[:2]),  # base length, width
        "wall_s": run.wall_seconds,
        "events": run.events,
        "collisions": run.collisions,
        "limit_usage_columns": list(run.limit_usage_names),
    }


def run_data(robot: RobotModel, run: Run, meta: dict[str, Any]) -> RunData:
    """``run`` as its file will hold it (``meta``: the job's root metadata)."""
    data = {name: array for name, (array, _, _) in run_datasets(robot, run).items()}
    return RunData(run.reference, data, {**meta, **run_metadata(robot, run)})

"""What users take away from a run: command sequences and error series as tables.

A :class:`Table` is named columns with units. Command tables hold, per time
stamp, the base twist ``(v, ω)`` and wheel speeds, the arm torques and the
joint position/velocity set-points. Resampling to a robot's rate
(:func:`resample`) holds the torques (zero-order hold: exactly what the
simulated robot received), interpolates each joint's position set-point with the
cubic Hermite spline through its positions and velocities and takes the velocity
set-point as that spline's derivative (so ``dq/dt`` is ``qd`` at every resampled
stamp, and both are the samples at the controller's stamps), and interpolates
the base twist and the wheel speeds linearly (convex combinations of controller
samples: never beyond a limit the samples respect).

The run's statistics (errors, limits, scenario outcome, solver) are
:mod:`mmtrack.report.statistics`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from mmtrack.errors import UsageError
from mmtrack.model.trajectory import PHASES
from mmtrack.report.run import RunData
from mmtrack.sim.metrics import ERROR_NAMES, ERROR_UNITS, SIGNED_ERRORS

HOLD_PREFIXES = ("tau_",)
MAX_ROWS = 10_000_000  # a resampled table longer than this is a mistake (~1 GB of CSV)


@dataclass(frozen=True)
class Table:
    """Named columns of equal length, with units; a categorical column holds indices into
    its ``categories`` (``phase``: :data:`mmtrack.model.trajectory.PHASES`)."""

    columns: dict[str, np.ndarray]
    units: dict[str, str]
    categories: dict[str, tuple[str, ...]] = field(default_factory=dict)

    @property
    def length(self) -> int:
        return len(next(iter(self.columns.values())))


def command_table(run: RunData) -> Table:
    """Commands at the controller rate."""
    d, joints = run.data, run.joints
    cols: dict[str, np.ndarray] = {"t": d["t"]}
    units = {"t": "s"}
    for k, name in enumerate(("v", "omega")):
        cols[name] = d["base_twist_cmd"][:, k]
    units.update(v="m/s", omega="rad/s")
    for k, name in enumerate(("wheel_right", "wheel_left")):
        cols[name] = d["wheel_speed_cmd"][:, k]
        units[name] = "rad/s"
    for group, key, unit in (
        ("tau", "torque_cmd", "N m"),
        ("q", "joint_position_setpoint", "rad"),
        ("qd", "joint_velocity_setpoint", "rad/s"),
    ):
        for j, joint in enumerate(joints):
            cols[f"{group}_{joint}"] = d[key][:, j]
            units[f"{group}_{joint}"] = unit
    return Table(cols, units)


def error_table(run: RunData) -> Table:
    """Per-step tracking errors at the controller rate (SI units) with the phase of each step:
    the magnitudes, then (files since 0.3) the signed components, measured minus reference
    (:data:`mmtrack.sim.metrics.SIGNED_ERRORS`: EE in the world and the tool frame, its
    rotation vector, the base along and across the track and its heading), and the
    measured EE pose beside the reference one."""
    legend = ", ".join(f"{k} {name}" for k, name in enumerate(PHASES))
    units = {"t": "s", **dict(zip(ERROR_NAMES, ERROR_UNITS))}
    cols = {"t": run.data["t"]}
    for k, name in enumerate(ERROR_NAMES):
        cols[name] = run.data["errors"][:, k]
    signed = {name: run.data[name] for name in SIGNED_ERRORS if name in run.data}
    if signed:
        signed["ee_reference_pose"] = run.reference.ee
    for dataset, values in signed.items():
        names, unit_list = SIGNED_ERRORS["ee_pose" if dataset == "ee_reference_pose" else dataset]
        for j, (column, unit) in enumerate(zip(names, unit_list, strict=True)):
            cols[f"{dataset}_{column}"], units[f"{dataset}_{column}"] = values[:, j], unit
    cols["phase"], units["phase"] = run.reference.phase.astype(np.int64), f"index ({legend})"
    return Table(cols, units, {"phase": PHASES})


def resample(table: Table, rate: float) -> Table:
    """``table`` at ``rate`` [Hz]: torques held, joint set-points on their cubic Hermite
    spline (velocity its derivative), everything else interpolated linearly."""
    t = table.columns["t"]
    if not (math.isfinite(rate) and rate > 0):
        raise UsageError(f"--rate must be a positive number of Hz, got {rate}")
    if rate * (t[-1] - t[0]) > MAX_ROWS:
        raise UsageError(
            f"--rate {rate:g} Hz over {t[-1] - t[0]:.2f} s makes more than {MAX_ROWS:,} rows"
        )
    t_new = np.arange(0.0, t[-1] + 0.5 / rate, 1.0 / rate)
    t_new = t_new[t_new <= t[-1] + 1e-12]
    held = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, t.size - 1)
    cols: dict[str, np.ndarray] = {"t": t_new}
    for name, values in table.columns.items():
        if name == "t" or name in cols:
            continue
        velocity = f"qd_{name[2:]}" if name.startswith("q_") else None
        if velocity in table.columns:  # a joint: positions and velocities stay consistent
            spline = CubicHermiteSpline(t, values, table.columns[velocity])
            cols[name], cols[velocity] = spline(t_new), spline.derivative()(t_new)
        elif name.startswith(HOLD_PREFIXES) or name == "phase":
            cols[name] = values[held]
        else:
            cols[name] = np.interp(t_new, t, values)
    return Table({k: cols[k] for k in table.columns}, table.units, table.categories)


def ros_trajectory(table: Table, joints: tuple[str, ...]) -> dict[str, Any]:
    """A ``trajectory_msgs/JointTrajectory``-shaped dict for the arm, plus a base twist list."""

    def stamp(t: float) -> dict[str, int]:
        sec, nanosec = divmod(round(t * 1e9), 1_000_000_000)
        return {"sec": int(sec), "nanosec": int(nanosec)}

    c = table.columns
    points = []
    for k, t in enumerate(c["t"]):
        points.append(
            {
                "positions": [float(c[f"q_{j}"][k]) for j in joints],
                "velocities": [float(c[f"qd_{j}"][k]) for j in joints],
                "effort": [float(c[f"tau_{j}"][k]) for j in joints],
                "time_from_start": stamp(float(t)),
            }
        )
    twists = [
        {
            "time_from_start": stamp(float(t)),
            "twist": {
                "linear": {"x": float(c["v"][k]), "y": 0.0, "z": 0.0},
                "angular": {"x": 0.0, "y": 0.0, "z": float(c["omega"][k])},
            },
        }
        for k, t in enumerate(c["t"])
    ]
    return {
        "joint_trajectory": {
            "header": {"frame_id": "base_link"},
            "joint_names": list(joints),
            "points": points,
        },
        "base_twist": twists,
    }

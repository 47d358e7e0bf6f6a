"""What users take away from a run: command sequences and error reports.

A :class:`Table` is named columns with units. Command tables hold, per time
stamp, the base twist ``(v, ω)`` and wheel speeds, the arm torques and the
joint position/velocity set-points. Resampling to a robot's rate
(:func:`resample`) holds the torques (zero-order hold: exactly what the
simulated robot received) and interpolates linearly the set-points, the base
twist and the wheel speeds; both are convex combinations of controller samples,
so a resampled command never exceeds a limit the samples respect.

The error report (:func:`error_report`) is the stable, documented JSON summary
(schema ``mmtrack-report/1``); see the README for its keys.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mmtrack.errors import InputError
from mmtrack.model.state import StateLayout
from mmtrack.model.trajectory import PHASES, Reference

REPORT_SCHEMA = "mmtrack-report/1"
HOLD_PREFIXES = ("tau_",)


@dataclass(frozen=True)
class Table:
    """Named columns of equal length, with units."""

    columns: dict[str, np.ndarray]
    units: dict[str, str]

    @property
    def length(self) -> int:
        return len(next(iter(self.columns.values())))


@dataclass(frozen=True)
class RunData:
    """A run file's content: the reference, the ``run/`` datasets and the root metadata."""

    reference: Reference
    data: dict[str, np.ndarray]
    meta: dict[str, Any]

    @property
    def joints(self) -> tuple[str, ...]:
        return self.reference.joint_names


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
    """Per-step tracking errors at the controller rate (SI units) with the phase of each step."""
    names = ("ee_position", "ee_orientation", "base_position", "base_heading", "joint_max")
    units = {
        "t": "s",
        "ee_position": "m",
        "ee_orientation": "rad",
        "base_position": "m",
        "base_heading": "rad",
        "joint_max": "rad",
        "phase": "index into phases",
    }
    cols = {"t": run.data["t"]}
    for k, name in enumerate(names):
        cols[name] = run.data["errors"][:, k]
    cols["phase"] = run.reference.phase.astype(np.int64)
    return Table(cols, units)


def resample(table: Table, rate: float) -> Table:
    """``table`` at ``rate`` [Hz]: torques held, everything else interpolated linearly."""
    if not rate > 0:
        raise InputError(f"--rate must be positive, got {rate}")
    t = table.columns["t"]
    t_new = np.arange(0.0, t[-1] + 0.5 / rate, 1.0 / rate)
    t_new = t_new[t_new <= t[-1] + 1e-12]
    held = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, t.size - 1)
    cols: dict[str, np.ndarray] = {"t": t_new}
    for name, values in table.columns.items():
        if name == "t":
            continue
        if name.startswith(HOLD_PREFIXES) or name == "phase":
            cols[name] = values[held]
        else:
            cols[name] = np.interp(t_new, t, values)
    return Table(cols, table.units)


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


def _error_stats(errors: np.ndarray) -> dict[str, float]:
    if errors.size == 0:
        return {}
    mm, deg = 1e3, float(np.degrees(1.0))

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.mean(x**2)))

    e = errors
    return {
        "ee_pos_rms_mm": mm * rms(e[:, 0]),
        "ee_pos_max_mm": mm * float(e[:, 0].max()),
        "ee_rot_rms_deg": deg * rms(e[:, 1]),
        "ee_rot_max_deg": deg * float(e[:, 1].max()),
        "base_pos_rms_mm": mm * rms(e[:, 2]),
        "base_pos_max_mm": mm * float(e[:, 2].max()),
        "base_heading_max_deg": deg * float(e[:, 3].max()),
        "joint_err_max_deg": deg * float(e[:, 4].max()),
    }


def limit_usage(run: RunData) -> dict[str, np.ndarray]:
    """Usage (fraction of the limit) per actuator and per sample."""
    lim, d = run.meta["limits"], run.data
    L = StateLayout(len(run.joints))
    twist, base_input = d["state"][:, L.twist], d["command"][:, L.base_input]
    tau, qd = d["command"][:, L.tau], d["state"][:, L.qd]
    out = {
        "base_v": np.abs(twist[:, 0]) / lim["base_v"],
        "base_omega": np.abs(twist[:, 1]) / lim["base_omega"],
        "base_v_dot": np.abs(base_input[:, 0]) / lim["base_v_dot"],
        "base_omega_dot": np.abs(base_input[:, 1]) / lim["base_omega_dot"],
        "wheel_speed": np.abs(d["wheel_speed_cmd"]).max(axis=1) / lim["wheel_speed"],
    }
    for j, joint in enumerate(run.joints):
        out[f"joint_torque:{joint}"] = np.abs(tau[:, j]) / lim["joint_torque"][j]
        out[f"joint_velocity:{joint}"] = np.abs(qd[:, j]) / lim["joint_velocity"][j]
    return out


def error_report(run: RunData) -> dict[str, Any]:
    """The stable JSON error report of a run (schema ``mmtrack-report/1``)."""
    ref, d = run.reference, run.data
    errors = d["errors"]
    dt = float(ref.dt)
    window = np.zeros(len(errors), dtype=bool)
    if ref.grasp_window is not None:
        window = (d["t"] >= ref.grasp_window[0]) & (d["t"] <= ref.grasp_window[1])
    usage = limit_usage(run)
    ms = 1e3 * d["controller_time"]
    ok = d["solver_ok"].astype(bool)
    return {
        "schema": REPORT_SCHEMA,
        "run": {
            "controller": run.meta.get("summary", {}).get("controller", ""),
            "robot": run.meta.get("robot", ""),
            "source": run.meta.get("source", ""),
            "input_sha256": run.meta.get("input_sha256", ""),
            "duration_s": float(d["t"][-1] - d["t"][0]),
            "steps": int(d["t"].size),
            "dt_s": dt,
            "grasp_window_s": ref.grasp_window,
        },
        "all": _error_stats(errors),
        "grasp": _error_stats(errors[window]),
        "phases": {
            phase: _error_stats(errors[ref.phase == k])
            for k, phase in enumerate(PHASES)
            if (ref.phase == k).any()
        },
        "limits": {
            name: {
                "peak_pct": 100 * float(u.max()),
                "time_above_90pct_s": dt * int((u > 0.9).sum()),
            }
            for name, u in usage.items()
        },
        "violations": {
            "count": int(sum(u.max() > 1 + 1e-9 for u in usage.values())),
            "limits": sorted(n for n, u in usage.items() if u.max() > 1 + 1e-9),
        },
        "solver": {
            "median_ms": float(np.median(ms)),
            "p95_ms": float(np.percentile(ms, 95)),
            "max_ms": float(ms.max()),
            "failures": int((~ok).sum()),
            "iterations_median": float(np.median(d["iterations"])),
        },
    }


COMPARE_COLUMNS = (
    ("run", "", lambda r, name: name),
    ("controller", "", lambda r, name: r["run"]["controller"]),
    ("ee_pos_rms_mm", "mm", lambda r, name: r["all"]["ee_pos_rms_mm"]),
    ("ee_pos_max_mm", "mm", lambda r, name: r["all"]["ee_pos_max_mm"]),
    ("grasp_ee_pos_max_mm", "mm", lambda r, name: r["grasp"].get("ee_pos_max_mm", float("nan"))),
    ("base_pos_max_mm", "mm", lambda r, name: r["all"]["base_pos_max_mm"]),
    ("ctrl_median_ms", "ms", lambda r, name: r["solver"]["median_ms"]),
    ("ctrl_p95_ms", "ms", lambda r, name: r["solver"]["p95_ms"]),
    ("qp_failures", "", lambda r, name: r["solver"]["failures"]),
    ("violations", "", lambda r, name: r["violations"]["count"]),
)


def compare_rows(reports: list[tuple[str, dict[str, Any]]]) -> list[dict[str, Any]]:
    """One row per run with the headline figures (for ``mmtrack compare``)."""
    return [{col: fn(report, name) for col, _, fn in COMPARE_COLUMNS} for name, report in reports]

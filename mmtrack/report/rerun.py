"""A run as a Rerun recording (``.rrd``), through ``rerun-sdk`` (the one module that imports
it; ``pip install 'mmtrack[viz]'``): the 3D replay and the series on one timeline.

Timeline ``time`` (the run's time from 0 [s]). Entities (world frame, z up, metres):

- ``world/robot/spheres``: the robot's collision spheres (the links), every control period;
- ``world/robot/arm``: the arm's joint origins as one line strip (a skeleton of the links);
- ``world/robot/base``: the base footprint (a box, its transform every period);
- ``world/reference/ee_trail``, ``world/measured/ee_trail``: the end effector's path of the
  reference and the simulated one (static), and ``world/measured/ee`` its point in time;
- ``world/obstacles/<name>``: each obstacle from when it appears (moving ones move);
- ``world/part``, ``world/stations/<name>``: the plan's part and stations (static);
- ``errors/<name>``: the error series [mm for positions, deg for angles];
- ``limits/<name>``: the usage of every limit [%];
- ``clearance``: the minimum clearance to the obstacles [mm] (runs with obstacles).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from mmtrack.errors import IOFailure, UsageError
from mmtrack.io.atomic import atomic_path
from mmtrack.model.collision import Obstacle, robot_spheres, sphere_centres
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout
from mmtrack.report.rosbag import run_obstacles
from mmtrack.report.run import RunData, station_box
from mmtrack.report.statistics import limit_usage
from mmtrack.sim.metrics import ERROR_NAMES, ERROR_UNITS

BLUE, ORANGE, RED, GREEN, GRAY = (
    (31, 119, 180), (255, 127, 14), (214, 39, 40), (44, 160, 44), (127, 127, 127),
)  # fmt: skip


def _rerun() -> Any:
    try:
        import rerun
    except ImportError as exc:
        raise UsageError("--format rerun needs rerun-sdk: pip install 'mmtrack[viz]'") from exc
    return rerun


def write_recording(robot: RobotModel, run: RunData, path: Path, overwrite: bool = False) -> int:
    """Write ``run`` as a Rerun recording at ``path`` (atomic); the number of entities."""
    rr = _rerun()
    run_id = f"{run.meta.get('input_sha256', '')[:16]}-{run.meta.get('seed', 0)}"
    recording = rr.RecordingStream("mmtrack", recording_id=run_id, send_properties=False)
    with atomic_path(path, overwrite) as tmp:
        try:
            recording.save(tmp)
            entities = _log(rr, recording, robot, run)
            recording.flush()
            recording.disconnect()
        except (OSError, RuntimeError, ValueError) as exc:
            raise IOFailure(f"{path}: cannot write the recording ({exc})") from exc
    return entities


def _log(rr: Any, rec: Any, robot: RobotModel, run: RunData) -> int:
    t = run.data["t"]
    time = [rr.TimeColumn("time", duration=t)]
    K = len(t)
    count = 0
    robot_columns, ee = _robot_columns(rr, robot, run)
    for entity, columns in robot_columns:
        rec.send_columns(entity, indexes=time, columns=columns)
        count += 1
    for entity, archetype in _static(rr, run, ee):
        rec.log(entity, archetype, static=True)
        count += 1
    for index, obstacle in enumerate(run_obstacles(run)):
        count += _log_obstacle(rr, rec, t, index, obstacle)
    errors = run.data["errors"]
    for j, (name, unit) in enumerate(zip(ERROR_NAMES, ERROR_UNITS)):
        scale, shown = (
            (1e3, "mm") if unit == "m" else (180 / math.pi, "deg") if unit == "rad" else (1.0, unit)
        )
        rec.send_columns(
            f"errors/{name}_{shown}",
            indexes=time,
            columns=rr.Scalars.columns(scalars=scale * errors[:, j]),
        )
        count += 1
    for name, usage in limit_usage(run).items():
        if len(usage) == K:
            rec.send_columns(
                f"limits/{name.replace(':', '/')}",
                indexes=time,
                columns=rr.Scalars.columns(scalars=100 * usage),
            )
            count += 1
    clearance = run.data.get("min_clearance")
    if clearance is not None and np.isfinite(clearance).any():
        rec.send_columns(
            "clearance",
            indexes=time,
            columns=rr.Scalars.columns(
                scalars=1e3 * np.where(np.isfinite(clearance), clearance, np.nan)
            ),
        )
        count += 1
    return count


def _robot_columns(
    rr: Any, robot: RobotModel, run: RunData
) -> tuple[list[tuple[str, Any]], np.ndarray]:
    """The robot's moving parts, one row per control period, and the end effector's world
    positions (K, 3) [m] (one forward kinematics per period serves both)."""
    L = StateLayout(robot.n_arm)
    state = run.data["state"]
    spheres = robot_spheres(robot)
    K, S = len(state), len(spheres.radii)
    centres = np.empty((K, S, 3))
    arm = np.empty((K, robot.n_arm + 1, 3))
    joints = [robot.model.getJointId(name) for name in robot.joint_names]
    chain = [robot.model.parents[joints[0]], *joints[1:]]  # the arm's mount, then its joints
    for k in range(K):
        centres[k] = sphere_centres(robot, spheres, state[k, L.pose], state[k, L.q])[0]
        arm[k, :-1] = [robot.data.oMi[j].translation for j in chain]  # kinematics done above
        arm[k, -1] = robot.data.oMf[robot.ee_frame_id].translation
    half = np.array([*robot.config.base.size[:2], 0.05]) / 2
    theta = state[:, 2]
    quaternions = np.column_stack([np.zeros((K, 2)), np.sin(theta / 2), np.cos(theta / 2)])
    translation = np.column_stack([state[:, 0], state[:, 1], np.full(K, half[2])])
    ee = arm[:, -1].copy()
    columns = [
        (
            "world/robot/spheres",
            rr.Points3D.columns(
                positions=centres.reshape(-1, 3), radii=np.tile(spheres.radii, K)
            ).partition([S] * K),
        ),
        ("world/robot/arm", rr.LineStrips3D.columns(strips=list(arm)).partition([1] * K)),
        (
            "world/robot/base",
            rr.Transform3D.columns(translation=translation, quaternion=quaternions),
        ),
        ("world/measured/ee", rr.Points3D.columns(positions=ee).partition([1] * K)),
    ]
    return columns, ee


def _static(rr: Any, run: RunData, ee: np.ndarray) -> list[tuple[str, Any]]:
    ref = run.reference
    out = [
        (
            "world/reference/ee_trail",
            rr.LineStrips3D([ref.ee[:, :3]], colors=[ORANGE], radii=[0.004]),
        ),
        ("world/measured/ee_trail", rr.LineStrips3D([ee], colors=[BLUE], radii=[0.004])),
    ]
    footprint = run.meta.get("footprint_m")
    if footprint:
        out.append(
            (
                "world/robot/base/footprint",
                rr.Boxes3D(half_sizes=[[footprint[0] / 2, footprint[1] / 2, 0.025]], colors=[GRAY]),
            )
        )
    scene = run.meta.get("scene") or {}
    part = (scene.get("part") or {}).get("position")
    if part is None and ref.grasp_window is not None:  # files before the scene: EE mid-grasp
        part = ref.ee[int(np.searchsorted(ref.t, np.mean(ref.grasp_window))), :3]
    if part is not None:
        out.append(("world/part", rr.Boxes3D(half_sizes=[[0.02] * 3], centers=[part], colors=[GREEN], labels=["part (planned)"])))  # fmt: skip
    for station in scene.get("stations", []):
        centre, size = station_box(station)
        entity = f"world/stations/{_entity_name(station['name'])}"
        out.append((entity, rr.Boxes3D(sizes=[size], centers=[centre], colors=[GRAY], labels=[station["name"]])))  # fmt: skip
    return out


def _log_obstacle(rr: Any, rec: Any, t: np.ndarray, index: int, obstacle: Obstacle) -> int:
    shown = t >= obstacle.appears_at - 1e-9
    if not shown.any():
        return 0
    entity = f"world/obstacles/{index}_{_entity_name(obstacle.name)}"
    times = t[shown]
    centre = np.asarray(obstacle.position) + (times - obstacle.appears_at)[:, None] * np.asarray(
        obstacle.velocity
    )
    yaw = [0.0, 0.0, math.sin(obstacle.yaw / 2), math.cos(obstacle.yaw / 2)]
    if obstacle.shape == "sphere":
        shape = rr.Ellipsoids3D(
            half_sizes=[[obstacle.radius] * 3], colors=[RED], labels=[obstacle.name]
        )
    elif obstacle.shape == "cylinder":  # our origin is the base circle's centre, rerun's the middle
        shape = rr.Cylinders3D(
            lengths=[obstacle.height],
            radii=[obstacle.radius],
            centers=[[0, 0, obstacle.height / 2]],
            colors=[RED],
            labels=[obstacle.name],
        )
    else:
        shape = rr.Boxes3D(
            sizes=[obstacle.size], quaternions=[yaw], colors=[RED], labels=[obstacle.name]
        )
    rec.set_time("time", duration=float(times[0]))
    rec.log(entity, shape)
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn("time", duration=times)],
        columns=rr.Transform3D.columns(translation=centre),
    )
    return 1


def _entity_name(name: str) -> str:
    return "".join(c if c.isalnum() or c in "_-" else "_" for c in name) or "obstacle"

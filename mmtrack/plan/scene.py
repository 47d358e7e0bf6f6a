"""The plan's scene: the part to pick and the stations, from the plan file's metadata,
and the range every plan number must lie in."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import pinocchio as pin

from mmtrack.errors import InputError
from mmtrack.model.trajectory import Part, Pose, Station
from mmtrack.plan.files import RawPlan

MAX_MAGNITUDE = 1e6
"""Largest absolute plan value [m, rad, s, kg] (1000 km, 11 days): beyond it the maths
loses every digit that matters (float spacing at 1e16 m is 2 m)."""


def in_range(value: float) -> bool:
    return math.isfinite(value) and abs(value) <= MAX_MAGNITUDE


def _pose(data: Any, where: str) -> Pose:
    if not isinstance(data, Mapping) or "position" not in data:
        raise InputError(f"{where}: expected a mapping with 'position' (and 'rpy')")
    unknown = sorted(set(data) - {"position", "rpy", "mass", "name", "size"})
    if unknown:
        raise InputError(f"{where}: unknown key '{unknown[0]}'")
    position = _vector(data["position"], 3, f"{where}.position")
    rpy = _vector(data.get("rpy", [0.0, 0.0, 0.0]), 3, f"{where}.rpy")
    return Pose(position, rpy)  # type: ignore[arg-type]


def _vector(value: Any, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, list | tuple) or len(value) != n:
        raise InputError(f"{where}: expected {n} numbers, got {value!r}")
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise InputError(f"{where}: expected {n} numbers, got {value!r}") from None
    if not all(in_range(v) for v in out):
        shown = ", ".join(f"{v:.6g}" for v in out)
        raise InputError(
            f"{where}: values must be finite and within ±{MAX_MAGNITUDE:g}, got [{shown}]"
        )
    return out


def part(raw: RawPlan, closing_pose: pin.SE3 | None) -> Part | None:
    """The part of the metadata, else the end-effector pose where the gripper closes (also
    when the metadata gives only the part's ``mass``)."""
    data = raw.metadata.get("part")
    mass = data.get("mass") if isinstance(data, Mapping) else None
    if mass is not None and (
        isinstance(mass, bool)
        or not isinstance(mass, int | float)
        or mass < 0
        or not in_range(mass)
    ):
        raise InputError(f"{raw.source}: part.mass must be a non-negative number, got {mass!r}")
    mass = None if mass is None else float(mass)
    if data is not None and not (isinstance(data, Mapping) and set(data) <= {"mass"}):
        return Part(_pose(data, f"{raw.source}: part"), mass)
    if closing_pose is None:
        if data is not None:
            raise InputError(f"{raw.source}: part has no position and the gripper never closes")
        return None
    x, y, z = (float(v) for v in closing_pose.translation)
    roll, pitch, yaw = (float(v) for v in pin.rpy.matrixToRpy(closing_pose.rotation))
    return Part(Pose((x, y, z), (roll, pitch, yaw)), mass)


def stations(raw: RawPlan) -> tuple[Station, ...]:
    stations_raw = raw.metadata.get("stations", [])
    if not isinstance(stations_raw, list):
        raise InputError(f"{raw.source}: stations must be a list")
    stations = []
    for k, st in enumerate(stations_raw):
        where = f"{raw.source}: stations[{k}]"
        pose = _pose(st, where)
        size = None if st.get("size") is None else _vector(st["size"], 3, f"{where}.size")
        if size is not None and min(size) <= 0.0:
            raise InputError(f"{where}.size: expected 3 positive lengths [m], got {list(size)}")
        name = str(st.get("name", f"station{k}"))
        stations.append(Station(name, pose, None if size is None else (size[0], size[1], size[2])))
    return tuple(stations)

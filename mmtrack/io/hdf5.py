"""HDF5 files of mmtrack (the only module that imports h5py).

Schema ``mmtrack/2`` (``mmtrack/1`` files are read too); ``kind`` is ``reference``
(``mmtrack plan``), ``run`` (``mmtrack simulate``) or ``export``:

* root attributes: ``schema``, ``kind``, ``mmtrack_version``, ``versions``
  (JSON: python, numpy, scipy, pin, toppra, casadi, h5py), ``command_line``,
  ``input_sha256`` (of the input file), ``seed``, ``robot``, ``source``, ``controller``,
  ``wall_s`` (run wall time [s]), and JSON: ``config`` (resolved config), ``limits``
  (robot limits used, SI units), ``scenario``, ``events`` and ``collisions`` (of the run),
  ``footprint_m`` (base length and width [m]);
* group ``reference/``: one dataset per quantity, time along axis 0, each
  with ``units`` and ``names`` (column names) attributes, gzip, chunked along
  time; group attributes ``dt``, ``grasp_window``, ``place_window`` [s]
  (NaN when absent), ``phases`` (names of the ``phase`` indices);
* group ``plan/``: the source plan rows (``base``, ``q``, ``gripper``,
  ``phase``), so a file is self-contained;
* group ``run/`` (run files): ``t``, ``state``, ``command`` (applied input),
  ``base_twist_cmd`` (v, ω), ``wheel_speed_cmd``, ``joint_position_setpoint``,
  ``joint_velocity_setpoint``, ``torque_cmd``, ``errors``, ``min_clearance``,
  ``true_part_error``, ``controller_time``, ``solve_time``, ``iterations``,
  ``solver_ok``, ``solver_status``;
* group ``summary/``: attribute ``json``: the job's summary (run files: the run statistics,
  :mod:`mmtrack.report.statistics`).

``kind = export`` files (``mmtrack export --format hdf5``) hold one group per
exported table (``commands/``, ``errors/``), one dataset per column with its
``units``, and the error report in ``summary/``.
"""

from __future__ import annotations

import io
import json
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from mmtrack import __version__
from mmtrack.errors import IOFailure
from mmtrack.io import file_schema as schema
from mmtrack.io.hdf5_guard import check_file
from mmtrack.io.text import to_json
from mmtrack.model.trajectory import PHASES, Plan, Reference

SCHEMA = "mmtrack/2"
READABLE = ("mmtrack/1", SCHEMA)  # mmtrack/1: run facts only in the summary (see _upgrade)
STRING_ATTRIBUTES = (  # root attributes written as text (empty when the metadata lacks one)
    "command_line",
    "input_sha256",
    "robot",
    "source",
    "controller",
    "controller_config",
)
JSON_ATTRIBUTES = (
    "config",
    "limits",
    "scenario",
    "events",
    "collisions",
    "footprint_m",
    "limit_usage_columns",
    "scene",
)
INTERPOLATION = (
    "samples exact at t (uniform, period dt; the settle samples hold the final state at "
    "rest); between samples the retimed motion follows TOPP-RA's law smoothed for the jerk "
    "limits (piecewise-linear path acceleration); the input over a period is the mean of "
    "its two end samples; interpolate linearly or hold, not with a spline (it overshoots "
    "the limits)"
)
ROBOT_RECORD = ("config", "urdf")  # group robot/: the robot YAML (JSON) and the URDF text
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"

_AXES3 = ["x", "y", "theta"]
Units = str | list[str]  # one unit for every column, or one per column


def _columns(ref_names: tuple[str, ...]) -> dict[str, tuple[Units, list[str]]]:
    joints = list(ref_names)
    return {
        "t": ("s", ["t"]),
        "s": ("1", ["s"]),
        "base": (["m", "m", "rad"], _AXES3),
        "v": ("m/s", ["v"]),
        "omega": ("rad/s", ["omega"]),
        "v_dot": ("m/s^2", ["v_dot"]),
        "omega_dot": ("rad/s^2", ["omega_dot"]),
        "q": ("rad", joints),
        "qd": ("rad/s", joints),
        "qdd": ("rad/s^2", joints),
        "tau": ("N m", joints),
        "ee": (["m"] * 3 + ["1"] * 4, ["x", "y", "z", "qx", "qy", "qz", "qw"]),
        "wheel_speed": ("rad/s", ["right", "left"]),
        "gripper": ("1", ["gripper"]),
        "phase": ("1", ["phase"]),
    }


def _write_dataset(
    group: h5py.Group, name: str, data: np.ndarray, units: Units, names: list[str]
) -> None:
    """One dataset with its column ``names`` and units: ``units`` the one unit of every
    column, or one per column; ``column_units`` (JSON) always one per column."""
    data = np.asarray(data)
    chunks = (min(len(data), 1024), *data.shape[1:]) if data.size else None
    ds = group.create_dataset(name, data=data, compression="gzip", chunks=chunks)
    per_column = list(units) if isinstance(units, list) else [units] * len(names)
    ds.attrs["units"] = per_column[0] if len(set(per_column)) == 1 else ", ".join(per_column)
    ds.attrs["column_units"] = json.dumps(per_column)
    ds.attrs["names"] = json.dumps(names)


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for package in ("numpy", "scipy", "pin", "toppra", "casadi", "h5py"):
        try:
            out[package] = version(package)
        except PackageNotFoundError:
            out[package] = "not installed"
    return out


def _write_root(f: h5py.File, kind: str, meta: dict[str, Any]) -> None:
    f.attrs["schema"] = SCHEMA
    f.attrs["kind"] = kind
    f.attrs["mmtrack_version"] = __version__
    f.attrs["versions"] = json.dumps(_versions())
    for key in STRING_ATTRIBUTES:
        f.attrs[key] = str(meta.get(key, ""))
    f.attrs["seed"] = int(meta.get("seed", 0))
    f.attrs["wall_s"] = float(meta.get("wall_s", 0.0))
    for key in JSON_ATTRIBUTES:
        value = meta.get(key, {} if key in ("config", "limits", "scenario") else [])
        f.attrs[key] = to_json(value).rstrip()
    f.create_group("summary").attrs["json"] = to_json(meta.get("summary", {})).rstrip()
    if all(f"robot_{key}" in meta for key in ROBOT_RECORD):  # datasets: no 64 KiB limit
        group = f.create_group("robot")
        for key in ROBOT_RECORD:
            ds = group.create_dataset(key, data=str(meta[f"robot_{key}"]).encode("utf-8"))
            ds.attrs["names"], ds.attrs["units"] = json.dumps([key]), ""  # UTF-8 text
            ds.attrs["column_units"] = json.dumps([""])


def _write_reference_group(f: h5py.File, reference: Reference) -> None:
    g = f.create_group("reference")
    g.attrs["dt"] = reference.dt
    g.attrs["phases"] = json.dumps(list(PHASES))
    g.attrs["interpolation"] = INTERPOLATION
    for key in ("grasp_window", "place_window"):
        window = getattr(reference, key)
        g.attrs[key] = np.array(window if window is not None else (np.nan, np.nan))
    g.attrs["usage"] = json.dumps(reference.usage)
    for name, (units, names) in _columns(reference.joint_names).items():
        _write_dataset(g, name, getattr(reference, name), units, names)


def _write_plan_group(f: h5py.File, plan: Plan) -> None:
    p = f.create_group("plan")
    _write_dataset(p, "base", plan.base, ["m", "m", "rad"], _AXES3)
    _write_dataset(p, "q", plan.q, "rad", list(plan.joint_names))
    _write_dataset(p, "gripper", plan.gripper, "1", ["gripper"])
    phase = np.array([PHASES.index(x) for x in plan.phase], np.int8)
    _write_dataset(p, "phase", phase, "1", ["phase"])


def write_reference(path: Path, reference: Reference, plan: Plan, meta: dict[str, Any]) -> None:
    """Write a retimed reference (and its source plan) to ``path`` (opened fresh)."""
    try:
        with h5py.File(path, "w") as f:
            _write_root(f, "reference", meta)
            _write_reference_group(f, reference)
            _write_plan_group(f, plan)
    except OSError as exc:
        raise IOFailure(f"{path}: cannot write HDF5 ({exc})") from exc


def write_run(
    path: Path,
    reference: Reference,
    datasets: dict[str, tuple[np.ndarray, Units, list[str]]],
    meta: dict[str, Any],
    plan: Plan | None = None,
) -> None:
    """Write a simulated run: root metadata, ``reference/``, ``run/`` (``datasets``:
    name → (array, units, column names)), ``summary/`` and, if given, ``plan/``."""
    try:
        with h5py.File(path, "w") as f:
            _write_root(f, "run", meta)
            _write_reference_group(f, reference)
            if plan is not None:
                _write_plan_group(f, plan)
            g = f.create_group("run")
            for name, (data, units, names) in datasets.items():
                if data.dtype.kind in "OU":
                    data = data.astype(h5py.string_dtype())
                _write_dataset(g, name, data, units, names)
    except OSError as exc:
        raise IOFailure(f"{path}: cannot write HDF5 ({exc})") from exc


def write_export(
    path: Path,
    tables: dict[str, tuple[dict[str, np.ndarray], dict[str, str]]],
    report: dict[str, Any] | None,
    meta: dict[str, Any],
) -> None:
    """Write exported tables (group per table, one dataset per column) and the report."""
    try:
        with h5py.File(path, "w") as f:
            _write_root(f, "export", {**meta, "summary": report or {}})
            for group_name, (columns, units) in tables.items():
                g = f.create_group(group_name)
                for name, data in columns.items():
                    _write_dataset(g, name, np.asarray(data), units.get(name, ""), [name])
    except OSError as exc:
        raise IOFailure(f"{path}: cannot write HDF5 ({exc})") from exc


def _label(path: Path | bytes, name: str | None) -> str:
    return name or ("<stdin>" if isinstance(path, bytes) else str(path))


def _open(path: Path | bytes, name: str | None = None) -> h5py.File:
    """Open an mmtrack file from a path, or from its bytes (stdin) named ``name``."""
    label = _label(path, name)
    try:
        f = h5py.File(io.BytesIO(path) if isinstance(path, bytes) else path, "r")
    except FileNotFoundError as exc:
        raise IOFailure(f"{label}: no such file") from exc
    except OSError as exc:
        raise IOFailure(f"{label}: not an HDF5 file or truncated ({exc})") from exc
    try:
        schema = f.attrs.get("schema")
        if schema is None:
            raise IOFailure(f"{label}: not an mmtrack file (no schema attribute)")
        if not isinstance(schema, str) or schema not in READABLE:
            raise IOFailure(
                f"{label}: schema {str(schema)[:40]!r}, this mmtrack reads {', '.join(READABLE)}"
            )
        check_file(f, label)
    except IOFailure:
        f.close()
        raise
    except (OSError, ValueError, TypeError) as exc:  # an attribute h5py cannot decode
        f.close()
        raise IOFailure(f"{label}: damaged mmtrack file ({exc})") from exc
    return f


def _group_arrays(label: str, g: h5py.Group, names: Any, group: str) -> dict[str, np.ndarray]:
    """The datasets ``names`` of group ``g`` (each one must be there)."""
    missing = [name for name in names if name not in g or not isinstance(g[name], h5py.Dataset)]
    if missing:
        raise IOFailure(f"{label}: damaged file, no dataset {group}/{missing[0]}")
    return {name: g[name][()] for name in names}


def _reference(label: str, g: h5py.Group) -> Reference:
    """The ``reference/`` group, checked against the schema (:mod:`mmtrack.io.file_schema`)."""
    if "q" not in g:
        raise IOFailure(f"{label}: damaged file, no dataset reference/q")
    joints = schema.joint_names(label, g["q"].attrs.get("names"))
    arrays = _group_arrays(label, g, schema.REFERENCE, "reference")
    K = schema.sample_count(arrays)
    schema.check_arrays(label, "reference", arrays, schema.REFERENCE, {"K": K, "n": len(joints)})
    dt = schema.check_timing(label, arrays["t"], g.attrs.get("dt"))
    schema.check_codes(label, arrays["gripper"], arrays["phase"], len(PHASES))
    usage = json.loads(g.attrs["usage"])
    if not isinstance(usage, dict):
        raise IOFailure(f"{label}: the reference usage attribute is not a mapping")
    return Reference(
        dt=dt,
        joint_names=joints,
        usage=usage,
        grasp_window=schema.window(label, "grasp_window", g.attrs.get("grasp_window")),
        place_window=schema.window(label, "place_window", g.attrs.get("place_window")),
        **arrays,
    )


def read_reference(path: Path | bytes, name: str | None = None) -> tuple[Reference, dict[str, Any]]:
    """Read the reference of an mmtrack file (path, or bytes named ``name``); also its root metadata."""
    label = _label(path, name)
    with _open(path, name) as f:
        if "reference" not in f:
            raise IOFailure(f"{label}: no reference group")
        try:
            reference = _reference(label, f["reference"])
            meta = _root_meta(label, f)
            for key in JSON_ATTRIBUTES:
                if key in meta:
                    meta[key] = json.loads(meta[key])
            meta["summary"] = json.loads(f["summary"].attrs["json"])
            for key in ROBOT_RECORD if "robot" in f else ():
                meta[f"robot_{key}"] = f["robot"][key][()].decode("utf-8")
            if meta["schema"] == "mmtrack/1":
                _upgrade(meta)
        except (KeyError, ValueError, TypeError, OSError) as exc:
            raise IOFailure(f"{label}: incomplete or damaged mmtrack file ({exc})") from exc
    return reference, meta


TEXT_ATTRIBUTES = ("schema", "kind", *STRING_ATTRIBUTES, *JSON_ATTRIBUTES)


def _root_meta(label: str, f: h5py.File) -> dict[str, Any]:
    """The root attributes of an open mmtrack file: the text ones text, and (``mmtrack/2``)
    every JSON one there (:class:`IOFailure` otherwise)."""
    meta = {k: f.attrs[k] for k in f.attrs}
    for key in TEXT_ATTRIBUTES:
        if key in meta and not isinstance(meta[key], str):
            raise IOFailure(f"{label}: root attribute {key!r} is not text (damaged file)")
    required = ("kind", *JSON_ATTRIBUTES) if meta["schema"] == SCHEMA else ("kind",)
    missing = [k for k in required if k not in meta]
    if missing:
        raise IOFailure(f"{label}: incomplete mmtrack file (no root attribute {missing[0]!r})")
    return meta


def _upgrade(meta: dict[str, Any]) -> None:
    """An ``mmtrack/1`` file kept what ``mmtrack/2`` records at the root in its summary."""
    summary = meta["summary"]
    meta.setdefault("scenario", {})
    for key, default in (("controller", ""), ("wall_s", 0.0), ("events", []), ("collisions", [])):
        meta.setdefault(key, summary.get(key, default))


def read_run(
    path: Path | bytes, name: str | None = None
) -> tuple[Reference, dict[str, np.ndarray], dict[str, Any]]:
    """Reference, ``run/`` datasets and root metadata of a run file."""
    reference, meta = read_reference(path, name)
    label = _label(path, name)
    with _open(path, name) as f:
        if meta.get("kind") != "run" or "run" not in f:
            raise IOFailure(f"{label}: not a run file (kind {meta.get('kind')!r})")
        g = f["run"]
        try:
            present = [n for n in schema.RUN_OPTIONAL if n in g]  # older files lack them
            data = _group_arrays(label, g, [*schema.RUN, *present], "run")
            usage_names = json.loads(g["limit_usage"].attrs["names"]) if "limit_usage" in g else []
        except (KeyError, ValueError, OSError) as exc:
            raise IOFailure(f"{label}: incomplete or damaged run file ({exc})") from exc
    n = len(reference.joint_names)
    dims = {"K": len(reference.t), "n": n, "x": 5 + 2 * n, "u": 2 + n, "m": len(usage_names)}
    schema.check_arrays(label, "run", data, {**schema.RUN, **schema.RUN_OPTIONAL}, dims)
    schema.check_limits(label, meta.get("limits"), reference.joint_names)
    schema.check_events(label, meta)
    return reference, data, meta

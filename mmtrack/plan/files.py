"""Reading and writing plan files (CSV, YAML, JSON).

Parsing only turns a file into named columns plus metadata (:class:`RawPlan`);
the physical validation against a robot lives in :mod:`mmtrack.plan.validate`.

Formats (SI units, angles in rad)
---------------------------------
CSV: a header row, ``#`` lines are comments. Columns ``t`` (optional), ``x``,
``y``, ``theta``, one column per arm joint (URDF names, or ``q1``…``qn`` in
chain order), ``gripper`` (0 open, 1 closed), optional ``phase``.

YAML/JSON: a mapping with either ``points`` (a list of rows with the same keys;
a row may give the arm as a list ``q``) or ``columns`` (name → list; ``q`` may
be a list of rows), plus optional metadata ``joint_names``, ``part``
(``mass``, ``position``, ``rpy``), ``stations`` (``name``, ``position``,
``rpy``, ``size``), ``allow_reverse``, ``grasp_window`` (first and last row,
0-based) and ``notes``.
"""

from __future__ import annotations

import csv
import io
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from mmtrack.choices import PLAN_FORMATS
from mmtrack.errors import InputError
from mmtrack.io.text import (
    decode_text,
    load_json_text,
    load_yaml_documents,
    read_bytes,
    to_json,
    yaml_problem,
)
from mmtrack.model.trajectory import Plan, Pose
from mmtrack.plan.moveit import is_moveit, moveit_rows

log = logging.getLogger(__name__)

FORMATS = PLAN_FORMATS
MAX_PLAN_ROWS = 200_000
"""Most rows a plan may have (a 7 m plan has a few hundred; 10^6 rows took 2.9 GB to plan)."""
METADATA_KEYS = ("joint_names", "part", "stations", "allow_reverse", "grasp_window", "notes")


@dataclass(frozen=True)
class RawPlan:
    """A plan file as named columns (strings or numbers), before validation."""

    columns: dict[str, list[Any]]
    row_labels: list[str]
    metadata: dict[str, Any] = field(default_factory=dict)
    source: str = "<memory>"


def detect_format(name: str, text: str) -> str:
    """Format from the file suffix, or sniffed from the content for stdin."""
    suffix = Path(name).suffix.lower()
    if suffix in (".yaml", ".yml"):
        return "yaml"
    if suffix == ".json":
        return "json"
    if suffix == ".csv":
        return "csv"
    stripped = text.lstrip()
    if stripped.startswith("{"):
        return "json"
    first = next((ln for ln in text.splitlines() if ln.strip() and not ln.startswith("#")), "")
    return "csv" if "," in first and ":" not in first else "yaml"


def parse_plan_text(
    text: str, fmt: str, source: str = "<memory>", moveit_options: Mapping[str, Any] | None = None
) -> RawPlan:
    """Parse plan text of format ``fmt`` into a :class:`RawPlan`; ``moveit_options`` (the
    keys of an ``mmtrack:`` section) go over a MoveIt trajectory's own (any other plan
    refuses them)."""
    if fmt == "csv":
        _no_options(moveit_options, source)
        return _parse_csv(text, source)
    if fmt == "json":
        try:
            data = load_json_text(text)
        except ValueError as exc:
            raise InputError(f"{source}: not valid JSON ({exc})") from exc
    elif fmt == "yaml":
        try:
            documents = load_yaml_documents(text)
        except yaml.YAMLError as exc:
            raise InputError(f"{source}: not valid YAML ({yaml_problem(exc)})") from exc
        data = _one_document(documents, source)
    else:
        raise InputError(f"{source}: unknown plan format '{fmt}' (one of {', '.join(FORMATS)})")
    if moveit_options and is_moveit(data) and isinstance(data.get("mmtrack") or {}, Mapping):
        data = {**data, "mmtrack": {**(data.get("mmtrack") or {}), **moveit_options}}
    else:
        _no_options(moveit_options, source)
    raw = _parse_mapping(data, source)
    if len(raw.row_labels) > MAX_PLAN_ROWS:  # a MoveIt trajectory's points
        raise _too_many_rows(len(raw.row_labels), source)
    return raw


def _no_options(options: Mapping[str, Any] | None, source: str) -> None:
    if options:
        raise InputError(
            f"{source}: bag.gripper and bag.options are for MoveIt trajectories and bags; "
            "this plan is a points/columns file: write its gripper column and metadata in it"
        )


def _one_document(documents: list[Any], source: str) -> Any:
    """The plan of a YAML stream: its one document, or the last of several MoveIt messages
    (``ros2 topic echo`` without ``--once`` writes one per message, each ended by ``---``)."""
    if len(documents) <= 1:
        return documents[0] if documents else None
    if not all(is_moveit(d) for d in documents):
        raise InputError(
            f"{source}: {len(documents)} YAML documents separated by '---': a plan is one "
            "(a stream of several is read only when each is a MoveIt trajectory message)"
        )
    log.warning(
        "%s: %d MoveIt messages in the stream; planning the last (message %d)",
        source,
        len(documents),
        len(documents),
    )
    return documents[-1]


def read_plan_file(
    path: str | Path, raw: bytes | None = None, moveit_options: Mapping[str, Any] | None = None
) -> RawPlan:
    """Read a plan file (``raw`` given: its bytes, already read, e.g. from stdin)."""
    name = str(path)
    if raw is None:
        raw = read_bytes(Path(path), "plan")
    text = decode_text(raw, name)
    return parse_plan_text(text, detect_format(name, text), name, moveit_options)


def _too_many_rows(rows: int, source: str) -> InputError:
    return InputError(
        f"{source}: {rows:,} rows (a plan has at most {MAX_PLAN_ROWS:,}: thin it; the retiming "
        "interpolates between rows)"
    )


def _parse_csv(text: str, source: str) -> RawPlan:
    if text.count("\n") > 2 * MAX_PLAN_ROWS:  # refused before its lines are split
        raise _too_many_rows(text.count("\n"), source)
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines())]
    lines = [(n, ln) for n, ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{source}: empty CSV plan (no header row)")
    if len(lines) - 1 > MAX_PLAN_ROWS:
        raise _too_many_rows(len(lines) - 1, source)
    try:
        rows = list(csv.reader(io.StringIO("\n".join(ln for _, ln in lines))))
    except csv.Error as exc:
        raise InputError(f"{source}: malformed CSV ({exc})") from exc
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header):
        dup = next(h for h in header if header.count(h) > 1)
        raise InputError(f"{source}: line {lines[0][0]}: duplicate column '{dup}'")
    columns: dict[str, list[Any]] = {h: [] for h in header}
    labels = []
    for (lineno, _), row in zip(lines[1:], rows[1:]):
        if len(row) != len(header):
            raise InputError(
                f"{source}: line {lineno}: {len(row)} values for {len(header)} columns"
            )
        for name, value in zip(header, row):
            columns[name].append(value.strip())
        labels.append(f"line {lineno}")
    return RawPlan(columns, labels, {}, source)


def _parse_mapping(data: Any, source: str) -> RawPlan:
    if is_moveit(data):
        return RawPlan(*moveit_rows(data, source), source)
    if not isinstance(data, Mapping):
        raise InputError(f"{source}: a plan is a mapping with 'points' or 'columns'")
    unknown = sorted(set(map(str, data)) - {"points", "columns", *METADATA_KEYS})
    if unknown:
        raise InputError(f"{source}: unknown key '{unknown[0]}'")
    metadata = {k: data[k] for k in METADATA_KEYS if k in data}
    names = metadata.get("joint_names")
    if "points" in data and "columns" in data:
        raise InputError(f"{source}: give either 'points' or 'columns', not both")
    if "points" in data:
        points = data["points"]
        if not isinstance(points, list):
            raise InputError(f"{source}: 'points' must be a list")
        if len(points) > MAX_PLAN_ROWS:
            raise _too_many_rows(len(points), source)
        columns: dict[str, list[Any]] = {}
        for i, point in enumerate(points):
            if not isinstance(point, Mapping):
                raise InputError(f"{source}: point {i}: expected a mapping, got {point!r}")
            row = _expand_q(dict(point), names, f"{source}: point {i}")
            if i and set(row) != set(columns):
                raise InputError(f"{source}: point {i}: keys {sorted(row)} differ from point 0's")
            for key, value in row.items():
                columns.setdefault(str(key), []).append(value)
        labels = [f"point {i}" for i in range(len(points))]
    elif "columns" in data:
        cols = data["columns"]
        if not isinstance(cols, Mapping):
            raise InputError(f"{source}: 'columns' must be a mapping of name to list")
        columns = {}
        for key, values in cols.items():
            if not isinstance(values, list):
                raise InputError(f"{source}: column '{key}' must be a list")
            if len(values) > MAX_PLAN_ROWS:
                raise _too_many_rows(len(values), source)
            if key == "q":
                rows = [
                    _expand_q({"q": v}, names, f"{source}: column q, row {i}")
                    for i, v in enumerate(values)
                ]
                for row in rows:
                    for k, v in row.items():
                        columns.setdefault(k, []).append(v)
            else:
                columns[str(key)] = list(values)
        lengths = {k: len(v) for k, v in columns.items()}
        if len(set(lengths.values())) > 1:
            raise InputError(f"{source}: columns have different lengths {lengths}")
        labels = [f"row {i}" for i in range(max(lengths.values(), default=0))]
    else:
        raise InputError(f"{source}: a plan needs 'points' or 'columns'")
    return RawPlan(columns, labels, metadata, source)


def _expand_q(row: dict[str, Any], names: Any, where: str) -> dict[str, Any]:
    if "q" not in row:
        return row
    q = row.pop("q")
    if not isinstance(q, list):
        raise InputError(f"{where}: 'q' must be a list of joint positions, got {q!r}")
    if isinstance(names, list) and len(names) == len(q):
        keys = [str(n) for n in names]
    else:
        keys = [f"q{j + 1}" for j in range(len(q))]
    for key, value in zip(keys, q):
        if key in row:
            raise InputError(f"{where}: joint '{key}' given twice")
        row[key] = value
    return row


# -- writing ---------------------------------------------------------------
def _pose_dict(pose: Pose) -> dict[str, Any]:
    return {"position": [float(v) for v in pose.position], "rpy": [float(v) for v in pose.rpy]}


def plan_to_columns(plan: Plan) -> dict[str, list[Any]]:
    """The plan's rows as named columns (CSV header order)."""
    columns: dict[str, list[Any]] = {}
    if plan.t is not None:
        columns["t"] = [float(v) for v in plan.t]
    for j, name in enumerate(("x", "y", "theta")):
        columns[name] = [float(v) for v in plan.base[:, j]]
    for j, name in enumerate(plan.joint_names):
        columns[name] = [float(v) for v in plan.q[:, j]]
    columns["gripper"] = [int(v) for v in plan.gripper]
    columns["phase"] = list(plan.phase)
    return columns


def plan_metadata(plan: Plan) -> dict[str, Any]:
    """The plan's metadata as a plan file writes it (``part``, ``stations``,
    ``allow_reverse``, ``notes``; only those set)."""
    data: dict[str, Any] = {}
    if plan.part is not None:
        data["part"] = {"mass": plan.part.mass, **_pose_dict(plan.part.pose)}
    if plan.stations:
        data["stations"] = [
            {
                "name": s.name,
                **_pose_dict(s.pose),
                **({"size": [float(v) for v in s.size]} if s.size else {}),
            }
            for s in plan.stations
        ]
    if plan.allow_reverse:
        data["allow_reverse"] = True
    if plan.notes:
        data["notes"] = plan.notes
    return data


def format_plan(plan: Plan, fmt: str) -> str:
    """Serialize ``plan`` as CSV, YAML or JSON text (CSV keeps only the rows)."""
    columns = plan_to_columns(plan)
    if fmt == "csv":
        out = io.StringIO()
        out.write(f"# mmtrack plan ({plan.n_rows} rows), SI units, angles in rad\n")
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(list(columns))
        for i in range(plan.n_rows):
            writer.writerow([_fmt(columns[k][i]) for k in columns])
        return out.getvalue()
    data: dict[str, Any] = {"joint_names": list(plan.joint_names), **plan_metadata(plan)}
    data["columns"] = columns
    if fmt == "json":
        return to_json(data, indent=1)
    if fmt == "yaml":
        return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=120)
    raise InputError(f"unknown plan format '{fmt}' (one of {', '.join(FORMATS)})")


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return str(value)

"""The results file: one row per case, a Parquet table (``pandas.read_parquet(path)``).

Rewritten atomically at every flush (a sweep of 10 000 rows writes in milliseconds), so an
interrupted sweep leaves every finished row and never a partial file; read back to resume.
The table's metadata carries the schema name and the sweep definition.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from mmtrack.errors import InputError
from mmtrack.io.atomic import atomic_path

NUMBERS = (
    "ee_rms_mm",
    "ee_max_mm",
    "grasp_error_mm",
    "min_clearance_mm",
    "collisions",
    "controlled_stop_s",
    "violations",
    "solver_failures",
    "step_median_ms",
    "step_p95_ms",
    "final_ee_mm",
    "tail_s",
    "replans",
    "time_lost_s",
)
"""The float columns of a row (NaN where a run has none: no grasp, no obstacle, no stop;
``final_ee_mm`` and ``tail_s`` NaN in rows written before runs had a tail; ``replans``
and ``time_lost_s`` the detours of :mod:`mmtrack.replan`, NaN in older files)."""
ADDED_LATER = (
    "final_ee_mm",
    "tail_s",
    "goal_reached",
    "replans",
    "time_lost_s",
)  # rows of older files lack them

SCHEMA = "mmtrack-sweep/1"
COLUMNS = pa.schema(
    [
        ("case_id", pa.string()),
        ("plan", pa.string()),
        ("scenario", pa.string()),
        ("controller", pa.string()),
        ("setting", pa.string()),
        ("seed", pa.int64()),
        ("status", pa.string()),
        ("message", pa.string()),
        *[(name, pa.float64()) for name in NUMBERS],
        ("success", pa.bool_()),
        ("goal_reached", pa.bool_()),
        ("wall_s", pa.float64()),
    ]
)
UNITS = {"_mm": "mm", "_ms": "ms", "_s": "s"}


def read_results(path: Path) -> list[dict[str, Any]]:
    """The rows of a results file (an :class:`InputError` if it is not one)."""
    if not path.is_file():
        raise InputError(f"{path}: no such results file")
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise InputError(f"{path}: not a readable sweep results file ({exc})") from exc
    meta = table.schema.metadata or {}
    if meta.get(b"schema") != SCHEMA.encode():
        raise InputError(f"{path}: not an mmtrack sweep results file (schema {SCHEMA})")
    missing = set(COLUMNS.names) - set(table.column_names) - set(ADDED_LATER)
    if missing:
        raise InputError(f"{path}: results file lacks columns {', '.join(sorted(missing))}")
    present = [name for name in COLUMNS.names if name in table.column_names]
    rows: list[dict[str, Any]] = table.select(present).to_pylist()
    for row in rows:
        for name in ADDED_LATER:
            row.setdefault(name, None if name == "goal_reached" else float("nan"))
    return rows


def write_results(path: Path, rows: list[dict[str, Any]], definition: dict[str, Any]) -> None:
    """Write ``rows`` to ``path`` atomically (replacing the previous flush)."""
    meta = {"schema": SCHEMA, "definition": json.dumps(definition, sort_keys=True)}
    meta["units"] = json.dumps(
        {c: unit for c in COLUMNS.names for end, unit in UNITS.items() if c.endswith(end)}
    )
    table = pa.Table.from_pylist(rows, schema=COLUMNS.with_metadata(meta))
    with atomic_path(path, overwrite=True) as tmp:
        pq.write_table(table, tmp)

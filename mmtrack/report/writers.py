"""Text formats of tables and reports: CSV (one table) and JSON (anything)."""

from __future__ import annotations

import csv
import io
import json
import math
from typing import Any

import numpy as np

from mmtrack.report.tables import Table


def table_csv(table: Table) -> str:
    """CSV a plain ``pandas.read_csv`` or MATLAB ``readtable`` reads as numbers: the header
    names each column with its unit (``t [s]``, ``v [m/s]``), one row per time stamp, and a
    categorical column (``phase``) by name."""
    out = io.StringIO()
    names = list(table.columns)
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow([_header(n, table.units.get(n, ""), n in table.categories) for n in names])
    columns = [
        np.asarray(table.categories[n], dtype=object)[table.columns[n]]
        if n in table.categories
        else table.columns[n]
        for n in names
    ]
    for k in range(table.length):
        writer.writerow([_cell(c[k]) for c in columns])
    return out.getvalue()


def _header(name: str, unit: str, categorical: bool) -> str:
    return name if categorical or not unit else f"{name} [{unit}]"


def _cell(value: Any) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, np.integer | int):
        return str(int(value))
    return repr(float(value))


def table_dict(table: Table) -> dict[str, Any]:
    """JSON-ready form: ``{"units": {...}, "categories": {...}, "columns": {name: [...]}}``."""
    return {
        "units": dict(table.units),
        "categories": {k: list(v) for k, v in table.categories.items()},
        "columns": {k: np.asarray(v).tolist() for k, v in table.columns.items()},
    }


def rows_csv(rows: list[dict[str, Any]]) -> str:
    """CSV of a list of flat rows (the keys of the first row are the header)."""
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=list(rows[0]) if rows else [], lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()

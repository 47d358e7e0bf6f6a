"""What the closed-loop benchmarks share: cases on a two-process pool, rows printed as JSON
or as a Markdown table."""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from typing import Any

Row = dict[str, Any]


def run_cases(run: Callable[[Any], Row], cases: Iterable[Any]) -> list[Row]:
    """``run`` on every case, two at a time (the machine has two cores)."""
    with ProcessPoolExecutor(2) as pool:
        return list(pool.map(run, cases))


def print_rows(
    rows: list[Row], as_json: bool, header: list[str], cells: Callable[[Row], list[str]]
) -> None:
    """``rows`` as JSON, or as a Markdown table of ``header`` and each row's ``cells``."""
    if as_json:
        print(json.dumps(rows, indent=1))
        return
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for r in rows:
        print("| " + " | ".join(cells(r)) + " |")


def grasp_cell(row: Row) -> str:
    return "–" if row["grasp_max_mm"] is None else f"{row['grasp_max_mm']:.2f}"


def violations_cell(row: Row) -> str:
    return ", ".join(row["violations"]) or "none"

"""``mmtrack compare``: the headline figures of several runs side by side.

As data (CSV, JSON) one row per run. As a table for a terminal the runs are the columns
(``#1``, ``#2``, … named in a legend above it: file, plan, controller config, scenario,
seed) and the figures the rows, split into as many blocks as the width needs: at 80
columns no cell is ever cut.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mmtrack.report.statistics import RunStatistics

Cell = Callable[[RunStatistics, str], Any]


def _grasp(stats: RunStatistics) -> float | None:
    return None if stats.grasp is None else stats.grasp.ee_pos_max_mm


IDENTITY: tuple[tuple[str, Cell], ...] = (
    ("run", lambda s, name: name),
    ("plan", lambda s, name: Path(s.source).name if s.source else ""),
    ("controller", lambda s, name: s.controller_config),
    ("scenario", lambda s, name: s.scenario.name),
    ("seed", lambda s, name: s.scenario.seed),
)
"""What names a run (the legend of the table)."""

FIGURES: tuple[tuple[str, str, Cell], ...] = (
    ("ee_pos_rms_mm", "EE RMS [mm]", lambda s, name: s.errors.ee_pos_rms_mm),
    ("ee_pos_max_mm", "EE max [mm]", lambda s, name: s.errors.ee_pos_max_mm),
    ("grasp_ee_pos_max_mm", "grasp EE max [mm]", lambda s, name: _grasp(s)),
    ("grasp_success", "grasp success", lambda s, name: s.scenario.grasp_success),
    ("base_pos_max_mm", "base max [mm]", lambda s, name: s.errors.base_pos_max_mm),
    ("min_clearance_mm", "min clearance [mm]", lambda s, name: s.scenario.min_clearance_mm),
    ("collisions", "collisions", lambda s, name: s.scenario.collision_count),
    ("controlled_stop_s", "controlled stop [s]", lambda s, name: s.scenario.controlled_stop_s),
    ("replans", "replans", lambda s, name: s.scenario.replans),
    ("time_lost_s", "time lost [s]", lambda s, name: s.scenario.time_lost_s),
    ("goal_reached", "goal reached", lambda s, name: s.goal.reached),
    ("final_ee_pos_mm", "final EE [mm]", lambda s, name: s.goal.final_ee_pos_mm),
    ("tail_s", "tail [s]", lambda s, name: s.goal.tail_s),
    ("violations", "violations", lambda s, name: len(s.violations)),
    ("ctrl_median_ms", "step median [ms]", lambda s, name: s.solver.median_ms),
    ("ctrl_p95_ms", "step p95 [ms]", lambda s, name: s.solver.p95_ms),
    ("solver_failures", "solver failures", lambda s, name: s.solver.failures),
)
"""The figures: key in CSV/JSON (units in the name), label in the table, value."""


def compare_rows(runs: list[tuple[str, RunStatistics]]) -> list[dict[str, Any]]:
    """One row per ``(name, statistics)``: what names the run, then the figures."""
    return [
        {
            **{key: cell(stats, name) for key, cell in IDENTITY},
            **{key: cell(stats, name) for key, _, cell in FIGURES},
        }
        for name, stats in runs
    ]


def cell_text(value: Any) -> str:
    """A figure as the table shows it."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "NO"
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) < 1e5 else f"{value:.4g}"
    return str(value)


def render_table(rows: list[dict[str, Any]], width: int = 80) -> str:
    """The runs as columns, the figures as rows, in blocks that fit ``width`` characters."""
    legend = [
        f"#{k + 1}  " + ", ".join(f"{key} {row[key]}" for key, _ in IDENTITY if row[key] != "")
        for k, row in enumerate(rows)
    ]
    labels = [label for _, label, _ in FIGURES]
    first = max(len(label) for label in labels)
    columns = [
        [f"#{k + 1}", *(cell_text(row[key]) for key, _, _ in FIGURES)] for k, row in enumerate(rows)
    ]
    widths = [max(len(text) for text in column) for column in columns]
    blocks: list[list[int]] = [[]]  # the runs of each block, by index
    used = first
    for k, size in enumerate(widths):
        if blocks[-1] and used + 2 + size > width:
            blocks.append([])
            used = first
        blocks[-1].append(k)
        used += 2 + size
    lines = [*(part for line in legend for part in textwrap.wrap(line, width, subsequent_indent="    ")), ""]
    for block in blocks:
        for i, label in enumerate(["run", *labels]):
            lines.append(label.ljust(first) + "".join("  " + columns[k][i].rjust(widths[k]) for k in block))
        lines.append("")
    return "\n".join(lines)

"""``mmtrack compare``: the headline figures of several runs side by side, one row each."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from mmtrack.report.statistics import RunStatistics

Cell = Callable[[RunStatistics, str], Any]


def _grasp(stats: RunStatistics) -> float:
    return float("nan") if stats.grasp is None else stats.grasp.ee_pos_max_mm


COMPARE_COLUMNS: tuple[tuple[str, str, Cell], ...] = (
    ("run", "", lambda s, name: name),
    ("controller", "", lambda s, name: s.controller),
    ("scenario", "", lambda s, name: s.scenario.name),
    ("seed", "", lambda s, name: s.scenario.seed),
    ("ee_pos_rms_mm", "mm", lambda s, name: s.errors.ee_pos_rms_mm),
    ("ee_pos_max_mm", "mm", lambda s, name: s.errors.ee_pos_max_mm),
    ("grasp_ee_pos_max_mm", "mm", lambda s, name: _grasp(s)),
    ("base_pos_max_mm", "mm", lambda s, name: s.errors.base_pos_max_mm),
    ("collisions", "", lambda s, name: s.scenario.collision_count),
    ("ctrl_median_ms", "ms", lambda s, name: s.solver.median_ms),
    ("ctrl_p95_ms", "ms", lambda s, name: s.solver.p95_ms),
    ("solver_failures", "", lambda s, name: s.solver.failures),
    ("violations", "", lambda s, name: len(s.violations)),
)


def compare_rows(runs: list[tuple[str, RunStatistics]]) -> list[dict[str, Any]]:
    """One row per ``(name, statistics)`` with the headline figures."""
    return [{col: cell(stats, name) for col, _, cell in COMPARE_COLUMNS} for name, stats in runs]

"""``mmtrack sweep``: a sweep definition (or the command line's grid) run on an executor,
the rows written as they come; ``mmtrack sweep-report``: the groups' success rates."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mmtrack.config import from_dict, load_yaml, to_dict
from mmtrack.errors import ConfigError
from mmtrack.sweep.cases import NOMINAL, Case, SweepConfig, expand
from mmtrack.sweep.executors import Executor, executor
from mmtrack.sweep.report import group_report
from mmtrack.sweep.results import read_results, write_results
from mmtrack.sweep.worker import run_case

FLUSH_SECONDS = 2.0  # the results file is rewritten at most this often (and at the end)


def sweep_definition(path: Path) -> SweepConfig | None:
    """The sweep definition at ``path`` (a YAML mapping with ``plans``; its plans relative to
    its folder), or None when ``path`` is something else (a plan)."""
    if path.suffix.lower() not in (".yaml", ".yml"):
        return None
    data = load_yaml(path)
    if not isinstance(data, dict) or "plans" not in data:
        return None
    return from_dict(SweepConfig, data, str(path))


def grid_config(
    plans: list[str],
    scenarios: list[str],
    controllers: list[str],
    seeds: str,
    settings: list[str],
    robot: str | None,
) -> SweepConfig:
    """The sweep the command line names (``--seeds 0:1000``, ``--set k=v1,v2``)."""
    try:
        start, stop = (int(part) for part in seeds.split(":"))
    except ValueError:
        raise ConfigError(f"--seeds must be START:STOP (e.g. 0:100), got {seeds!r}") from None
    grid: dict[str, list[Any]] = {}
    for item in settings:
        key, sep, values = item.partition("=")
        if not sep or not key or not values:
            raise ConfigError(f"--set must be key.path=value[,value...], got {item!r}")
        grid[key.strip()] = values.split(",")
    data: dict[str, Any] = {
        "plans": plans,
        "scenarios": scenarios or [NOMINAL],
        "controllers": controllers or ["ltv_mpc"],
        "settings": grid,
        "seeds": [start, stop],
    }
    if robot:
        data["robot"] = robot
    return from_dict(SweepConfig, data, "the command line")


@dataclass
class SweepOutcome:
    """What a sweep did: rows in the file, run now, skipped (already there), wall time [s]."""

    output: Path
    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    wall_s: float
    workers: int


Progress = Callable[[int, int], None]


def run_sweep(
    config: SweepConfig,
    base: Path,
    output: Path,
    jobs: int | None = None,
    scheduler: str | None = None,
    progress: Progress | None = None,
    run: Callable[[Case], dict[str, Any]] = run_case,
) -> SweepOutcome:
    """Run every case of ``config`` not yet in ``output`` and write the rows there."""
    start = time.perf_counter()
    cases = expand(config, base)
    rows = read_results(output) if output.exists() else []
    known = {row["case_id"] for row in rows}
    todo = [case for case in cases if case.case_id not in known]
    definition = to_dict(config)
    pool: Executor = executor(jobs or os.cpu_count() or 1, scheduler)
    flushed, done = time.monotonic(), 0
    try:
        for row in pool.run(run, todo):
            rows.append(row)
            done += 1
            if progress is not None:
                progress(done, len(todo))
            if time.monotonic() - flushed > FLUSH_SECONDS:
                write_results(output, rows, definition)
                flushed = time.monotonic()
    except BaseException:
        pool.close(cancel=True)
        write_results(output, rows, definition)  # every finished row survives Ctrl-C
        raise
    pool.close()
    order = {case.case_id: i for i, case in enumerate(cases)}  # the grid's order, not arrival's
    rows.sort(key=lambda row: order.get(row["case_id"], len(order)))
    write_results(output, rows, definition)
    wall = time.perf_counter() - start
    return SweepOutcome(output, rows, done, len(cases) - len(todo), wall, pool.workers)


def sweep_report(path: Path) -> list[dict[str, Any]]:
    """The groups of a results file (:func:`mmtrack.sweep.report.group_report`)."""
    return group_report(read_results(path))

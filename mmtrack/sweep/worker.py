"""One case, run where the executor puts it: a row of the results, whatever happens.

A worker needs nothing but mmtrack installed: the case carries the plan's path and hash,
the row carries every number the report needs. A plan is retimed once per worker process
and retiming options (the memo below), however many seeds it serves.
"""

from __future__ import annotations

import functools
import hashlib
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from mmtrack.errors import InfeasibleError, InputError, MmtrackError, SolverError
from mmtrack.interrupts import reraise_pending
from mmtrack.io.text import read_bytes
from mmtrack.jobs.plan import PlanJobConfig, run_plan
from mmtrack.jobs.simulate import load_simulate_config, scenario_path, track
from mmtrack.model.robot import RobotModel
from mmtrack.model.trajectory import Reference
from mmtrack.report.statistics import RunStatistics, summarize
from mmtrack.sim.scenario import Scenario, load_scenarios
from mmtrack.sweep.cases import NOMINAL, Case
from mmtrack.sweep.results import NUMBERS

STATUSES = ("ok", "diverged", "infeasible", "error")


@functools.lru_cache(maxsize=32)
def _planned(plan: str, plan_sha256: str, job_json: str) -> tuple[RobotModel, Reference]:
    """The plan retimed (once per worker process, plan content and retiming options)."""
    raw = read_bytes(Path(plan), "plan")
    if hashlib.sha256(raw).hexdigest() != plan_sha256:
        raise InputError(f"{plan}: not the plan the sweep was defined with (its content changed)")
    cfg = PlanJobConfig.model_validate_json(job_json)
    job = run_plan(plan, cfg, raw)
    return job.robot, job.result.reference


def _scenario(name: str) -> Scenario:
    if name == NOMINAL:
        return Scenario()
    return load_scenarios([scenario_path(part) for part in name.split("+")])


def run_case(case: Case) -> dict[str, Any]:
    """Run ``case``: its row (``status`` ``ok`` or why not, with the message)."""
    start = time.perf_counter()
    row: dict[str, Any] = _identity(case)
    try:
        cfg = load_simulate_config(None, case.controller, list(case.setting), case.robot)
        job_json = cfg.plan_job.model_dump_json()
        robot, reference = _planned(case.plan, case.plan_sha256, job_json)
        run = track(robot, reference, cfg, _scenario(case.scenario), case.seed)
        row.update(_numbers(summarize(robot, run), run.controller_seconds))
    except SolverError as exc:
        row.update(status="diverged" if "diverged" in str(exc) else "error", message=str(exc))
    except MmtrackError as exc:
        status = "infeasible" if isinstance(exc, InfeasibleError) else "error"
        row.update(status=status, message=str(exc))
    except Exception as exc:  # a bug in one case must not end a sweep of thousands
        reraise_pending()
        row.update(status="error", message=f"{type(exc).__name__}: {exc}")
    row["wall_s"] = time.perf_counter() - start
    return row


def failed_row(case: Case, message: str) -> dict[str, Any]:
    """The row of ``case`` when it could not run at all."""
    row = _identity(case)
    row.update(status="error", message=message, wall_s=math.nan)
    return row


def _identity(case: Case) -> dict[str, Any]:
    plan, scenario, controller, setting = case.group
    return {
        "case_id": case.case_id,
        "plan": plan,
        "scenario": scenario,
        "controller": controller,
        "setting": setting,
        "seed": case.seed,
        "status": "ok",
        "message": "",
        **dict.fromkeys(NUMBERS, math.nan),
        "success": False,
        "goal_reached": None,
    }


def _numbers(stats: RunStatistics, seconds: np.ndarray) -> dict[str, Any]:
    outcome = stats.scenario
    stopped = outcome.controlled_stop_s is not None
    grasped = outcome.grasp_success is not False  # None: the plan has no grasp
    success = outcome.collision_count == 0 and grasped and not stopped and not stats.violations
    return {
        "ee_rms_mm": stats.errors.ee_pos_rms_mm,
        "ee_max_mm": stats.errors.ee_pos_max_mm,
        "grasp_error_mm": _nan(outcome.grasp_error_max_mm),
        "min_clearance_mm": _nan(outcome.min_clearance_mm),
        "collisions": float(outcome.collision_count),
        "controlled_stop_s": _nan(outcome.controlled_stop_s),
        "violations": float(len(stats.violations)),
        "solver_failures": float(stats.solver.failures),
        "step_median_ms": 1e3 * float(np.median(seconds)),
        "step_p95_ms": 1e3 * float(np.percentile(seconds, 95)),
        "final_ee_mm": stats.goal.final_ee_pos_mm,
        "tail_s": stats.goal.tail_s,
        "replans": float(outcome.replans),
        "time_lost_s": outcome.time_lost_s,
        "success": bool(success),
        "goal_reached": stats.goal.reached,
        "message": "; ".join(stats.violations)[:500],
    }


def _nan(value: float | None) -> float:
    return math.nan if value is None else float(value)

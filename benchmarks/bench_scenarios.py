"""Every shipped scenario on every shipped plan: the figures the scenario issue asks for.

Usage: python benchmarks/bench_scenarios.py [--json] [--seed N]

Per run: EE RMS/max [mm] (vs the reference), grasp error to the true part [mm] and
success (<= 5 mm over the window), min clearance [m], collisions, controlled stop,
hardware limits exceeded at the 1 kHz plant rate (named below the table), controller time per step (median / p95, and the median over the
steps with an obstacle present) [ms].
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from mmtrack.errors import SolverError
from mmtrack.jobs.simulate import load_simulate_config, track
from mmtrack.model.robot import load_robot
from mmtrack.plan.files import read_plan_file
from mmtrack.plan.retime import retime
from mmtrack.plan.validate import build_plan
from mmtrack.report.statistics import summarize
from mmtrack.sim.scenario import Scenario, load_scenarios

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "mmtrack" / "configs" / "scenarios").glob("*.yaml"))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    robot = load_robot()
    config = load_simulate_config(None, None, [])
    rows = []
    for plan_path in sorted(ROOT.glob("trajectories/*.yaml")):
        ref = retime(robot, build_plan(read_plan_file(plan_path), robot)).reference
        for scenario in [Scenario(), *(load_scenarios([p]) for p in SCENARIOS)]:
            if scenario.plans and plan_path.stem not in scenario.plans:
                continue  # its obstacles are placed for other plans
            try:  # the default controller, delay-aware, with the replanning stage
                run = track(robot, ref, config, scenario, args.seed)
            except SolverError as exc:  # a diverged loop is a row of the table
                rows.append({"plan": plan_path.stem, "scenario": scenario.name, "error": str(exc)})
                continue
            s = summarize(robot, run)
            ms = 1e3 * run.controller_seconds
            present = [o.appears_at for o in scenario.obstacles]
            active = run.t >= min(present) if present else np.zeros(len(run.t), dtype=bool)
            rows.append(
                {
                    "plan": plan_path.stem,
                    "scenario": scenario.name,
                    "ee_rms_mm": s.errors.ee_pos_rms_mm,
                    "ee_max_mm": s.errors.ee_pos_max_mm,
                    "grasp_true_part_max_mm": s.scenario.grasp_error_max_mm or float("nan"),
                    "grasp_success": s.scenario.grasp_success,
                    "min_clearance_m": None
                    if s.scenario.min_clearance_mm is None
                    else 1e-3 * s.scenario.min_clearance_mm,
                    "collisions": s.scenario.collision_count,
                    "controlled_stop_s": s.scenario.controlled_stop_s,
                    "replans": s.scenario.replans,
                    "time_lost_s": s.scenario.time_lost_s,
                    "limits_over_100pct": len(s.violations),
                    "violations": {n: s.limits[n].peak_pct for n in s.violations},
                    "ctrl_median_ms": float(np.median(ms)),
                    "ctrl_p95_ms": float(np.percentile(ms, 95)),
                    "error": None,
                    "ctrl_median_obstacle_ms": float(np.median(ms[active]))
                    if active.any()
                    else None,
                }
            )
    print(
        f"{'plan':<16}{'scenario':<15}{'EE rms':>7}{'EE max':>8}{'grasp':>7}{'ok':>4}{'clear m':>9}"
        f"{'coll':>5}{'stop s':>7}{'>100%':>6}{'med ms':>7}{'p95 ms':>7}{'obs ms':>7}"
    )
    for r in rows:
        if r["error"]:
            print(f"{r['plan']:<16}{r['scenario']:<15}{r['error']}")
            continue
        clear = "" if r["min_clearance_m"] is None else f"{r['min_clearance_m']:.3f}"
        stop = "" if r["controlled_stop_s"] is None else f"{r['controlled_stop_s']:.1f}"
        obs = "" if r["ctrl_median_obstacle_ms"] is None else f"{r['ctrl_median_obstacle_ms']:.2f}"
        print(
            f"{r['plan']:<16}{r['scenario']:<15}{r['ee_rms_mm']:7.1f}{r['ee_max_mm']:8.1f}"
            f"{r['grasp_true_part_max_mm']:7.2f}{'y' if r['grasp_success'] else 'n':>4}{clear:>9}"
            f"{r['collisions']:5d}{stop:>7}{r['limits_over_100pct']:6d}{r['ctrl_median_ms']:7.2f}"
            f"{r['ctrl_p95_ms']:7.2f}{obs:>7}"
        )
    for r in rows:
        if r.get("violations"):
            shown = ", ".join(f"{n} {p:.1f} %" for n, p in r["violations"].items())
            print(f"hardware limits exceeded at 1 kHz, {r['plan']} {r['scenario']}: {shown}")
    if args.json:
        print(json.dumps({"seed": args.seed, "rows": rows}))


if __name__ == "__main__":
    main()

"""Tracking precision against plan length: generated straight pick-while-driving plans of
about 10, 40, 170 and 660 s, default retiming and controller, nominal plant.

Usage: python benchmarks/bench_long_plans.py [--json] [--feedback-margin F]

Per plan: station distance [m], rows, reference duration [s], EE RMS / max and grasp
max [mm], base position RMS / max [mm], the final EE error [mm], hardware violations.
The target (issue 12 §2): EE RMS and grasp max equal within 10 % across the lengths,
EE RMS ≤ 1 mm, grasp max ≤ 0.5 mm.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from mmtrack.config import from_dict
from mmtrack.control.factory import ltv_mpc
from mmtrack.model.robot import load_robot
from mmtrack.plan.generator import GeneratorConfig, generate_plan
from mmtrack.plan.retime import RetimeConfig, retime
from mmtrack.report.statistics import summarize
from mmtrack.sim.loop import simulate
from mmtrack.sim.plant import Plant

STATION_DISTANCES = (2.5, 31.0, 150.0, 623.0)  # m: about 10, 40, 170 and 660 s of motion


def run(case: tuple[float, float]) -> dict[str, Any]:
    distance, margin = case
    robot = load_robot()
    plan = generate_plan(robot, from_dict(GeneratorConfig, {"station_distance": distance}))
    reference = retime(robot, plan, RetimeConfig(feedback_margin=margin)).reference
    stats = summarize(robot, simulate(robot, Plant(robot), reference, ltv_mpc(robot)))
    assert stats.grasp is not None
    return {
        "station_distance_m": distance,
        "feedback_margin": margin,
        "rows": plan.n_rows,
        "duration_s": stats.duration_s,
        "ee_rms_mm": stats.errors.ee_pos_rms_mm,
        "ee_max_mm": stats.errors.ee_pos_max_mm,
        "grasp_max_mm": stats.grasp.ee_pos_max_mm,
        "grasp_rms_mm": stats.grasp.ee_pos_rms_mm,
        "base_rms_mm": stats.errors.base_pos_rms_mm,
        "base_max_mm": stats.errors.base_pos_max_mm,
        "violations": stats.violations,
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--feedback-margin", type=float, default=RetimeConfig().feedback_margin)
    args = parser.parse_args()
    cases = [(d, args.feedback_margin) for d in STATION_DISTANCES]
    with ProcessPoolExecutor(2) as pool:
        rows = list(pool.map(run, cases[::-1]))[::-1]  # the longest first: it sets the wall
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    print(f"feedback_margin {args.feedback_margin}")
    print(
        "| station [m] | rows | duration [s] | EE RMS [mm] | EE max [mm] | grasp RMS [mm] "
        "| grasp max [mm] | base RMS / max [mm] | hardware violations |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['station_distance_m']:.1f} | {r['rows']} | {r['duration_s']:.1f} "
            f"| {r['ee_rms_mm']:.3f} | {r['ee_max_mm']:.2f} | {r['grasp_rms_mm']:.3f} "
            f"| {r['grasp_max_mm']:.3f} "
            f"| {r['base_rms_mm']:.2f} / {r['base_max_mm']:.2f} "
            f"| {', '.join(r['violations']) or 'none'} |"
        )
    spread = {
        key: 100 * (max(r[key] for r in rows) / min(r[key] for r in rows) - 1)
        for key in ("ee_rms_mm", "ee_max_mm", "grasp_rms_mm", "grasp_max_mm")
    }
    print("spread (max/min − 1): " + ", ".join(f"{k} {v:.1f} %" for k, v in spread.items()))


if __name__ == "__main__":
    main()

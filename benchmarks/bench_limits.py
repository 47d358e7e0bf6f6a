"""Closed-loop limit accounting: every shipped plan, nominal and a 5 cm / 5° recovery,
with the default 2 % retiming feedback margin and without it (side by side).

Usage: python benchmarks/bench_limits.py [--json]

Per run: reference duration [s], EE RMS / max and grasp max [mm], peak usage at the 1 kHz
plant rate of the tool speed, the base speed and the most used joint acceleration [%],
the hardware limits exceeded (``violations``) and the planning limits exceeded.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
from _rows import grasp_cell, print_rows, run_cases, violations_cell

from mmtrack.control.factory import ltv_mpc
from mmtrack.model.robot import load_robot
from mmtrack.plan.files import read_plan_file
from mmtrack.plan.retime import RetimeConfig, retime
from mmtrack.plan.validate import build_plan
from mmtrack.report.statistics import summarize
from mmtrack.sim.loop import InitialOffset, simulate
from mmtrack.sim.plant import Plant

ROOT = Path(__file__).resolve().parents[1]
PLANS = ("straight_pass", "curved_pass", "pick_and_place")
RECOVERY = InitialOffset(0.05, 0.0, float(np.radians(5.0)))


def run(case: tuple[str, float, bool]) -> dict[str, Any]:
    plan_name, margin, recovery = case
    robot = load_robot()
    plan = build_plan(read_plan_file(ROOT / "trajectories" / f"{plan_name}.yaml"), robot)
    reference = retime(robot, plan, RetimeConfig(feedback_margin=margin)).reference
    offset = RECOVERY if recovery else None
    stats = summarize(robot, simulate(robot, Plant(robot), reference, ltv_mpc(robot), offset))
    accel = {n: u.peak_pct for n, u in stats.limits.items() if n.startswith("joint_accel")}
    return {
        "plan": plan_name,
        "feedback_margin": margin,
        "start": "recovery" if recovery else "nominal",
        "duration_s": stats.duration_s,
        "ee_rms_mm": stats.errors.ee_pos_rms_mm,
        "ee_max_mm": stats.errors.ee_pos_max_mm,
        "grasp_max_mm": stats.grasp.ee_pos_max_mm if stats.grasp else None,
        "tool_speed_pct": stats.limits["tool_speed"].peak_pct,
        "base_v_pct": stats.limits["base_v"].peak_pct,
        "joint_acceleration_pct": max(accel.values()),
        "violations": stats.violations,
        "planning_exceeded": stats.planning_exceeded,
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    cases = [(p, m, r) for p in PLANS for m in (0.0, 0.02) for r in (False, True)]
    header = [
        "plan", "margin", "start", "duration [s]", "EE RMS / max [mm]", "grasp max [mm]",
        "tool speed [%]", "base v [%]", "max joint accel [%]", "hardware violations",
    ]  # fmt: skip
    print_rows(
        run_cases(run, cases),
        args.json,
        header,
        lambda r: [
            r["plan"],
            f"{r['feedback_margin']:.2f}",
            r["start"],
            f"{r['duration_s']:.2f}",
            f"{r['ee_rms_mm']:.2f} / {r['ee_max_mm']:.2f}",
            grasp_cell(r),
            f"{r['tool_speed_pct']:.2f}",
            f"{r['base_v_pct']:.2f}",
            f"{r['joint_acceleration_pct']:.0f}",
            violations_cell(r),
        ],
    )


if __name__ == "__main__":
    main()

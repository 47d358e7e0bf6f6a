"""What respecting the jerk limits costs and buys: every shipped plan, retimed time-optimal
(``retime.limit_jerk=false``, no rate rows: the state before) and jerk-limited, tracked by
the default LTV-MPC with ``mpc.jerk_rows`` ``none`` / ``base`` (the default) / ``all``,
nominal, recovering from 5 cm / 5°, and under the ``noise_delay`` scenario (seed 1).

Usage: python benchmarks/bench_jerk.py [--json]

Per run: motion duration [s] (settle excluded), the reference's peak jerk usage (base,
joints) [%], EE RMS / max and grasp max [mm], the run's peak jerk usage over a control
period (base ``v̈``/``ω̈`` from the applied accelerations, joints from the measured speeds)
[%], and the hardware limits exceeded.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
from _rows import grasp_cell, print_rows, run_cases, violations_cell

from mmtrack.jobs.simulate import load_simulate_config, make_controller, scenario_path
from mmtrack.model.robot import load_robot
from mmtrack.plan.files import read_plan_file
from mmtrack.plan.retime import RetimeConfig, retime
from mmtrack.plan.validate import build_plan
from mmtrack.report.statistics import summarize
from mmtrack.sim.loop import InitialOffset, simulate
from mmtrack.sim.plant import PlantConfig
from mmtrack.sim.runtime import scenario_plant
from mmtrack.sim.scenario import Scenario, load_scenarios

ROOT = Path(__file__).resolve().parents[1]
PLANS = ("straight_pass", "curved_pass", "pick_and_place")
CONFIGS = (
    ("time-optimal", False, "none"),
    ("jerk, rows base", True, "base"),
    ("jerk, rows all", True, "all"),
)
STARTS = ("nominal", "recovery", "noise_delay")
RECOVERY = InitialOffset(0.05, 0.0, float(np.radians(5.0)))


def _peaks(usage: dict[str, float]) -> tuple[float, float]:
    """Peak base and joint jerk usage [%]."""
    base = max(usage["base_v_ddot"], usage["base_omega_ddot"])
    return base, max(v for n, v in usage.items() if n.startswith("joint_jerk:"))


def run(case: tuple[str, int, str]) -> dict[str, Any]:
    plan_name, config_index, start = case
    label, limit_jerk, rows = CONFIGS[config_index]
    robot = load_robot()
    plan = build_plan(read_plan_file(ROOT / "trajectories" / f"{plan_name}.yaml"), robot)
    result = retime(robot, plan, RetimeConfig(limit_jerk=limit_jerk))
    reference = result.reference
    scenario = (
        load_scenarios([scenario_path("noise_delay")]) if start == "noise_delay" else Scenario()
    )
    plant = scenario_plant(robot, scenario, PlantConfig())
    controller = make_controller(
        robot, load_simulate_config(None, None, [f"mpc.jerk_rows={rows}"]), scenario
    )
    offset = RECOVERY if start == "recovery" else None
    run_ = simulate(robot, plant, reference, controller, offset, scenario=scenario, seed=1)
    stats = summarize(robot, run_)
    run_base, run_joints = _peaks({n: u.peak_pct for n, u in stats.limits.items()})
    ref_base, ref_joints = _peaks({n: 100.0 * u for n, u in reference.usage.items()})
    return {
        "plan": plan_name,
        "config": label,
        "start": start,
        "duration_s": result.duration,
        "ref_base_jerk_pct": ref_base,
        "ref_joint_jerk_pct": ref_joints,
        "ee_rms_mm": stats.errors.ee_pos_rms_mm,
        "ee_max_mm": stats.errors.ee_pos_max_mm,
        "grasp_max_mm": stats.grasp.ee_pos_max_mm if stats.grasp else None,
        "base_jerk_pct": run_base,
        "joint_jerk_pct": run_joints,
        "violations": stats.violations,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print JSON rows")
    args = parser.parse_args()
    cases = [(p, c, s) for p in PLANS for c in range(len(CONFIGS)) for s in STARTS]
    header = [
        "plan", "reference, rows", "start", "duration [s]", "ref jerk base / joints [%]",
        "EE RMS / max [mm]", "grasp max [mm]", "run jerk base / joints [%]", "hardware violations",
    ]  # fmt: skip
    print_rows(
        run_cases(run, cases),
        args.json,
        header,
        lambda r: [
            r["plan"],
            r["config"],
            r["start"],
            f"{r['duration_s']:.2f}",
            f"{r['ref_base_jerk_pct']:.0f} / {r['ref_joint_jerk_pct']:.0f}",
            f"{r['ee_rms_mm']:.2f} / {r['ee_max_mm']:.2f}",
            grasp_cell(r),
            f"{r['base_jerk_pct']:.0f} / {r['joint_jerk_pct']:.0f}",
            violations_cell(r),
        ],
    )


if __name__ == "__main__":
    main()

"""Closed-loop tracking benchmark of the LTV-MPC on every shipped plan.

Usage: python benchmarks/bench_mpc.py [--json] [--quick]

For each plan: nominal tracking with the parametrized MPC (linear basis, p = 4,
N = 40) and the unparametrized one (p = N), recovery from a 5 cm / 5° initial
base offset, and the end-to-end time of a 20 s plan (retime + simulate).
Prints a table; with --json also one JSON object.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from mmtrack.control.config import MPCConfig
from mmtrack.control.factory import ltv_mpc
from mmtrack.model.robot import load_robot
from mmtrack.plan.files import read_plan_file
from mmtrack.plan.generator import GeneratorConfig, generate_plan
from mmtrack.plan.retime import retime
from mmtrack.plan.validate import build_plan
from mmtrack.report.statistics import summarize
from mmtrack.sim.loop import InitialOffset, simulate
from mmtrack.sim.plant import Plant

ROOT = Path(__file__).resolve().parents[1]
PARAMETRIZED = MPCConfig()
FULL = MPCConfig(basis="identity", basis_size=40)
SHORT = MPCConfig(horizon=20)


def row(robot, ref, name, label, run, offset=False):
    s = summarize(robot, run)
    out = {
        "plan": name,
        "case": label,
        "ee_rms_mm": s.errors.ee_pos_rms_mm,
        "ee_max_mm": s.errors.ee_pos_max_mm,
        "grasp_max_mm": s.grasp.ee_pos_max_mm if s.grasp else float("nan"),
        "ctrl_median_ms": s.solver.median_ms,
        "ctrl_p95_ms": s.solver.p95_ms,
        "ctrl_max_ms": s.solver.max_ms,
        "qp_failures": s.solver.failures,
        "limits_over_100pct": len(s.violations),
        "real_time_factor": s.real_time_factor,
    }
    if offset:
        far = np.flatnonzero(run.errors[:, 0] > 5e-3)
        out["back_within_5mm_s"] = float(run.t[far[-1] + 1]) if far.size else 0.0
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--quick", action="store_true", help="p = N on the first plan only")
    args = parser.parse_args()
    robot = load_robot()
    plant = Plant(robot)
    rows = []
    for i, path in enumerate(sorted(ROOT.glob("trajectories/*.yaml"))):
        ref = retime(robot, build_plan(read_plan_file(path), robot)).reference
        rows.append(
            row(
                robot,
                ref,
                path.name,
                "p=4",
                simulate(robot, plant, ref, ltv_mpc(robot, PARAMETRIZED)),
            )
        )
        if not args.quick or i == 0:
            rows.append(
                row(robot, ref, path.name, "p=N", simulate(robot, plant, ref, ltv_mpc(robot, FULL)))
            )
            rows.append(
                row(
                    robot,
                    ref,
                    path.name,
                    "p=4, N=20",
                    simulate(robot, plant, ref, ltv_mpc(robot, SHORT)),
                )
            )
        offset = InitialOffset(0.05, 0.0, np.radians(5.0))
        run = simulate(robot, plant, ref, ltv_mpc(robot, PARAMETRIZED), offset)
        rows.append(row(robot, ref, path.name, "p=4, 5 cm/5° off", run, offset=True))
    # a 20 s plan end to end: retime + closed loop
    start = time.perf_counter()
    plan = generate_plan(robot, GeneratorConfig(shape="pick_place", place_distance=7.5))
    ref = retime(robot, plan).reference
    run = simulate(robot, plant, ref, ltv_mpc(robot, PARAMETRIZED))
    wall = time.perf_counter() - start
    long_run = {
        "duration_s": ref.duration,
        "end_to_end_s": wall,
        "real_time_factor": ref.duration / wall,
        **row(robot, ref, "pick_place 7.5 m", "p=4", run),
    }

    header = (
        f"{'plan':<22}{'case':<20}{'EE rms':>8}{'EE max':>8}{'grasp':>7}{'med ms':>8}"
        f"{'p95 ms':>8}{'max ms':>8}{'fail':>5}{'>100%':>6}{'RTF':>6}{'back s':>7}"
    )
    print(header)
    for r in rows:
        back = f"{r['back_within_5mm_s']:7.2f}" if "back_within_5mm_s" in r else ""
        print(
            f"{r['plan']:<22}{r['case']:<20}{r['ee_rms_mm']:8.2f}{r['ee_max_mm']:8.2f}"
            f"{r['grasp_max_mm']:7.2f}{r['ctrl_median_ms']:8.3f}{r['ctrl_p95_ms']:8.3f}"
            f"{r['ctrl_max_ms']:8.2f}{r['qp_failures']:5d}{r['limits_over_100pct']:6d}"
            f"{r['real_time_factor']:6.1f}{back}"
        )
    pairs = [
        (a, b)
        for a in rows
        for b in rows
        if a["plan"] == b["plan"] and a["case"] == "p=4" and b["case"] == "p=N"
    ]
    for a, b in pairs:
        print(
            f"{a['plan']}: p=N / p=4 controller time (median) {b['ctrl_median_ms'] / a['ctrl_median_ms']:.1f}x, "
            f"EE RMS p=4 / p=N {a['ee_rms_mm'] / b['ee_rms_mm']:.2f}"
        )
    print(
        f"20 s plan ({long_run['duration_s']:.1f} s): retime + simulate {long_run['end_to_end_s']:.2f} s, "
        f"{long_run['real_time_factor']:.1f}x real time; EE rms {long_run['ee_rms_mm']:.2f} mm"
    )
    if args.json:
        print(
            json.dumps(
                {
                    "machine": f"{platform.machine()}, {platform.python_version()}",
                    "rows": rows,
                    "long_plan": long_run,
                }
            )
        )


if __name__ == "__main__":
    main()

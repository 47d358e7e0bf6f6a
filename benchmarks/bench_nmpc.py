"""The NMPC variants against each other and the LTV-MPCs, the same steps one after the other.

Usage: python benchmarks/bench_nmpc.py [--json] [--steps 100] [--plan trajectories/straight_pass.yaml]
       [--controllers nmpc,nmpc_gn,nmpc_fatrop,nmpc_rti,ltv_mpc,ltv_mpc_precise] [--profile]

Each controller tracks the first ``--steps`` control periods of the plan (nominal, seed 0;
``goal.max_steps``: the controller sees the whole reference), in this process, one after
the other. Per controller: EE RMS / max over those steps [mm], controller time per step
median / p95 / max [ms], solver iterations (median), failures, and the ratio of its median
to the exact-Hessian IPOPT NMPC's and to the RTI's. ``--profile`` adds where FATROP's time
goes (its own statistics: derivative evaluations against its linear algebra).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np
from _rows import print_rows

ROOT = Path(__file__).resolve().parents[1]
CONTROLLERS = ("nmpc", "nmpc_gn", "nmpc_fatrop", "nmpc_rti", "ltv_mpc", "ltv_mpc_precise")


def run(plan: str, controller: str, steps: int) -> dict[str, Any]:
    """One truncated run's numbers."""
    from mmtrack.api import simulate

    job = simulate(plan, controller=controller, overrides=[f"goal.max_steps={steps}"])
    s = job.statistics
    return {
        "controller": controller,
        "steps": steps,
        "ee_rms_mm": s.errors.ee_pos_rms_mm,
        "ee_max_mm": s.errors.ee_pos_max_mm,
        "median_ms": s.solver.median_ms,
        "p95_ms": s.solver.p95_ms,
        "max_ms": s.solver.max_ms,
        "iterations": s.solver.iterations_median,
        "failures": s.solver.failures,
    }


def fatrop_profile(plan: str, steps: int) -> dict[str, float]:
    """FATROP's own time split per step [s], averaged over ``steps`` closed-loop steps."""
    from mmtrack.control.config import MPCConfig, NMPCConfig
    from mmtrack.control.factory import nmpc
    from mmtrack.control.solvers.fatrop import FatropSolver
    from mmtrack.jobs.plan import load_plan_config, run_plan
    from mmtrack.model.state import reference_trajectory

    planned = run_plan(plan, load_plan_config(None, [], None))
    reference, robot = planned.result.reference, planned.robot
    controller = nmpc(robot, MPCConfig(clearance_rows_per_stage=4), NMPCConfig(solver="fatrop"))
    controller.reset(reference)
    assert isinstance(controller.solver, FatropSolver)
    X, U = reference_trajectory(reference)
    totals: dict[str, float] = {}
    u = U[0]
    for k in range(steps):
        u = controller.step(k, X[k], u).u
        for key, value in controller.solver.statistics.items():
            if key.endswith("_time") or key in ("time_total", "iterations_count"):
                totals[key] = totals.get(key, 0.0) + value / steps
    return totals


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plan", default=str(ROOT / "trajectories" / "straight_pass.yaml"))
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--controllers", default=",".join(CONTROLLERS))
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    rows = [run(args.plan, c, args.steps) for c in args.controllers.split(",")]
    medians = {r["controller"]: r["median_ms"] for r in rows}
    for r in rows:
        for base in ("nmpc", "nmpc_rti"):
            r[f"vs_{base}"] = medians[base] / r["median_ms"] if base in medians else np.nan
    header = ["controller", "EE RMS / max [mm]", "median / p95 / max [ms]", "iterations",
              "failures", "× faster than nmpc", "× faster than nmpc_rti"]  # fmt: skip
    print_rows(
        rows,
        args.json,
        header,
        lambda r: [
            f"`{r['controller']}`",
            f"{r['ee_rms_mm']:.4f} / {r['ee_max_mm']:.4f}",
            f"{r['median_ms']:.2f} / {r['p95_ms']:.2f} / {r['max_ms']:.1f}",
            f"{r['iterations']:.0f}",
            str(r["failures"]),
            f"{r['vs_nmpc']:.1f}",
            f"{r['vs_nmpc_rti']:.2f}",
        ],
    )
    if args.profile:
        split = fatrop_profile(args.plan, 10)
        total = split.pop("time_total")
        print(f"\nFATROP per step, 10 steps: {total * 1e3:.0f} ms in all")
        for key, value in sorted(split.items(), key=lambda item: -item[1]):
            share = "" if key == "iterations_count" else f" ({100 * value / total:.1f} %)"
            print(f"  {key}: {value * 1e3 if key != 'iterations_count' else value:.1f}{share}")


if __name__ == "__main__":
    main()

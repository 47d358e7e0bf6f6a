"""Where the controller's time goes: the step beside the QP solve alone, and the closed
loop's real-time factor end to end (the issue-13 measurements).

Usage: python benchmarks/bench_step.py [--json] [--plan trajectories/pick_and_place.yaml]

For the default LTV-MPC (p = 4) and the unparametrized one (p = N): controller time per
step and QP solve time per step, median / p95 / p99 / max [ms], the ratio step ÷ solve of
the medians; then ``mmtrack plan PLAN && mmtrack simulate`` timed as processes (start-up
included) and the loop alone (the run file's wall time), as real-time factors.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CASES = (("p = 4, N = 40 (default)", []), ("p = N = 40", ["--controller", "ltv_mpc_full"]))


def _mmtrack(*args: str) -> float:
    """Run ``mmtrack ARGS`` as a process; its wall time [s]."""
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "mmtrack", *args], check=True, capture_output=True)
    return time.perf_counter() - start


def _quantiles(ms: np.ndarray) -> dict[str, float]:
    return {
        "median": float(np.median(ms)),
        "p95": float(np.percentile(ms, 95)),
        "p99": float(np.percentile(ms, 99)),
        "max": float(ms.max()),
    }


def measure(plan: Path) -> list[dict[str, Any]]:
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        reference = Path(folder) / "ref.h5"
        plan_s = _mmtrack("plan", str(plan), "-o", str(reference), "-q")
        for index, (label, options) in enumerate(CASES):
            run = Path(folder) / f"run{index}.h5"
            sim_s = _mmtrack("simulate", str(reference), "-o", str(run), "-q", *options)
            with h5py.File(run) as f:
                step = 1e3 * f["run/controller_time"][:]
                solve = 1e3 * f["run/solve_time"][:]
                motion = float(f["run/t"][-1] - f["run/t"][0])
                loop_s = float(f.attrs["wall_s"])
            rows.append(
                {
                    "plan": plan.name,
                    "controller": label,
                    "step_ms": _quantiles(step),
                    "solve_ms": _quantiles(solve),
                    "step_over_solve": float(np.median(step) / np.median(solve)),
                    "duration_s": motion,
                    "rtf_loop": motion / loop_s,
                    "rtf_end_to_end": motion / (plan_s + sim_s),
                }
            )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print JSON rows")
    parser.add_argument("--plan", type=Path, default=ROOT / "trajectories" / "pick_and_place.yaml")
    args = parser.parse_args()
    rows = measure(args.plan)
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    print(
        "| plan | controller | step median / p95 / p99 / max [ms] | QP solve median / p95 / "
        "p99 / max [ms] | step ÷ solve | real-time factor loop / end to end |"
    )
    print("|---|---|---|---|---|---|")
    for r in rows:
        step, solve = r["step_ms"], r["solve_ms"]
        print(
            f"| {r['plan']} ({r['duration_s']:.1f} s) | {r['controller']} "
            f"| {step['median']:.3f} / {step['p95']:.3f} / {step['p99']:.3f} / {step['max']:.2f} "
            f"| {solve['median']:.3f} / {solve['p95']:.3f} / {solve['p99']:.3f} / "
            f"{solve['max']:.2f} | {r['step_over_solve']:.1f} "
            f"| {r['rtf_loop']:.1f} / {r['rtf_end_to_end']:.1f} |"
        )


if __name__ == "__main__":
    main()

"""Retiming benchmark: time per shipped plan, margin overhead, peak limit usage.

Usage: python benchmarks/bench_plan.py [--repeat N] [--json]
Prints a table (and one JSON object with --json) for every plan in trajectories/.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

from mmtrack.model.robot import load_robot
from mmtrack.plan.files import read_plan_file
from mmtrack.plan.retime import RetimeConfig, retime
from mmtrack.plan.validate import build_plan

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    robot = load_robot()
    cfg = RetimeConfig(gridpoints=1000)
    rows = []
    for path in sorted(ROOT.glob("trajectories/*.yaml")):
        plan = build_plan(read_plan_file(path), robot)
        times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            result = retime(robot, plan, cfg)
            times.append(time.perf_counter() - start)
        rows.append(
            {
                "plan": path.name,
                "rows": plan.n_rows,
                "gridpoints": cfg.gridpoints,
                "retime_s_best": min(times),
                "solves": result.iterations,
                "duration_plain_s": result.duration_plain,
                "duration_s": result.duration,
                "overhead_pct": 100 * (result.duration / result.duration_plain - 1),
                "peak_usage_1khz_pct": 100 * max(result.check_usage.values()),
                "peak_limit": max(result.check_usage, key=result.check_usage.get),
            }
        )
    header = f"{'plan':<22}{'retime [s]':>11}{'solves':>7}{'plain [s]':>10}{'final [s]':>10}{'+%':>6}{'peak %':>8}  limit"
    print(header)
    for r in rows:
        print(
            f"{r['plan']:<22}{r['retime_s_best']:>11.3f}{r['solves']:>7}{r['duration_plain_s']:>10.3f}"
            f"{r['duration_s']:>10.3f}{r['overhead_pct']:>6.2f}{r['peak_usage_1khz_pct']:>8.2f}  {r['peak_limit']}"
        )
    if args.json:
        print(
            json.dumps(
                {
                    "machine": f"{platform.machine()} {platform.processor()}".strip(),
                    "python": platform.python_version(),
                    "results": rows,
                }
            )
        )


if __name__ == "__main__":
    main()

"""Sweep scaling: the same cases on one worker, on the process pool with two, and on a Dask
``LocalCluster`` with two (issue 14's scaling targets).

Usage: python benchmarks/bench_sweep.py [--json] [--seeds 0:6]

Cases: straight_pass × (nominal, part_offset) × ltv_mpc × the seeds. Each configuration
starts from an empty results file; wall time includes starting the workers and the
per-worker retiming (once per plan). Overhead per case = (wall × workers − the sum of the
case times) ÷ that sum: the share of the workers' time not spent in a case.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any

from _rows import print_rows

from mmtrack.jobs.sweep import grid_config, run_sweep

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = (
    ("process pool, 1 job", 1, None),
    ("process pool, 2 jobs", 2, None),
    ("Dask LocalCluster, 2 workers", 2, "local"),
)


def measure(seeds: str) -> list[dict[str, Any]]:
    plan = str(ROOT / "trajectories" / "straight_pass.yaml")
    cfg = grid_config([plan], ["nominal", "part_offset"], ["ltv_mpc"], seeds, [], None)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for index, (label, jobs, scheduler) in enumerate(CONFIGS):
            out = Path(folder) / f"r{index}.parquet"
            outcome = run_sweep(cfg, ROOT, out, jobs=jobs, scheduler=scheduler)
            case_s = [r["wall_s"] for r in outcome.rows]
            busy = sum(case_s)
            rows.append(
                {
                    "executor": label,
                    "cases": len(outcome.rows),
                    "wall_s": outcome.wall_s,
                    "mean_case_s": sum(case_s) / len(case_s),
                    "overhead_per_case_pct": 100 * (outcome.wall_s * outcome.workers - busy) / busy,
                }
            )
    base = rows[0]["wall_s"]
    for row in rows:
        row["speedup_vs_1_job"] = base / row["wall_s"]
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--seeds", default="0:6")
    args = parser.parse_args()
    rows = measure(args.seeds)
    header = [
        "executor",
        "cases",
        "wall [s]",
        "mean case [s]",
        "speed-up vs 1 job",
        "overhead per case",
    ]
    print_rows(
        rows,
        args.json,
        header,
        lambda r: [
            r["executor"],
            str(r["cases"]),
            f"{r['wall_s']:.1f}",
            f"{r['mean_case_s']:.2f}",
            f"{r['speedup_vs_1_job']:.2f}",
            f"{r['overhead_per_case_pct']:.1f} %",
        ],
    )


if __name__ == "__main__":
    main()

"""Every controller × shipped plan × (nominal + shipped scenarios), side by side: the sweep
``configs/sweeps/controllers.yaml`` run on the process pool or Dask, and its table.

Usage::

    python benchmarks/compare_controllers.py [--quick] [--controllers a,b] [--plans p,q]
        [--max-steps K] [--jobs N] [--scheduler local|tcp://…] [-o RESULTS] [--json]

The cases are the sweep definition's (the LTV-MPCs and the classical pair in every shipped
scenario, the NMPCs — seconds a step — nominal only), one row each in a Parquet results
file (``benchmarks/results/controllers.parquet``, git-ignored): a rerun runs only the cases
not in it yet, so an interrupted comparison resumes. ``--max-steps K`` cuts every run after
K control periods (``goal.max_steps``: the controllers still see the whole reference);
``--quick``: straight_pass, nominal and part_offset, the first 25 periods.

Per plan × scenario × controller (over the definition's seeds): EE RMS / max and the grasp
error to the true part [mm], grasp and overall success, min clearance [mm], collisions,
controlled stop, hardware limits exceeded, the goal reached, controller time per step
median / p95 [ms], solver failures. Markdown on stdout (``--json``: the groups).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any

from _rows import print_rows

from mmtrack.jobs.sweep import run_sweep, sweep_definition
from mmtrack.sweep.cases import Grid, SweepConfig, expand

ROOT = Path(__file__).resolve().parents[1]
DEFINITION = ROOT / "mmtrack" / "configs" / "sweeps" / "controllers.yaml"
RESULTS = ROOT / "benchmarks" / "results" / "controllers.parquet"
HEADER = [
    "plan", "scenario", "controller", "runs", "EE RMS / max [mm]", "grasp err [mm]",
    "success", "min clear [mm]", "coll", "stop", "limits", "goal", "step med / p95 [ms]",
    "fail",
]  # fmt: skip


def definition(args: argparse.Namespace) -> SweepConfig:
    """The shipped definition, narrowed by the command line."""
    config = sweep_definition(DEFINITION)
    assert config is not None
    plans = (
        tuple(f"../../../trajectories/{p}.yaml" for p in args.plans.split(","))
        if args.plans
        else None
    )
    chosen = set(args.controllers.split(",")) if args.controllers else None
    grids = []
    for grid in config.subgrids():
        controllers = tuple(c for c in grid.controllers if chosen is None or c in chosen)
        scenarios = ("nominal", "part_offset") if args.quick else grid.scenarios
        scenarios = tuple(s for s in scenarios if s in grid.scenarios)
        if controllers and scenarios:
            steps = {"goal.max_steps": (args.max_steps,)} if args.max_steps else {}
            grids.append(Grid(controllers=controllers, scenarios=scenarios, settings=steps))
    base = {"plans": plans} if plans else {}
    return config.model_copy(update={**base, "grids": tuple(grids)})


def groups(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows of each plan × scenario × controller × setting, summarized over the seeds."""
    keyed: dict[tuple[str, ...], list[dict[str, Any]]] = {}
    for row in rows:
        keyed.setdefault(
            (row["plan"], row["scenario"], row["controller"], row["setting"]), []
        ).append(row)
    out = []
    for (plan, scenario, controller, setting), members in sorted(keyed.items()):
        ok = [r for r in members if r["status"] == "ok"]

        def values(key: str, members: list[dict[str, Any]] = ok) -> list[float]:
            return [r[key] for r in members if r[key] == r[key]]  # NaN: not applicable

        out.append(
            {
                "plan": plan.removesuffix(".yaml"), "scenario": scenario,
                "controller": controller, "setting": setting, "runs": len(members),
                "failed_runs": [f"{r['status']}: {r['message'][:80]}" for r in members if r["status"] != "ok"],
                "ee_rms_mm": _median(values("ee_rms_mm")), "ee_max_mm": _max(values("ee_max_mm")),
                "grasp_error_mm": _max(values("grasp_error_mm")),
                "success": sum(bool(r["success"]) for r in members),
                "min_clearance_mm": min(values("min_clearance_mm"), default=None),
                "collisions": int(sum(values("collisions"))),
                "stops": len(values("controlled_stop_s")),
                "violations": int(max(values("violations"), default=0)),
                "goal_reached": sum(r["goal_reached"] is True for r in ok),
                "step_median_ms": _median(values("step_median_ms")),
                "step_p95_ms": _median(values("step_p95_ms")),
                "solver_failures": int(sum(values("solver_failures"))),
            }
        )  # fmt: skip
    return out


def _median(values: list[float]) -> float | None:
    return statistics.median(values) if values else None


def _max(values: list[float]) -> float | None:
    return max(values) if values else None


def _f(value: float | None, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def cells(g: dict[str, Any]) -> list[str]:
    n = g["runs"]
    if g["failed_runs"] and len(g["failed_runs"]) == n:
        return [g["plan"], g["scenario"], g["controller"], str(n), "; ".join(g["failed_runs"])] + [
            ""
        ] * 9
    return [
        g["plan"], g["scenario"], g["controller"], str(n),
        f"{_f(g['ee_rms_mm'], 3)} / {_f(g['ee_max_mm'])}", _f(g["grasp_error_mm"]),
        f"{g['success']}/{n}", _f(g["min_clearance_mm"], 0), str(g["collisions"]),
        str(g["stops"]), str(g["violations"]), f"{g['goal_reached']}/{n}",
        f"{_f(g['step_median_ms'])} / {_f(g['step_p95_ms'])}", str(g["solver_failures"]),
    ]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--controllers", default=None, help="a subset, comma-separated")
    parser.add_argument("--plans", default=None, help="straight_pass,curved_pass,…")
    parser.add_argument("--max-steps", type=int, default=None)
    parser.add_argument("--jobs", type=int, default=None)
    parser.add_argument("--scheduler", default=None)
    parser.add_argument("-o", "--output", type=Path, default=RESULTS)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.quick:
        args.plans = args.plans or "straight_pass"
        args.max_steps = args.max_steps or 25
    config = definition(args)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    outcome = run_sweep(config, DEFINITION.parent, args.output, args.jobs, args.scheduler)
    ran = f"{outcome.ran} run, {outcome.skipped} from {args.output}"
    print(
        f"# {time.strftime('%Y-%m-%d')} · {outcome.workers} workers · {ran} · {time.perf_counter() - start:.0f} s"
    )
    ids = {case.case_id for case in expand(config, DEFINITION.parent)}  # the file may hold more
    print_rows(groups([r for r in outcome.rows if r["case_id"] in ids]), args.json, HEADER, cells)


if __name__ == "__main__":
    main()

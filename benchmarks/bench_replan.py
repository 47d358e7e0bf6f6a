"""Getting around what is in the way: the replanning stage (mmtrack.replan) on every shipped
plan and on generated ones, with the shipped obstacle scenarios and randomized ones.

Usage: python benchmarks/bench_replan.py [--seeds N] [--first-seed S] [--jobs J] [--json]
       [--plan FILE …] [--fixed NAME|FILE …]   (other plans / scenarios than the default set)

Part 1, one run each: every plan (shipped, and generated with other lengths, curvatures and
stations: benchmarks/results/plans/) × obstacle_path, obstacle_posts, obstacle_crossing,
obstacle_wall. Part 2, seeds 0…N−1 per plan: obstacles_random (one post or box within
±0.6 m of the path on its free stretches: before, between or after the grasp and the place,
1.5–3 s warning), realistic_in_path, and obstacles_at_pick (the same obstacles within
±1.5 m of the pick, where the grasp as planned is mostly impossible). A draw the plan has no
room for (no free stretch) is counted apart (n/a), not as a failure.

Per row: goal reached, grasp made, collisions, least clearance [mm], hardware limits
exceeded (1 kHz), replans, time lost [s], replan compute [ms], the replanner's verdict when
it gave up. Per randomized group: success (goal reached, grasp made, no collision, no
hardware limit exceeded) with its 95 % Wilson interval, stated verdicts (replan_failed and
a controlled stop before contact), time lost p50/p95, compute p50/p99/max, side switches.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GENERATED = ROOT / "benchmarks" / "results" / "plans"
SHIPPED = ("straight_pass", "curved_pass", "pick_and_place")
OTHER_PLANS = {  # name: generator settings (mmtrack generate --set …)
    "gen_straight_long": ("straight", ["station_distance=4.5", "base_speed=0.4"]),
    "gen_curved_tight": ("curved", ["turn_radius=2.0", "station_distance=3.0"]),
    "gen_pick_place_far": ("pick_place", ["place_distance=5.0", "station_distance=3.5"]),
}
FIXED = ("obstacle_path", "obstacle_posts", "obstacle_crossing", "obstacle_wall")
RANDOM = ("obstacles_random", "realistic_in_path", "obstacles_at_pick")


def plans() -> dict[str, Path]:
    GENERATED.mkdir(parents=True, exist_ok=True)
    out = {name: ROOT / "trajectories" / f"{name}.yaml" for name in SHIPPED}
    for name, (shape, settings) in OTHER_PLANS.items():
        path = GENERATED / f"{name}.yaml"
        sets = [x for s in settings for x in ("--set", s)]
        command = [sys.executable, "-m", "mmtrack", "generate", "--shape", shape, *sets]
        subprocess.run([*command, "-o", str(path), "--force", "-q"], check=True)
        out[name] = path
    return out


def case(plan: str, path: str, scenario: str, seed: int) -> dict[str, Any]:
    from mmtrack.errors import MmtrackError, NotApplicable
    from mmtrack.jobs.simulate import SimulateConfig, run_simulate

    row: dict[str, Any] = {"plan": plan, "scenario": scenario, "seed": seed}
    try:
        job = run_simulate(path, SimulateConfig(), scenarios=[scenario], seed=seed)
    except NotApplicable as exc:  # the plan has no room for the draw: counted apart
        return {**row, "error": str(exc), "applicable": False}
    except MmtrackError as exc:
        return {**row, "error": str(exc), "applicable": True}
    stats, events = job.statistics, job.run.events
    replans = [e for e in events if e["event"] == "replan"]
    failed = [e for e in events if e["event"] == "replan_failed"]
    tried = replans + failed
    sides: dict[str, set[str]] = {}
    for e in replans:
        if e["side"] is not None:
            sides.setdefault(e["obstacle"], set()).add(e["side"])
    s = stats.scenario
    return {
        **row,
        "error": None,
        "applicable": True,
        "goal": bool(stats.goal.reached),
        "grasp": s.grasp_success is not False,
        "collisions": s.collision_count,
        "clearance_mm": s.min_clearance_mm,
        "violations": list(stats.violations),
        "stopped": s.controlled_stop_s is not None,
        "replans": len(replans),
        "time_lost_s": s.time_lost_s,
        "compute_ms": [float(e["compute_ms"]) for e in tried],
        "switches": sum(len(v) - 1 for v in sides.values()),
        "verdict": "; ".join(f"{e['reason']} ({e['obstacle']})" for e in failed),
    }


def success(r: dict[str, Any]) -> bool:
    return bool(
        r["error"] is None
        and r["goal"]
        and r["grasp"]
        and not r["collisions"]
        and not r["violations"]
    )


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    if n == 0:
        return math.nan, math.nan
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def run_all(cases: list[tuple[str, str, str, int]], jobs: int) -> list[dict[str, Any]]:
    with ProcessPoolExecutor(jobs) as pool:
        return list(pool.map(case, *zip(*cases, strict=True)))


def print_fixed(rows: list[dict[str, Any]]) -> None:
    print(
        f"{'plan':<20}{'scenario':<19}{'goal':>5}{'grasp':>6}{'coll':>5}{'clear mm':>9}"
        f"{'>100%':>6}{'replans':>8}{'lost s':>7}{'ms':>6}  verdict"
    )
    for r in rows:
        if r["error"]:
            print(f"{r['plan']:<20}{r['scenario']:<19}error: {r['error'][:90]}")
            continue
        clear = "" if r["clearance_mm"] is None else f"{r['clearance_mm']:.0f}"
        ms = f"{max(r['compute_ms']):.0f}" if r["compute_ms"] else ""
        print(
            f"{r['plan']:<20}{r['scenario']:<19}{'y' if r['goal'] else 'n':>5}"
            f"{'y' if r['grasp'] else 'n':>6}{r['collisions']:5d}{clear:>9}{len(r['violations']):6d}"
            f"{r['replans']:8d}{r['time_lost_s']:7.2f}{ms:>6}  {r['verdict'][:60]}"
        )


def summary(every: list[dict[str, Any]]) -> dict[str, Any]:
    rows = [r for r in every if r["applicable"]]
    ok = [r for r in rows if r["error"] is None]
    wins = sum(success(r) for r in rows)
    low, high = wilson(wins, len(rows))
    lost = [r["time_lost_s"] for r in ok if r["replans"]]
    compute = [ms for r in ok for ms in r["compute_ms"]]
    stated = sum(bool(r["verdict"]) and not r["collisions"] for r in ok if not success(r))
    return {
        "cases": len(rows),
        "not_applicable": len(every) - len(rows),
        "success": wins,
        "success_rate": wins / len(rows) if rows else math.nan,
        "wilson95": (low, high),
        "errors": len(rows) - len(ok),
        "collisions": sum(r["collisions"] > 0 for r in ok),
        "limits_exceeded": sum(bool(r["violations"]) for r in ok),
        "failed_with_a_verdict_no_contact": stated,
        "replanned": len(lost),
        "time_lost_p50_s": float(np.median(lost)) if lost else math.nan,
        "time_lost_p95_s": float(np.percentile(lost, 95)) if lost else math.nan,
        "compute_p50_ms": float(np.median(compute)) if compute else math.nan,
        "compute_p99_ms": float(np.percentile(compute, 99)) if compute else math.nan,
        "compute_max_ms": max(compute) if compute else math.nan,
        "side_switches": sum(r.get("switches", 0) for r in ok),
    }


def print_summary(name: str, s: dict[str, Any]) -> None:
    low, high = s["wilson95"]
    print(
        f"{name:<40}{s['success']:>5}/{s['cases']:<5}{100 * s['success_rate']:6.1f} % "
        f"[{100 * low:5.1f}, {100 * high:5.1f}]  coll {s['collisions']:3d}  >100% "
        f"{s['limits_exceeded']:3d}  verdicts {s['failed_with_a_verdict_no_contact']:3d}  "
        f"lost p50/p95 {s['time_lost_p50_s']:.2f}/{s['time_lost_p95_s']:.2f} s  compute "
        f"p50/p99/max {s['compute_p50_ms']:.0f}/{s['compute_p99_ms']:.0f}/"
        f"{s['compute_max_ms']:.0f} ms  switches {s['side_switches']}  errors {s['errors']}  "
        f"n/a {s['not_applicable']}"
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, default=20, help="seeds per plan, part 2")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--skip-fixed", action="store_true")
    parser.add_argument("--plan", action="append", type=Path, help="instead of the default plans")
    parser.add_argument("--fixed", action="append", help="instead of the fixed scenarios")
    args = parser.parse_args()
    paths = {f.stem: f for f in args.plan} if args.plan else plans()
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    out: dict[str, Any] = {"seeds": [seeds.start, seeds.stop]}
    if not args.skip_fixed:
        named = args.fixed or FIXED
        fixed = run_all([(p, str(f), s, 0) for p, f in paths.items() for s in named], args.jobs)
        print_fixed(fixed)
        out["fixed"] = fixed
    print()
    for scenario in RANDOM:
        cases = [(p, str(f), scenario, k) for p, f in paths.items() for k in seeds]
        rows = run_all(cases, args.jobs)
        out[scenario] = {"all": summary(rows)}
        print_summary(f"{scenario}, every plan", out[scenario]["all"])
        for plan in paths:
            group = summary([r for r in rows if r["plan"] == plan])
            out[scenario][plan] = group
            print_summary(f"  {plan}", group)
        verdicts: dict[str, int] = {}
        for r in rows:
            if r["applicable"] and not success(r):
                key = (
                    r["error"]
                    or r["verdict"]
                    or (
                        "collision"
                        if r["collisions"]
                        else f"limits {','.join(r['violations'])[:40]}"
                        if r["violations"]
                        else "goal not reached"
                        if not r["goal"]
                        else "grasp missed"
                    )
                )
                verdicts[key[:90]] = verdicts.get(key[:90], 0) + 1
        for key, n in sorted(verdicts.items(), key=lambda kv: -kv[1])[:8]:
            print(f"    {n:4d} × {key}")
    if args.json:
        print(json.dumps(out, default=str))


if __name__ == "__main__":
    main()

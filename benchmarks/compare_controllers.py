"""Every controller × shipped plan × (nominal + shipped scenarios), side by side.

Usage::

    python benchmarks/compare_controllers.py [--quick] [--controllers a,b] [--plans p,q]
        [--scenarios nominal,part_offset,...] [--nmpc-scenarios ...] [--max-steps K]
        [--seed N] [--json FILE]

Controllers are shipped controller configs (``configs/controllers``): ``ltv_mpc``
(parametrized, p = 4, the default), ``ltv_mpc_precise`` (p = 10, knots dense
near the start), ``ltv_mpc_full`` (p = N), ``nmpc`` (IPOPT, exact
Hessian), ``nmpc_gn`` (IPOPT, Gauss–Newton Hessian), ``nmpc_sqp`` (sqpmethod) and
``classical``. The NMPCs take seconds per step, so by default they run the nominal
case only (``--nmpc-scenarios`` widens that). ``--max-steps K`` runs every controller
on the first K control periods of each plan (the same truncated runs for all).
``--quick``: straight_pass, nominal + part_offset (NMPCs nominal), first 25 steps.

Per run: end-effector RMS / max [mm] over the run and in the grasp window, grasp
success (error to the true part ≤ 5 mm over the window), min clearance [m],
collisions, controlled stop [s], limits exceeded (count of limits over 100 %),
controller time per step median / p95 / max [ms], real-time factor, solver failures.
The table goes to stdout; ``--json`` also writes every row.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

from mmtrack.errors import SolverError
from mmtrack.jobs.simulate import load_simulate_config, make_controller, scenario_path
from mmtrack.model.robot import RobotModel, load_robot
from mmtrack.model.trajectory import Reference
from mmtrack.plan.files import read_plan_file
from mmtrack.plan.retime import retime
from mmtrack.plan.validate import build_plan
from mmtrack.report.statistics import summarize
from mmtrack.sim.loop import simulate
from mmtrack.sim.runtime import scenario_plant
from mmtrack.sim.scenario import Scenario, load_scenarios

ROOT = Path(__file__).resolve().parents[1]
CONTROLLERS = (
    "ltv_mpc",
    "ltv_mpc_precise",
    "ltv_mpc_full",
    "nmpc",
    "nmpc_gn",
    "nmpc_sqp",
    "classical",
)
NMPCS = ("nmpc", "nmpc_gn", "nmpc_sqp")
SCENARIOS = tuple(
    sorted(p.stem for p in (ROOT / "mmtrack" / "configs" / "scenarios").glob("*.yaml"))
)


def head(reference: Reference, steps: int) -> Reference:
    """The first ``steps`` samples of ``reference`` (windows kept only if they start inside)."""
    K = len(reference.t)
    if steps >= K:
        return reference
    cut = {
        f.name: getattr(reference, f.name)[:steps]
        for f in dataclasses.fields(reference)
        if isinstance(getattr(reference, f.name), np.ndarray)
        and getattr(reference, f.name).shape[:1] == (K,)
    }
    end = reference.t[steps - 1]
    for name in ("grasp_window", "place_window"):
        window = getattr(reference, name)
        if window is not None and window[0] > end:
            cut[name] = None
    return dataclasses.replace(reference, **cut)


class FullLookahead:
    """A controller that sees the whole reference while the run covers only its head, so a
    truncated run tracks exactly as the first steps of the full run do (no stop at the cut)."""

    def __init__(self, controller: object, reference: Reference) -> None:
        self._controller, self._reference = controller, reference

    def reset(self, reference: Reference) -> None:
        self._controller.reset(self._reference)  # type: ignore[attr-defined]

    def __getattr__(self, name: str) -> object:
        return getattr(self._controller, name)


def run_row(
    robot: RobotModel,
    reference: Reference,
    steps: int | None,
    plan: str,
    controller: str,
    scenario: Scenario,
    seed: int,
) -> dict:
    """One closed-loop run; ``steps`` limits it to the first control periods."""
    cfg = load_simulate_config(None, controller, [])
    plant = scenario_plant(robot, scenario, cfg.plant)
    tic = time.perf_counter()
    ctrl = make_controller(robot, cfg, scenario)
    build = time.perf_counter() - tic
    if steps:
        ctrl = FullLookahead(ctrl, reference)  # type: ignore[assignment]
        reference = head(reference, steps)
    try:
        run = simulate(robot, plant, reference, ctrl, scenario=scenario, seed=seed)
    except SolverError as exc:  # a diverged loop is a result, not a crash of the table
        return {
            "controller": controller,
            "plan": plan,
            "scenario": scenario.name,
            "error": str(exc),
        }
    s = summarize(robot, run)
    grasp = s.grasp
    return {
        "controller": controller,
        "plan": plan,
        "scenario": scenario.name,
        "steps": s.steps,
        "ee_rms_mm": s.errors.ee_pos_rms_mm,
        "ee_max_mm": s.errors.ee_pos_max_mm,
        "grasp_rms_mm": None if grasp is None else grasp.ee_pos_rms_mm,
        "grasp_max_mm": None if grasp is None else grasp.ee_pos_max_mm,
        "grasp_success": s.scenario.grasp_success,
        "grasp_true_part_max_mm": s.scenario.grasp_error_max_mm,
        "min_clearance_m": None
        if s.scenario.min_clearance_mm is None
        else 1e-3 * s.scenario.min_clearance_mm,
        "collisions": s.scenario.collision_count,
        "controlled_stop_s": s.scenario.controlled_stop_s,
        "limits_over_100pct": len(s.violations),
        "ctrl_median_ms": s.solver.median_ms,
        "ctrl_p95_ms": s.solver.p95_ms,
        "ctrl_max_ms": s.solver.max_ms,
        "real_time_factor": s.real_time_factor,
        "solver_failures": s.solver.failures,
        "build_s": build,
        "error": None,
    }


def _fmt(value: object, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def table(rows: list[dict]) -> list[str]:
    """The table's header and one line per row."""
    lines = [
        f"{'controller':<16}{'plan':<15}{'scenario':<14}{'EE rms':>7}{'max':>7}{'grasp':>7}"
        f"{'gmax':>7}{'ok':>4}{'clear':>7}{'coll':>5}{'stop':>6}{'>lim':>5}{'med ms':>9}"
        f"{'p95':>9}{'max':>9}{'RTF':>7}{'fail':>5}"
    ]
    for r in rows:
        head = f"{r['controller']:<16}{r['plan']:<15}{r['scenario']:<14}"
        if r["error"]:
            lines.append(head + r["error"])
            continue
        lines.append(
            head + f"{r['ee_rms_mm']:7.2f}"
            f"{r['ee_max_mm']:7.2f}{_fmt(r['grasp_rms_mm'], '7.2f'):>7}"
            f"{_fmt(r['grasp_max_mm'], '7.2f'):>7}{'y' if r['grasp_success'] else 'n':>4}"
            f"{_fmt(r['min_clearance_m'], '7.3f'):>7}{r['collisions']:5d}"
            f"{_fmt(r['controlled_stop_s'], '6.1f'):>6}{r['limits_over_100pct']:5d}"
            f"{r['ctrl_median_ms']:9.2f}{r['ctrl_p95_ms']:9.2f}{r['ctrl_max_ms']:9.1f}"
            f"{r['real_time_factor']:7.2f}{r['solver_failures']:5d}"
        )
    return lines


def _machine() -> str:
    model = platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        names = [
            ln.split(":", 1)[1].strip()
            for ln in cpuinfo.read_text().splitlines()
            if ln.startswith("model name")
        ]
        model = f"{names[0]} × {len(names)}" if names else model
    return f"{model} · Python {platform.python_version()}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--controllers", default=",".join(CONTROLLERS))
    parser.add_argument("--plans", default="straight_pass,curved_pass,pick_and_place")
    parser.add_argument("--scenarios", default=",".join(("nominal", *SCENARIOS)))
    parser.add_argument("--nmpc-scenarios", default="nominal")
    parser.add_argument("--max-steps", type=int, default=None)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    if args.quick:
        args.plans, args.scenarios = "straight_pass", "nominal,part_offset"
        args.nmpc_scenarios = "nominal"
        args.max_steps = args.max_steps or 25
    robot = load_robot()
    rows = []
    for plan in args.plans.split(","):
        reference = retime(
            robot, build_plan(read_plan_file(ROOT / "trajectories" / f"{plan}.yaml"), robot)
        ).reference
        for name in args.scenarios.split(","):
            scenario = Scenario() if name == "nominal" else load_scenarios([scenario_path(name)])
            if scenario.plans and plan not in scenario.plans:
                continue  # its obstacles are placed for other plans
            for controller in args.controllers.split(","):
                if controller in NMPCS and name not in args.nmpc_scenarios.split(","):
                    continue
                rows.append(
                    run_row(robot, reference, args.max_steps, plan, controller, scenario, args.seed)
                )
                print(table(rows[-1:])[-1], file=sys.stderr, flush=True)  # progress
    steps = f" · first {args.max_steps} steps" if args.max_steps else ""
    print(f"# {time.strftime('%Y-%m-%d')} · {_machine()} · seed {args.seed}{steps}")
    print("\n".join(table(rows)))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()

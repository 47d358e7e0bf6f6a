"""Where the controller's time goes: the step beside the QP solve alone, and the closed
loop's real-time factor end to end, for each dynamics backend (the issue-13 measurements).

Usage: python benchmarks/bench_step.py [--json] [--plan trajectories/pick_and_place.yaml]
       [--backends compiled,casadi,pinocchio] [--kernels-only | --sections]

``--sections``: only the median time of each part of the default's step over a run of the
plan (linearization, problem rows, condensing, QP assembly, DAQP), in this process.

First the kernels, timed in this process side by side: the condensing of one horizon (the
default controller's first 100 on the plan: C for ``compiled``, numpy otherwise), one
plant period (20 RK4 substeps), one RK4 step's Jacobians, a horizon of 40 linearizations,
per backend [ms].
Then for the default LTV-MPC (p = 4), the unparametrized one (p = N) and the default in
the ``everything`` scenario (linearized about its prediction while avoiding), with every
backend (``MMTRACK_BACKEND``): controller time per step and QP solve time per step,
median / p95 / p99 / max [ms], the ratio step ÷ solve of the medians; ``mmtrack plan PLAN
&& mmtrack simulate`` timed as processes (start-up included) and the loop alone (the run
file's wall time), as real-time factors.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from _rows import print_rows

ROOT = Path(__file__).resolve().parents[1]
CASES = (
    ("p = 4, N = 40 (default)", []),
    ("p = N = 40", ["--controller", "ltv_mpc_full"]),
    ("default, everything", ["--scenario", "everything", "--seed", "1"]),
)
BACKENDS = ("compiled", "casadi", "pinocchio")


def _mmtrack(*args: str, backend: str = "auto") -> float:
    """Run ``mmtrack ARGS`` as a process with ``MMTRACK_BACKEND=backend``; its wall time [s]."""
    start = time.perf_counter()
    env = {**os.environ, "MMTRACK_BACKEND": backend}
    command = [sys.executable, "-m", "mmtrack", *args]
    subprocess.run(command, check=True, capture_output=True, env=env)
    return time.perf_counter() - start


def kernels(backends: list[str], repeats: int = 200) -> list[dict[str, Any]]:
    """Median time [ms] of one plant period, one step's Jacobians, 40 linearizations."""
    from mmtrack.control.condense_compiled import condenser
    from mmtrack.control.linearize import linearize_along, rk4_step_jacobians
    from mmtrack.model.robot import load_robot
    from mmtrack.sim.plant import Plant

    horizons = recorded_horizons()
    robot = load_robot("smb_ur5")
    rng = np.random.default_rng(0)
    x = np.concatenate(([0.1, 0.2, 0.3, 0.4, 0.1], rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6)))
    u = np.concatenate(([0.2, -0.1], rng.uniform(-5, 5, 6)))
    U = np.repeat(u[None], 40, axis=0)
    dU = np.zeros_like(U)
    rows = []
    for backend in backends:
        os.environ["MMTRACK_BACKEND"] = backend
        plant = Plant(robot)
        rollout = [x]  # the states to expand about
        for _ in range(40):
            rollout.append(plant.advance(rollout[-1], u, 0.02))
        X = np.array(rollout)
        condense = condenser()
        calls = {
            "condense": lambda c=condense: [c(problem) for problem in horizons],
            "plant_period": lambda p=plant: p.advance_sampled(x, u, 0.02),
            "step_jacobians": lambda p=plant: rk4_step_jacobians(p, x, u, 0.02),
            "linearize_40": lambda p=plant, X=X: linearize_along(p, X, U, np.zeros(17), dU, 0.02),
        }
        row: dict[str, Any] = {"backend": backend}
        for name, call in calls.items():
            n = repeats // 10 if name in ("linearize_40", "condense") else repeats
            times = []
            for _ in range(n):
                start = time.perf_counter()
                call()
                times.append(time.perf_counter() - start)
            row[name] = 1e3 * float(np.median(times))
        row["condense"] /= len(horizons)  # one horizon
        rows.append(row)
    os.environ.pop("MMTRACK_BACKEND")
    return rows


def _quantiles(ms: np.ndarray) -> dict[str, float]:
    return {
        "median": float(np.median(ms)),
        "p95": float(np.percentile(ms, 95)),
        "p99": float(np.percentile(ms, 99)),
        "max": float(ms.max()),
    }


def measure(plan: Path, backends: list[str]) -> list[dict[str, Any]]:
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        reference = Path(folder) / "ref.h5"
        for backend in backends:  # compile (or find) the library before timing anything
            _mmtrack("plan", str(plan), "-o", str(reference), "-q", "--force", backend=backend)
        for (label, options), backend in itertools.product(CASES, backends):
            run = Path(folder) / f"run-{backend}.h5"
            plan_s = _mmtrack(
                "plan", str(plan), "-o", str(reference), "-q", "--force", backend=backend
            )
            sim_s = _mmtrack(
                "simulate",
                str(reference),
                "-o",
                str(run),
                "-q",
                "--force",
                *options,
                backend=backend,
            )
            with h5py.File(run) as f:
                step = 1e3 * f["run/controller_time"][:]
                solve = 1e3 * f["run/solve_time"][:]
                motion = float(f["run/t"][-1] - f["run/t"][0])
                loop_s = float(f.attrs["wall_s"])
            rows.append(
                {
                    "plan": plan.name,
                    "controller": label,
                    "backend": backend,
                    "step_ms": _quantiles(step),
                    "solve_ms": _quantiles(solve),
                    "step_over_solve": float(np.median(step) / np.median(solve)),
                    "duration_s": motion,
                    "rtf_loop": motion / loop_s,
                    "rtf_end_to_end": motion / (plan_s + sim_s),
                }
            )
    return rows


def recorded_horizons(steps: int = 100) -> list[Any]:
    """The LTV problems the default controller condenses over the first ``steps`` periods of
    the pick-and-place plan (the real structure: hat basis, input map, rows)."""
    import mmtrack
    from mmtrack.control import factory
    from mmtrack.control.solvers.ltv_qp import LTVQPSolver

    horizons: list[Any] = []

    class Recording(LTVQPSolver):
        def _qp_problem(self, *args: Any) -> Any:
            horizons.append(super()._qp_problem(*args))
            return horizons[-1]

    factory.LTVQPSolver = Recording  # type: ignore[misc]
    try:
        plan = str(ROOT / "trajectories" / "pick_and_place.yaml")
        mmtrack.simulate(plan, overrides=[f"goal.max_steps={steps}"])
    finally:
        factory.LTVQPSolver = LTVQPSolver  # type: ignore[misc]
    return horizons


def sections(plan: Path) -> dict[str, float]:
    """Median wall time [ms] per step of each part of the default controller's step over a
    whole run of ``plan`` (``time.perf_counter`` around each part, in this process)."""
    import mmtrack
    from mmtrack.control import condense, mpc, qp
    from mmtrack.control.solvers import ltv_qp

    parts = {
        "step (MPCController.step)": (mpc.MPCController, "step"),
        "solver (LTVQPSolver.solve)": (ltv_qp.LTVQPSolver, "solve"),
        "linearization (one new sample)": (ltv_qp.LTVQPSolver, "_horizon_model"),
        "problem rows (LTVProblem)": (ltv_qp.LTVQPSolver, "_qp_problem"),
        "condensing (prediction, cost)": (ltv_qp, "condenser"),
        "QP assembly (rows, bounds)": (condense.Condensed, "qp"),
        "QP solve (DAQP and its binding)": (qp.QPSolver, "solve"),
    }
    times: dict[str, list[float]] = {name: [] for name in parts}
    originals = []

    def timed(name: str, function: Any) -> Any:
        def call(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            result = function(*args, **kwargs)
            times[name].append(time.perf_counter() - start)
            return result

        return call

    for name, (owner, attribute) in parts.items():
        original = getattr(owner, attribute)
        originals.append((owner, attribute, original))
        if attribute == "condenser":  # the solver's condensing is what the factory returns
            setattr(owner, attribute, lambda name=name, make=original: timed(name, make()))
        else:
            setattr(owner, attribute, timed(name, original))
    try:
        mmtrack.simulate(str(plan))
    finally:
        for owner, attribute, original in originals:
            setattr(owner, attribute, original)
    return {name: 1e3 * float(np.median(ms)) for name, ms in times.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print JSON rows")
    parser.add_argument("--plan", type=Path, default=ROOT / "trajectories" / "pick_and_place.yaml")
    parser.add_argument("--backends", default=",".join(BACKENDS))
    parser.add_argument("--kernels-only", action="store_true", help="skip the closed-loop runs")
    parser.add_argument(
        "--sections", action="store_true", help="only where the default's step time goes"
    )
    args = parser.parse_args()
    if args.sections:
        split = sections(args.plan)
        if args.json:
            print(json.dumps(split, indent=1))
            return
        rows = [{"part": k, "ms": v} for k, v in split.items()]
        print_rows(
            rows,
            False,
            ["part of the step", "median [ms]"],
            lambda r: [r["part"], f"{r['ms']:.3f}"],
        )
        return
    backends = args.backends.split(",")
    kernel_rows = kernels(backends)
    rows = [] if args.kernels_only else measure(args.plan, backends)
    if args.json:
        print(json.dumps({"kernels": kernel_rows, "runs": rows}, indent=1))
        return
    kernel_header = [
        "backend",
        "condensing one horizon",
        "plant period (20 RK4 substeps)",
        "one step's A, B",
        "40 linearizations",
    ]
    print_rows(
        kernel_rows,
        False,
        kernel_header,
        lambda k: [
            k["backend"],
            f"{k['condense']:.3f} ms",
            f"{k['plant_period']:.3f} ms",
            f"{k['step_jacobians']:.3f} ms",
            f"{k['linearize_40']:.2f} ms",
        ],
    )
    if not rows:
        return
    print()
    header = [
        "plan", "controller", "backend", "step median / p95 / p99 / max [ms]",
        "QP solve median / p95 / p99 / max [ms]", "step ÷ solve",
        "real-time factor loop / end to end",
    ]  # fmt: skip
    print_rows(rows, False, header, _run_cells)


def _quartet(q: dict[str, float]) -> str:
    return f"{q['median']:.3f} / {q['p95']:.3f} / {q['p99']:.3f} / {q['max']:.2f}"


def _run_cells(r: dict[str, Any]) -> list[str]:
    return [
        f"{r['plan']} ({r['duration_s']:.1f} s)",
        r["controller"],
        r["backend"],
        _quartet(r["step_ms"]),
        _quartet(r["solve_ms"]),
        f"{r['step_over_solve']:.1f}",
        f"{r['rtf_loop']:.1f} / {r['rtf_end_to_end']:.1f}",
    ]


if __name__ == "__main__":
    main()

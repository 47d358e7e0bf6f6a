"""QP solver benchmark on the QPs the LTV-MPC actually builds.

Usage: python benchmarks/bench_qp.py [--json]

Records the condensed QPs of a closed-loop run on the straight plan (every 5th
step, nominal and from a 5 cm / 5° offset), for the parametrized MPC (p = 4)
and the unparametrized one (p = N = 40), then solves each with every solver.
Accuracy: largest deviation of the first input from qpOASES (an exact active-set
solve), relative to the input's limit. Prints a table; --json adds one object.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from mmtrack.control.condense import SLACKS
from mmtrack.control.config import MPCConfig
from mmtrack.control.factory import ltv_mpc
from mmtrack.control.qp import SOLVERS, QPSolver
from mmtrack.model.robot import load_robot
from mmtrack.plan.generator import GeneratorConfig, generate_plan
from mmtrack.plan.retime import retime
from mmtrack.sim.loop import InitialOffset, simulate
from mmtrack.sim.plant import Plant


def record(robot, ref, cfg, offset):
    ctrl = ltv_mpc(robot, cfg)
    solve, qps, count = ctrl.solver.qp.solve, [], [0]

    def spy(qp):
        count[0] += 1
        if count[0] % 5 == 0:
            qps.append(qp)
        return solve(qp)

    ctrl.solver.qp.solve = spy
    simulate(robot, Plant(robot), ref, ctrl, offset)
    return qps, ctrl


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    robot = load_robot()
    ref = retime(robot, generate_plan(robot, GeneratorConfig(shape="straight"))).reference
    results = []
    for label, cfg in (
        ("p=4", MPCConfig()),
        ("p=N=40", MPCConfig(basis="identity", basis_size=40)),
    ):
        qps, ctrl = [], None
        for offset in (None, InitialOffset(0.05, 0.0, np.radians(5))):
            recorded, ctrl = record(robot, ref, cfg, offset)
            qps += recorded
        nu = ctrl.model.layout.nu
        u_max = ctrl.model.u_max
        reference = QPSolver("qpoases")
        first = []
        for qp in qps:
            z = reference.solve(qp).z[:-SLACKS]
            first.append(z)
        for name in SOLVERS:
            solver = QPSolver(name)
            times, errors, failures = [], [], 0
            for qp, z_ref in zip(qps, first, strict=True):
                start = time.perf_counter()
                result = solver.solve(qp)
                times.append(time.perf_counter() - start)
                if not result.ok:
                    failures += 1
                    continue
                # first input deviation: rows 0..nu-1 of the input block of A give δu_0
                du = qp.A[:nu, :-SLACKS] @ (result.z[:-SLACKS] - z_ref)
                errors.append(float(np.max(np.abs(du) / u_max)))
            ms = 1e3 * np.array(times)
            results.append(
                {
                    "mpc": label,
                    "solver": name,
                    "qps": len(qps),
                    "variables": qps[0].n,
                    "constraints": int(qps[0].A.shape[0]),
                    "median_ms": float(np.median(ms)),
                    "p95_ms": float(np.percentile(ms, 95)),
                    "max_first_input_error_pct_of_limit": 100 * max(errors)
                    if errors
                    else float("nan"),
                    "failures": failures,
                }
            )
    print(
        f"{'mpc':<8}{'solver':<9}{'QPs':>5}{'vars':>6}{'rows':>6}{'median ms':>11}{'p95 ms':>9}"
        f"{'first-input err % of limit':>28}{'fail':>6}"
    )
    for r in results:
        print(
            f"{r['mpc']:<8}{r['solver']:<9}{r['qps']:>5}{r['variables']:>6}{r['constraints']:>6}"
            f"{r['median_ms']:>11.3f}{r['p95_ms']:>9.3f}{r['max_first_input_error_pct_of_limit']:>28.2e}"
            f"{r['failures']:>6}"
        )
    if args.json:
        print(json.dumps({"results": results}))


if __name__ == "__main__":
    main()

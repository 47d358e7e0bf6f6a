"""Nominal precision against the NMPC, and command smoothness under sensor noise (issue 13).

Usage: python benchmarks/bench_precision.py [--converged] [--json]

Per shipped plan, nominal (seed 1): EE RMS and grasp max [mm] and the controller's median
step [ms] of the default LTV-MPC, of ``ltv_mpc_precise`` and of the real-time-iteration
NMPC (``nmpc_rti``), each with the reference made consistent with the zero-order hold
(the default, ``mpc.feedforward_effort``) and with the planned inverse dynamics held
(``--set mpc.feedforward_effort=null``); ``--converged`` adds ``nmpc_gn`` (the converged
NMPC, ~0.4 s a step). Then ``noise_delay`` against nominal: the input-rate RMS of every
command channel as a ratio to the nominal run's (channels whose nominal rate is below
0.01 left out: a straight plan does not turn), its largest, and the grasp max, for the
default with and without the state filter and for ``ltv_mpc_precise``, and the share of
periods whose base-acceleration command jumps by more than half its range.
"""

from __future__ import annotations

import argparse
import json
import platform
from typing import Any

import numpy as np

import mmtrack

PLANS = ("straight_pass", "curved_pass", "pick_and_place")
PLANNED = "mpc.feedforward_effort=null"


def _job(plan: str, controller: str, overrides: list[str], scenarios: list[str]) -> Any:
    return mmtrack.simulate(
        f"trajectories/{plan}.yaml",
        controller=controller,
        scenarios=scenarios,
        seed=1,
        overrides=overrides,
    )


def _run(plan: str, controller: str, overrides: list[str], scenarios: list[str]) -> Any:
    return _job(plan, controller, overrides, scenarios).statistics


def _jumps(job: Any) -> float:
    """Percentage of periods whose base-acceleration command changes by more than half its
    range (2 × the limit) from the period before."""
    v_dot = job.run.command[:, 0]
    return 100.0 * float(np.mean(np.abs(np.diff(v_dot)) > job.robot.u_max[0]))


def nominal_rows(converged: bool) -> list[dict[str, Any]]:
    cases = [("ltv_mpc", []), ("ltv_mpc_precise", []), ("nmpc_rti", [])]
    cases += [(name, [PLANNED]) for name, _ in cases]
    if converged:
        cases += [("nmpc_gn", []), ("nmpc_gn", [PLANNED])]
    rows = []
    for plan in PLANS:
        for controller, overrides in cases:
            s = _run(plan, controller, overrides, [])
            rows.append(
                {
                    "plan": plan,
                    "controller": controller,
                    "feedforward": "planned" if overrides else "consistent",
                    "ee_rms_mm": s.errors.ee_pos_rms_mm,
                    "grasp_max_mm": s.scenario.grasp_error_max_mm,
                    "step_median_ms": s.solver.median_ms,
                }
            )
            print(_format_nominal(rows[-1]), flush=True)
    return rows


def _format_nominal(r: dict[str, Any]) -> str:
    return (
        f"{r['plan']:<16}{r['controller']:<17}{r['feedforward']:<12}{r['ee_rms_mm']:10.6f}"
        f"{r['grasp_max_mm']:10.6f}{r['step_median_ms']:9.2f}"
    )


def noise_rows() -> list[dict[str, Any]]:
    cases = [("ltv_mpc", []), ("ltv_mpc", ["state_filter.enabled=false"]), ("ltv_mpc_precise", [])]
    rows = []
    for plan in PLANS:
        for controller, overrides in cases:
            nominal = _run(plan, controller, overrides, []).command_rate_rms
            noisy_job = _job(plan, controller, overrides, ["noise_delay"])
            noisy = noisy_job.statistics
            ratios = {k: noisy.command_rate_rms[k] / v for k, v in nominal.items() if v >= 0.01}
            rows.append(
                {
                    "plan": plan,
                    "controller": controller,
                    "state_filter": not overrides,
                    "rate_ratio": ratios,
                    "rate_ratio_max": max(ratios.values()),
                    "grasp_max_mm": noisy.scenario.grasp_error_max_mm,
                    "goal_reached": noisy.goal.reached,
                    "v_dot_jumps_pct": _jumps(noisy_job),
                }
            )
            r = rows[-1]
            print(
                f"{plan:<16}{controller:<17}{'on' if r['state_filter'] else 'off':<8}"
                f"{r['rate_ratio_max']:8.2f}{r['v_dot_jumps_pct']:8.2f}{r['grasp_max_mm']:9.3f}"
                f"  {r['goal_reached']}",
                flush=True,
            )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--converged", action="store_true", help="add nmpc_gn (slow)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    print(
        f"{'plan':<16}{'controller':<17}{'feedforward':<12}{'EE RMS':>10}{'grasp':>10}{'step ms':>9}"
    )
    nominal = nominal_rows(args.converged)
    print(
        f"\n{'plan':<16}{'controller':<17}{'filter':<8}{'rate max':>8}{'jumps %':>8}"
        f"{'grasp':>9}  goal"
    )
    noise = noise_rows()
    if args.json:
        machine = f"{platform.machine()}, {platform.python_version()}"
        print(json.dumps({"machine": machine, "nominal": nominal, "noise_delay": noise}))


if __name__ == "__main__":
    main()

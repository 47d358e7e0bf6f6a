"""The batched arm chain against one pinocchio call per sample, side by side in one process.

Usage: python benchmarks/bench_arm_chain.py [--repeat N] [--json]
Prints, for batches of K configurations of the shipped robot, the median time of the
vectorized chain (mmtrack.model.arm_chain.ArmChain) and of the per-sample path
(PerSampleArm) for the tool speeds, the arm torques (RNEA) and the collision spheres'
centres, and their ratio.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from functools import partial

import numpy as np

from mmtrack.model.arm_chain import ArmChain, PerSampleArm
from mmtrack.model.collision import robot_spheres, sphere_mounts
from mmtrack.model.robot import load_robot


def _median_ms(call: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        tic = time.perf_counter()
        call()
        times.append(time.perf_counter() - tic)
    return 1e3 * float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    robot = load_robot()
    chain = ArmChain.of(robot.model, robot.ee_frame_id)
    assert chain is not None
    per_sample = PerSampleArm(robot.model, robot.ee_frame_id)
    joints, local = sphere_mounts(robot, robot_spheres(robot))
    rng = np.random.default_rng(0)
    rows = []
    for K in (40, 1000, 3000):
        q = rng.uniform(robot.q_lower, robot.q_upper, (K, robot.n_arm))
        velocity = rng.normal(0.0, 1.0, (K, 3 + robot.n_arm))
        acceleration = rng.normal(0.0, 3.0, (K, 3 + robot.n_arm))
        qd = velocity[:, 3:]
        calls = {
            "tool_speeds": ("tool_speeds", (q, qd)),
            "torques": ("torques", (q, velocity, acceleration)),
            "sphere_points": ("points", (q, joints, local)),
        }
        for name, (method, call_args) in calls.items():
            batched = partial(getattr(chain, method), *call_args)
            one_by_one = partial(getattr(per_sample, method), *call_args)
            a, b = _median_ms(batched, args.repeat), _median_ms(one_by_one, args.repeat)
            rows.append({"K": K, "what": name, "chain_ms": a, "per_sample_ms": b, "ratio": b / a})
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    print(f"{'K':>5} {'what':14} {'chain ms':>9} {'per-sample ms':>14} {'ratio':>6}")
    for r in rows:
        print(
            f"{r['K']:5d} {r['what']:14} {r['chain_ms']:9.3f} {r['per_sample_ms']:14.3f}"
            f" {r['ratio']:6.1f}"
        )


if __name__ == "__main__":
    main()

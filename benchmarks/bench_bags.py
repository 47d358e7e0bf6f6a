"""Import and export times of the robotics formats (issue 16's target: ≤ 2 s each for a
~22 s run), measured as a user runs them: each command in its own process (interpreter
start and imports included), median of a few repetitions.

    python benchmarks/bench_bags.py [--repeat 3] [--json]

Makes the plan bags with examples/make_example_bags.py's writer and a pick_and_place run
under ``everything`` (obstacles, so /obstacles markers and obstacle entities are written),
all in a temporary folder.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _rows import print_rows

ROOT = Path(__file__).resolve().parent.parent


def _timed(args: list[str], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "mmtrack", *args], check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        tmp = Path(scratch)
        subprocess.run([sys.executable, str(ROOT / "examples" / "make_example_bags.py"), "-o", str(tmp)], check=True, capture_output=True)  # fmt: skip
        plan = ROOT / "trajectories" / "pick_and_place.yaml"
        from mmtrack.model.robot import load_robot
        from mmtrack.plan.bag import write_plan_bag
        from mmtrack.plan.files import read_plan_file
        from mmtrack.plan.validate import build_plan

        robot = load_robot("smb_ur5")
        write_plan_bag(build_plan(read_plan_file(plan), robot), tmp / "pp_display", "display", robot.name)  # fmt: skip
        run = tmp / "run.h5"
        subprocess.run([sys.executable, "-m", "mmtrack", "simulate", str(plan), "--scenario", "everything", "-o", str(run), "-q"], check=True)  # fmt: skip
        from mmtrack.jobs.export import load_run

        duration = float(load_run(str(run)).data["t"][-1])
        cases = [
            ("plan YAML → reference (same plan, for comparison)", ["plan", str(plan), "-o", str(tmp / "a.h5"), "--force", "-q"]),
            ("plan DisplayTrajectory bag → reference", ["plan", str(tmp / "pp_display"), "-o", str(tmp / "b.h5"), "--force", "-q"]),
            ("run → rosbag2 (MCAP)", ["export", str(run), "--format", "rosbag2", "-o", str(tmp / "bag"), "--force"]),
            ("run → Rerun .rrd", ["export", str(run), "-o", str(tmp / "run.rrd"), "--force"]),
            ("run → summary JSON (interpreter + imports floor)", ["export", str(run), "-o", str(tmp / "s.json"), "--force"]),
        ]  # fmt: skip
        rows = [{"case": name, "seconds": _timed(argv, args.repeat)} for name, argv in cases]
        from mmtrack.plan.bag import BagImportConfig, GripperSpec, gripper_times, read_bag_plan

        pick = build_plan(read_plan_file(plan), robot)
        assert pick.t is not None
        recorded = GripperSpec(**gripper_times(pick, pick.t - pick.t[0]))

        for folder, name in (
            (tmp / "pp_display", "DisplayTrajectory"),
            (tmp / "pick_and_place_path", "JointTrajectory + Path"),
        ):
            options = (
                BagImportConfig(gripper=recorded) if "path" in folder.name else BagImportConfig()
            )
            start = time.perf_counter()
            for _ in range(args.repeat):
                build_plan(read_bag_plan(folder, options), robot)
            rows.insert(
                2,
                {
                    "case": f"{name} bag → validated plan (in process, no retiming)",
                    "seconds": (time.perf_counter() - start) / args.repeat,
                },
            )
    print(f"pick_and_place run under everything: {duration:.1f} s simulated")
    print_rows(
        rows, args.json, ["case", "wall [s], median"], lambda r: [r["case"], f"{r['seconds']:.2f}"]
    )


if __name__ == "__main__":
    main()

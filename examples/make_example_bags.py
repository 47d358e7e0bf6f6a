"""Write the two example plan bags (rosbag2, MCAP) from the shipped plans.

    python examples/make_example_bags.py [-o examples/bags] [--force]

* ``straight_pass_display``: ``straight_pass`` as a ``moveit_msgs/DisplayTrajectory`` on
  ``/display_planned_path`` (what MoveIt publishes), the gripper as the joint
  ``mmtrack_gripper``, the plan's metadata (part, stations, phases) on
  ``/mmtrack/plan_options``: ``mmtrack plan`` needs nothing else.
* ``pick_and_place_path``: ``pick_and_place`` as a ``trajectory_msgs/JointTrajectory`` on
  ``/arm_trajectory`` plus a timed ``nav_msgs/Path`` on ``/base_path`` and nothing else, as
  a planner records them: the import says when the gripper closes (printed below).

The bags are generated data (git-ignored): run this script to make them.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mmtrack.model.robot import load_robot
from mmtrack.plan.bag import gripper_times, write_plan_bag
from mmtrack.plan.files import read_plan_file
from mmtrack.plan.validate import build_plan

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=ROOT / "examples" / "bags")
    parser.add_argument("--force", action="store_true", help="replace existing bags")
    args = parser.parse_args()
    args.output.mkdir(parents=True, exist_ok=True)
    robot = load_robot("smb_ur5")
    for name, layout, options in (
        ("straight_pass", "display", True),
        ("pick_and_place", "path", False),
    ):
        plan = build_plan(read_plan_file(ROOT / "trajectories" / f"{name}.yaml"), robot)
        folder = args.output / f"{name}_{layout}"
        count = write_plan_bag(plan, folder, layout, robot.name, args.force, options)
        command = f"mmtrack plan {folder}"
        if not options:
            assert plan.t is not None
            times = gripper_times(plan, plan.t - plan.t[0])
            command += "".join(f" --set bag.gripper.{k}={v}" for k, v in times.items())
        print(f"wrote {folder} ({count} messages); import: {command} -o {name}.planned.h5")


if __name__ == "__main__":
    main()

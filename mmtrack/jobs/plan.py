"""The ``mmtrack plan`` job as a library call: read, validate, retime, summarize."""

from __future__ import annotations

import hashlib
import logging
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import Field

from mmtrack.config import ConfigModel, load_layers, to_dict
from mmtrack.io.rosbag import bag_sha256, is_bag
from mmtrack.io.text import read_bytes
from mmtrack.model.robot import RobotModel, load_robot
from mmtrack.model.robot_file import robot_record
from mmtrack.model.trajectory import Plan
from mmtrack.plan.bag import BagImportConfig, file_options, read_bag_plan
from mmtrack.plan.files import plan_metadata, read_plan_file
from mmtrack.plan.retime import RetimeConfig, RetimeResult, retime
from mmtrack.plan.validate import ImportConfig, build_plan

log = logging.getLogger(__name__)  # stages (info) and their details (debug)


class PlanJobConfig(ConfigModel):
    """Options of ``mmtrack plan`` (see ``configs/plan.yaml``)."""

    robot: str = "smb_ur5"
    validation: ImportConfig = Field(default_factory=ImportConfig)
    retime: RetimeConfig = Field(default_factory=RetimeConfig)
    bag: BagImportConfig = Field(default_factory=BagImportConfig)


def default_config_path() -> Path:
    return Path(str(resources.files("mmtrack.configs") / "plan.yaml"))


def load_plan_config(
    path: Path | None, overrides: list[str], robot: str | None = None
) -> PlanJobConfig:
    """Shipped defaults, then the user's file, then ``--set`` overrides, then ``--robot``."""
    return load_layers(PlanJobConfig, [default_config_path(), path], overrides, robot)


@dataclass(frozen=True)
class PlanJob:
    """Everything ``mmtrack plan`` produced."""

    robot: RobotModel
    plan: Plan
    result: RetimeResult
    input_sha256: str
    config: PlanJobConfig

    def file_metadata(self, command_line: str, summary: dict[str, Any]) -> dict[str, Any]:
        """Root attributes of the reference file (provenance, resolved config, limits used)."""
        return {
            "command_line": command_line,
            "input_sha256": self.input_sha256,
            "robot": self.robot.name,
            "source": self.plan.source,
            "config": to_dict(self.config),
            "limits": {
                **to_dict(self.robot.limits),
                "window": to_dict(self.config.retime.window),
            },
            "summary": summary,
            "scene": plan_metadata(self.plan),
            **robot_record(self.robot),
        }

    def summary(self) -> dict[str, Any]:
        """Stable JSON summary: durations [s], peak usage per limit [%], active limits."""
        ref = self.result.reference
        duration = self.result.duration
        return {
            "plan": self.plan.source,
            "robot": self.robot.name,
            "rows": self.plan.n_rows,
            "duration_input_s": None
            if self.plan.t is None
            else float(self.plan.t[-1] - self.plan.t[0]),
            "duration_plain_s": self.result.duration_plain,
            "duration_s": duration,
            "settle_s": self.config.retime.settle_time,
            "margin_overhead_pct": 100.0 * (duration / self.result.duration_plain - 1.0),
            "solves": self.result.iterations,
            "jerk_window_s": self.result.jerk_window,
            "samples": int(ref.t.size),
            "dt_s": ref.dt,
            "grasp_window_s": ref.grasp_window,
            "place_window_s": ref.place_window,
            "peak_usage_pct": {k: 100.0 * v for k, v in ref.usage.items()},
            "peak_usage_check_pct": {k: 100.0 * v for k, v in self.result.check_usage.items()},
            "active_limits": [
                {"from_s": a, "to_s": b, "limit": name} for a, b, name in self.result.active
            ],
        }


def run_plan(plan_path: str, config: PlanJobConfig, data: bytes | None = None) -> PlanJob:
    """Read ``plan_path`` (or its bytes ``data``, from stdin; a rosbag2 folder, see
    :mod:`mmtrack.plan.bag`), validate it and retime it."""
    robot = load_robot(config.robot)
    if data is None and is_bag(Path(plan_path)):
        raw, digest = read_bag_plan(Path(plan_path), config.bag), bag_sha256(Path(plan_path))
    else:
        data = read_bytes(Path(plan_path), "plan") if data is None else data
        raw = read_plan_file(plan_path, data, file_options(config.bag))
        digest = hashlib.sha256(data).hexdigest()  # of the file's bytes, as ``sha256sum`` says
    plan = build_plan(raw, robot, config.validation)
    log.info("retiming")
    start = time.perf_counter()
    result = retime(robot, plan, config.retime)
    log.debug(
        "retimed %d plan rows into %d samples (%.2f s of motion) in %.2f s",
        plan.n_rows,
        len(result.reference.t),
        result.duration,
        time.perf_counter() - start,
    )
    return PlanJob(robot, plan, result, digest, config)

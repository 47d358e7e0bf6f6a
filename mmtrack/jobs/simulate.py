"""The ``mmtrack simulate`` job as a library call: reference in, closed-loop run out."""

from __future__ import annotations

import hashlib
import logging
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Self

import numpy as np
from pydantic import Field, model_validator

from mmtrack.config import ConfigModel, load_layers, to_dict
from mmtrack.configs import shipped
from mmtrack.control.classical import ClassicalConfig
from mmtrack.control.config import MPCConfig, NMPCConfig
from mmtrack.control.factory import CONTROLLERS
from mmtrack.control.factory import make_controller as build_controller
from mmtrack.control.layers.localization import LocalizationConfig, PoseFilter
from mmtrack.control.layers.state_filter import StateFilterConfig
from mmtrack.errors import ConfigError, InputError, UsageError
from mmtrack.io.hdf5 import HDF5_SIGNATURE, read_reference
from mmtrack.io.rosbag import is_bag
from mmtrack.io.text import read_bytes
from mmtrack.jobs.plan import PlanJobConfig, default_config_path, run_plan
from mmtrack.model.collision import footprint_reach
from mmtrack.model.robot import RobotModel, load_robot
from mmtrack.model.robot_file import robot_fingerprint, robot_from_record, robot_record
from mmtrack.model.trajectory import Plan, Reference
from mmtrack.plan.bag import BagImportConfig
from mmtrack.plan.files import plan_metadata
from mmtrack.plan.retime import RetimeConfig
from mmtrack.plan.validate import ImportConfig
from mmtrack.replan import ReplanConfig, Replanner
from mmtrack.report.run import Datasets, RunData, run_data, run_datasets, run_metadata
from mmtrack.report.statistics import RunStatistics, run_statistics
from mmtrack.sim.controller import Controller
from mmtrack.sim.goal import GoalConfig
from mmtrack.sim.loop import InitialOffset, Run, simulate
from mmtrack.sim.plant import PlantConfig
from mmtrack.sim.runtime import scenario_plant
from mmtrack.sim.scenario import Scenario, load_scenarios

log = logging.getLogger(__name__)  # stages (info) and their details (debug)


class SimulateConfig(ConfigModel):
    """Options of ``mmtrack simulate``: the plan job's, plus controller and plant."""

    robot: str = "smb_ur5"
    validation: ImportConfig = Field(default_factory=ImportConfig)
    retime: RetimeConfig = Field(default_factory=RetimeConfig)
    bag: BagImportConfig = Field(default_factory=BagImportConfig)
    controller: str = "ltv_mpc"
    mpc: MPCConfig = Field(default_factory=MPCConfig)
    nmpc: NMPCConfig = Field(default_factory=NMPCConfig)
    classical: ClassicalConfig = Field(default_factory=ClassicalConfig)
    plant: PlantConfig = Field(default_factory=PlantConfig)
    localization: LocalizationConfig = Field(default_factory=LocalizationConfig)
    state_filter: StateFilterConfig = Field(default_factory=StateFilterConfig)
    goal: GoalConfig = Field(default_factory=GoalConfig)
    replan: ReplanConfig = Field(default_factory=ReplanConfig)

    @model_validator(mode="after")
    def _check(self) -> Self:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}")
        return self

    @property
    def plan_job(self) -> PlanJobConfig:
        return PlanJobConfig(
            robot=self.robot, validation=self.validation, retime=self.retime, bag=self.bag
        )


def _shipped_or_file(kind: str, name: str | Path) -> Path:
    """A shipped config of ``kind`` (``controllers``, ``scenarios``) by name, or a YAML path."""
    candidate = Path(str(resources.files("mmtrack.configs") / kind / f"{name}.yaml"))
    if candidate.is_file():
        return candidate
    path = Path(name)
    if not path.is_file():
        raise ConfigError(
            f"{kind[:-1]} '{name}': no such file and not shipped ({', '.join(shipped(kind))})"
        )
    return path


def controller_path(name: str | Path | None) -> Path:
    """A shipped controller config name (``ltv_mpc``, ``ltv_mpc_full``, ``nmpc``, …) or a YAML path."""
    return _shipped_or_file("controllers", name or "ltv_mpc")


def scenario_path(name: str | Path) -> Path:
    """A shipped scenario name (``part_offset``, ``obstacle_path``, …) or a YAML path."""
    return _shipped_or_file("scenarios", name)


def load_simulate_config(
    config: Path | None, controller: str | None, overrides: list[str], robot: str | None = None
) -> SimulateConfig:
    """Defaults (plan.yaml, ltv_mpc.yaml), the user's files, then ``--set``, then ``--robot``."""
    files = [default_config_path(), controller_path(None), config]
    if controller is not None:
        files.append(controller_path(controller))
    return load_layers(SimulateConfig, files, overrides, robot)


def make_controller(
    robot: RobotModel, cfg: SimulateConfig, scenario: Scenario | None = None
) -> Controller:
    """The controller ``cfg.controller`` names, with its options; wrapped in a delay
    compensation when the ``scenario``'s actuator delay is known to the controller, and fed
    the filtered base pose when its localization is noisy (:mod:`mmtrack.control.layers.localization`)
    and the filtered twist and joints when those are (:mod:`mmtrack.control.layers.state_filter`)."""
    known_delay = scenario.delay_periods if scenario and scenario.delay_known_to_controller else 0
    noise = scenario.noise if scenario is not None else None
    pose_filter = None
    if cfg.localization.enabled and noise is not None and (noise.position or noise.heading):
        pose_filter = PoseFilter(noise.position, noise.heading, noise.twist, cfg.localization)
    sensor_noise = None
    if (
        cfg.state_filter.enabled
        and noise is not None
        and (noise.twist or noise.joint or noise.joint_velocity)
    ):
        sensor_noise = (noise.std(robot.n_arm), cfg.state_filter)
    return build_controller(
        robot,
        cfg.controller,
        cfg.mpc,
        cfg.nmpc,
        cfg.classical,
        known_delay,
        pose_filter,
        sensor_noise,
    )


@dataclass(frozen=True)
class SimulateJob:
    robot: RobotModel
    reference: Reference
    plan: Plan | None
    run: Run
    input_sha256: str
    config: SimulateConfig
    scenario: Scenario = field(default_factory=Scenario)
    source: str = ""  # the plan behind the reference
    scene: dict[str, Any] = field(default_factory=dict)  # the plan's part and stations
    controller_config: str = ""  # the --controller given (a YAML path or a shipped name;
    # none: the default config, named as its controller)

    def file_metadata(self, command_line: str) -> dict[str, Any]:
        """Root metadata of the run file (the statistics go to ``summary/``)."""
        job = {
            "command_line": command_line,
            "input_sha256": self.input_sha256,
            "config": to_dict(self.config),
        }
        return {
            **self._meta(),
            **job,
            **run_metadata(self.robot, self.run),
            **robot_record(self.robot),
        }

    def _meta(self) -> dict[str, Any]:
        return {
            "scenario": to_dict(self.scenario),
            "source": self.source,
            "scene": self.scene,
            "controller_config": self.controller_config or self.config.controller,
        }

    def data(self) -> RunData:
        """The run as its file holds it."""
        return run_data(self.robot, self.run, self._meta())

    @property
    def statistics(self) -> RunStatistics:
        return run_statistics(self.data())

    def datasets(self) -> Datasets:
        """The ``run/`` group: name → (array, units, column names)."""
        return run_datasets(self.robot, self.run)


def run_simulate(
    source: str,
    cfg: SimulateConfig,
    data: bytes | None = None,
    offset: InitialOffset | None = None,
    progress: Any = None,
    scenarios: list[str] | None = None,
    seed: int = 0,
    robot_given: bool = False,
    controller: str | None = None,
) -> SimulateJob:
    """Simulate a plan file (retimed on the way) or a reference HDF5 file from ``mmtrack plan``.

    ``data`` holds the input's bytes when it came from stdin. A reference file is tracked
    with the robot it records; ``robot_given`` (the user named ``cfg.robot``) must then
    be that same robot. ``controller`` is the ``--controller`` given (recorded as the run's
    controller config).
    """
    if not 0 <= seed < 2**63:
        raise UsageError(f"--seed must be an integer in [0, 2^63), got {seed}")
    raw = data
    if raw is None and not is_bag(Path(source)):
        raw = read_bytes(Path(source), "input")
    plan: Plan | None = None
    if raw is not None and raw[:8] == HDF5_SIGNATURE:
        digest = hashlib.sha256(raw).hexdigest()
        reference, ref_meta = read_reference(raw, source)
        plan_source, scene = str(ref_meta.get("source", "")), dict(ref_meta.get("scene", {}))
        robot = _reference_robot(source, reference, ref_meta, cfg.robot, robot_given)
        _within_joint_limits(source, reference, robot)
    else:
        job = run_plan(source, cfg.plan_job, raw)
        robot, reference, plan = job.robot, job.result.reference, job.plan
        plan_source, digest, scene = plan.source, job.input_sha256, plan_metadata(plan)
    scenario = load_scenarios([scenario_path(n) for n in scenarios]) if scenarios else Scenario()
    scenario = scenario.drawn(seed, reference, footprint_reach(robot))  # the run file's too
    run = track(robot, reference, cfg, scenario, seed, offset, progress)
    return SimulateJob(
        robot, reference, plan, run, digest, cfg, scenario, plan_source, scene, controller or ""
    )


def track(
    robot: RobotModel,
    reference: Reference,
    cfg: SimulateConfig,
    scenario: Scenario,
    seed: int = 0,
    offset: InitialOffset | None = None,
    progress: Any = None,
) -> Run:
    """Track ``reference`` in closed loop under ``scenario`` with the controller of ``cfg``:
    the scenario drawn for ``seed`` and placed on the reference first unless it is already
    (:attr:`Scenario.is_drawn`), so the plant (slip, payload, model mismatch) and the
    controller (known delay, sensor noise) are those of the draw, as the loop's events are."""
    if not scenario.is_drawn:
        scenario = scenario.drawn(seed, reference, footprint_reach(robot))
    if cfg.plant.dt > reference.dt + 1e-12:
        raise ConfigError(
            f"plant.dt {cfg.plant.dt} s is longer than the control period {reference.dt} s"
        )
    log.info("building the controller")
    start = time.perf_counter()
    plant = scenario_plant(robot, scenario, cfg.plant)
    controller = make_controller(robot, cfg, scenario)
    log.debug(
        "plant and controller %s built in %.2f s", cfg.controller, time.perf_counter() - start
    )
    replanner = None
    if cfg.replan.enabled and scenario.obstacles:
        replanner = Replanner(robot, cfg.replan, cfg.retime)
    log.info("simulating")
    return simulate(
        robot, plant, reference, controller, offset, progress, scenario, seed, cfg.goal, replanner
    )


LIMIT_TOLERANCE = 1e-6  # rad beyond a joint position limit still accepted in a reference


def _reference_robot(
    source: str, reference: Reference, meta: dict[str, Any], robot: str, given: bool
) -> RobotModel:
    """The robot to track a reference file with: the one it records (a different
    ``robot`` the user gave is refused), else (older files) ``robot``."""
    recorded = robot_from_record(meta, source)
    if recorded is not None and not given:
        return recorded
    chosen = load_robot(robot)
    if recorded is not None and robot_fingerprint(chosen) != robot_fingerprint(recorded):
        raise UsageError(
            f"{source} was retimed for robot '{recorded.name}' (recorded in the file); "
            f"--robot {robot} is a different robot: retime the plan for it "
            f"(mmtrack plan PLAN --robot {robot}) or drop --robot"
        )
    if reference.joint_names != chosen.joint_names:
        raise InputError(
            f"{source}: reference joints {', '.join(reference.joint_names)} do not match "
            f"robot '{chosen.name}' ({', '.join(chosen.joint_names)}): pass --robot"
        )
    return chosen


def _within_joint_limits(source: str, reference: Reference, robot: RobotModel) -> None:
    """A reference whose joints leave the robot's position limits is refused (it came from
    another robot or was edited; a retimed plan keeps them)."""
    lower, upper = robot.q_lower - LIMIT_TOLERANCE, robot.q_upper + LIMIT_TOLERANCE
    outside = (reference.q < lower) | (reference.q > upper)
    if outside.any():
        k, j = (int(i[0]) for i in np.nonzero(outside))
        raise InputError(
            f"{source}: joint {reference.joint_names[j]} at {reference.q[k, j]:.4g} rad "
            f"(t = {reference.t[k]:.2f} s) is outside robot '{robot.name}''s limits "
            f"[{robot.q_lower[j]:.4g}, {robot.q_upper[j]:.4g}] rad"
        )

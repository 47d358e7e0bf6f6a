"""The statistics of a run, computed once from what a run file holds; everything renders them.

The stderr table of ``mmtrack simulate``, its ``--json``, the HDF5 ``summary/`` group,
``mmtrack export --what summary``, ``mmtrack compare`` and the plots all show this one
object (schema :data:`STATISTICS_SCHEMA`). Units are in the key names: lengths in mm,
angles in degrees, times in s (controller time per step in ms), limit usage in % of the
limit.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mmtrack.model.limits import (
    MotionSamples,
    WindowLimits,
    is_planning_limit,
    jerk_usage,
    usage_series,
)
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout
from mmtrack.model.trajectory import PHASES, Reference
from mmtrack.report.run import RunData, run_data
from mmtrack.sim.loop import Run
from mmtrack.sim.goal import REACHED

STATISTICS_SCHEMA = "mmtrack-run-statistics/1"
GRASP_TOLERANCE_MM = 5.0  # grasp success: the EE within this of the true part all through
BUSY_FRACTION = 0.9  # a limit counts as busy above this usage
VIOLATION = 1.0 + 1e-9  # usage above this is a violation (not a rounding of "at the limit")
MM, DEG = 1e3, float(np.degrees(1.0))
EVENTS_KEPT = 50  # collisions listed in full (the count is always complete)


@dataclass(frozen=True)
class ErrorStats:
    """RMS and max of the tracking errors over a set of samples."""

    ee_pos_rms_mm: float
    ee_pos_max_mm: float
    ee_rot_rms_deg: float
    ee_rot_max_deg: float
    base_pos_rms_mm: float
    base_pos_max_mm: float
    base_heading_max_deg: float
    joint_err_max_deg: float

    @classmethod
    def of(cls, errors: np.ndarray) -> ErrorStats | None:
        """From error rows ``(ee_position [m], ee_orientation [rad], base_position [m],
        base_heading [rad], joint_max [rad])``; None for no rows."""
        if errors.size == 0:
            return None

        def rms(x: np.ndarray) -> float:
            return float(np.sqrt(np.mean(x**2)))

        e = errors
        return cls(
            MM * rms(e[:, 0]),
            MM * float(e[:, 0].max()),
            DEG * rms(e[:, 1]),
            DEG * float(e[:, 1].max()),
            MM * rms(e[:, 2]),
            MM * float(e[:, 2].max()),
            DEG * float(e[:, 3].max()),
            DEG * float(e[:, 4].max()),
        )


@dataclass(frozen=True)
class LimitUsage:
    peak_pct: float
    busy_s: float  # time above BUSY_FRACTION of the limit


@dataclass(frozen=True)
class ScenarioOutcome:
    """What the scenario did and how the run came out of it."""

    name: str
    seed: int
    grasp_success: bool | None  # None: the plan has no grasp window
    grasp_error_max_mm: float | None  # to the true part, over the grasp window
    min_clearance_mm: float | None  # None: no obstacle was present
    collision_count: int
    collisions: list[dict[str, Any]]
    controlled_stop_s: float | None
    controlled_stop_reason: str | None
    events: list[dict[str, Any]]
    replans: int = 0  # detours the replanner handed the controller (mmtrack.replan)
    time_lost_s: float = 0.0  # their time lost against the plan, added up [s]
    replan_compute_max_ms: float | None = None  # the longest replan's compute (None: none)


@dataclass(frozen=True)
class GoalOutcome:
    """Whether the robot settled on the reference's final pose (:mod:`mmtrack.sim.goal`),
    how long it was tracked past the reference's end, and the errors at the last sample."""

    reached: bool | None  # None: a file written before runs recorded it
    reason: str  # why not ("" when reached)
    tail_s: float
    final_ee_pos_mm: float
    final_base_pos_mm: float
    final_heading_deg: float


@dataclass(frozen=True)
class SolverStats:
    median_ms: float
    p95_ms: float
    max_ms: float
    failures: int
    iterations_median: float


@dataclass(frozen=True)
class RunStatistics:
    """Everything mmtrack reports about one run."""

    controller: str  # the controller's family (ltv_mpc, nmpc, classical)
    controller_config: str  # the config it ran with (a shipped name or the YAML given)
    robot: str
    source: str
    duration_s: float
    steps: int
    dt_s: float
    grasp_window_s: tuple[float, float] | None
    errors: ErrorStats
    grasp: ErrorStats | None
    phases: dict[str, ErrorStats]
    limits: dict[str, LimitUsage]
    violations: list[str]  # hardware limits exceeded
    planning_exceeded: list[str]  # planning limits exceeded (model.limits.PLANNING_LIMITS)
    scenario: ScenarioOutcome
    goal: GoalOutcome
    solver: SolverStats
    command_rate_rms: dict[str, float]  # per input channel: m/s³, rad/s³, N m/s
    wall_s: float
    real_time_factor: float
    schema: str = field(default=STATISTICS_SCHEMA)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (stable keys, documented in docs/file-formats.md)."""
        out = dataclasses.asdict(self)
        out["violation_count"] = len(self.violations)
        return out


def grasp_mask(reference: Reference, t: np.ndarray) -> np.ndarray:
    """Samples at times ``t`` [s] inside the reference's grasp window."""
    if reference.grasp_window is None:
        return np.zeros(len(t), dtype=bool)
    return (t >= reference.grasp_window[0]) & (t <= reference.grasp_window[1])


def limit_usage(run: RunData) -> dict[str, np.ndarray]:
    """Usage (fraction of the limit) of every limit, one value per control period.

    From the plant's substeps (the period's peak, :mod:`mmtrack.sim.usage`) when the file
    has them; else (files written before 0.3) from the control samples: measured twist and
    joint speeds, applied base accelerations and torques, commanded wheel speeds."""
    names, d = run.meta.get("limit_usage_columns"), run.data
    if "limit_usage" in d and names:
        usage = {name: d["limit_usage"][:, j] for j, name in enumerate(names)}
    else:
        usage = _sampled_usage(run)
    return {**usage, **_jerk_usage(run)}


def _sampled_usage(run: RunData) -> dict[str, np.ndarray]:
    """Usage at the control samples (files without ``run/limit_usage``)."""
    d, L = run.data, StateLayout(len(run.joints))
    twist, base_input = d["state"][:, L.twist], d["command"][:, L.base_input]
    samples = MotionSamples(
        v=twist[:, 0],
        omega=twist[:, 1],
        v_dot=base_input[:, 0],
        omega_dot=base_input[:, 1],
        qd=d["state"][:, L.qd],
        tau=d["command"][:, L.tau],
        wheel_speed=d["wheel_speed_cmd"],
        q=d["state"][:, L.q],
    )
    return usage_series(run.limits, run.joints, samples, WindowLimits())


def _jerk_usage(run: RunData) -> dict[str, np.ndarray]:
    """Jerk over each control period: the change of the applied base accelerations, and of
    the joints' mean acceleration over consecutive periods (from the measured speeds)."""
    d, L, dt = run.data, StateLayout(len(run.joints)), float(run.reference.dt)
    qd = d["state"][:, L.qd]
    qdd = np.diff(qd, axis=0, append=qd[-1:]) / dt  # mean over period k (0 after the last)
    qdd[-1] = qdd[-2] if len(qdd) > 1 else 0.0
    base = d["command"][:, L.base_input]
    return jerk_usage(run.limits, run.joints, dt, base, qdd)


def _scenario(run: RunData, grasp: np.ndarray) -> ScenarioOutcome:
    d = run.data
    part = d["true_part_error"][grasp] if "true_part_error" in d else np.zeros(0)
    clearance = d["min_clearance"][np.isfinite(d["min_clearance"])]
    events = run.events
    stop_event = next((e for e in events if e["event"] == "controlled_stop"), None)
    stop = None if stop_event is None else float(stop_event["t"])
    why = None if stop_event is None else str(stop_event.get("reason", "collision unavoidable"))
    replans = [e for e in events if e["event"] == "replan"]
    tried = [e for e in events if e["event"] in ("replan", "replan_failed")]
    return ScenarioOutcome(
        name=str(run.meta.get("scenario", {}).get("name", "nominal")),
        seed=int(run.meta.get("seed", 0)),
        grasp_success=bool(MM * part.max() <= GRASP_TOLERANCE_MM) if part.size else None,
        grasp_error_max_mm=MM * float(part.max()) if part.size else None,
        min_clearance_mm=MM * float(clearance.min()) if clearance.size else None,
        collision_count=len(run.collisions),
        collisions=run.collisions[:EVENTS_KEPT],
        controlled_stop_s=stop,
        controlled_stop_reason=why,
        events=events,
        replans=len(replans),
        time_lost_s=float(sum(e["time_lost_s"] for e in replans)),
        replan_compute_max_ms=max((float(e["compute_ms"]) for e in tried), default=None),
    )


def _goal(run: RunData) -> GoalOutcome:
    event = run.goal_event
    last, tail = run.data["errors"][-1], run.reference.phase == PHASES.index("tail")
    return GoalOutcome(
        reached=None if event is None else event["event"] == REACHED,
        reason="" if event is None else str(event.get("reason", "")),
        tail_s=float(run.reference.dt) * int(tail.sum()),
        final_ee_pos_mm=MM * float(last[0]),
        final_base_pos_mm=MM * float(last[2]),
        final_heading_deg=DEG * float(last[3]),
    )


def run_statistics(run: RunData) -> RunStatistics:
    """The statistics of ``run`` (a run file's content, read or about to be written)."""
    ref, d = run.reference, run.data
    errors, t = d["errors"], d["t"]
    grasp = grasp_mask(ref, t)
    usage = limit_usage(run)
    exceeded = [name for name, u in usage.items() if u.max() > VIOLATION]
    ms = 1e3 * d["controller_time"]
    duration = float(t[-1] - t[0])
    wall = float(run.meta.get("wall_s", 0.0))
    overall = ErrorStats.of(errors)
    assert overall is not None  # a run has at least one sample
    phases = {}
    for index, phase in enumerate(PHASES):
        rows = grasp if phase == "grasp" else ref.phase == index  # one grasp definition
        stats = ErrorStats.of(errors[rows])
        if stats is not None:
            phases[phase] = stats
    return RunStatistics(
        controller=str(run.meta.get("controller", "")),
        controller_config=str(run.meta.get("controller_config", run.meta.get("controller", ""))),
        robot=str(run.meta.get("robot", "")),
        source=str(run.meta.get("source", "")),
        duration_s=duration,
        steps=int(t.size),
        dt_s=float(ref.dt),
        grasp_window_s=ref.grasp_window,
        errors=overall,
        grasp=ErrorStats.of(errors[grasp]),
        phases=phases,
        limits={
            name: LimitUsage(100.0 * float(u.max()), ref.dt * int((u > BUSY_FRACTION).sum()))
            for name, u in usage.items()
        },
        violations=sorted(n for n in exceeded if not is_planning_limit(n)),
        planning_exceeded=sorted(n for n in exceeded if is_planning_limit(n)),
        scenario=_scenario(run, grasp),
        goal=_goal(run),
        solver=SolverStats(
            float(np.median(ms)),
            float(np.percentile(ms, 95)),
            float(ms.max()),
            int((~d["solver_ok"].astype(bool)).sum()),
            float(np.median(d["iterations"])),
        ),
        command_rate_rms=command_rate_rms(run),
        wall_s=wall,
        real_time_factor=duration / wall if wall > 0 else 0.0,
    )


def command_rate_rms(run: RunData) -> dict[str, float]:
    """Smoothness of the applied commands: the RMS over the run of each input's change from
    one control period to the next, per second (``base_v_dot`` [m/s³], ``base_omega_dot``
    [rad/s³], ``torque:<joint>`` [N m/s]). Chatter a drive would not follow shows here."""
    u, dt = run.data["command"], float(run.reference.dt)
    rate = np.diff(u, axis=0) / dt if len(u) > 1 else np.zeros((1, u.shape[1]))
    rms = np.sqrt(np.mean(rate**2, axis=0))
    names = ["base_v_dot", "base_omega_dot", *(f"torque:{j}" for j in run.joints)]
    return {name: float(v) for name, v in zip(names, rms, strict=True)}


def summarize(robot: RobotModel, run: Run) -> RunStatistics:
    """The statistics of a run simulated in this process (as its file would report them)."""
    return run_statistics(run_data(robot, run, {"scenario": {"name": run.scenario}}))

"""mmtrack as a Python library: the CLI's jobs as functions (see docs/api.md).

    import mmtrack

    planned = mmtrack.retime_plan("trajectories/straight_pass.yaml")
    job = mmtrack.simulate("trajectories/straight_pass.yaml", scenarios=["payload"], seed=1)
    print(job.statistics.errors.ee_pos_rms_mm, planned.result.duration)
    run = mmtrack.load_run("straight_pass.run.h5")
    print(mmtrack.run_statistics(run).scenario.grasp_success)

Every failure a user can cause is raised as a :class:`mmtrack.errors.MmtrackError`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from mmtrack.jobs.export import load_run as _load_run
from mmtrack.jobs.plan import PlanJob, load_plan_config, run_plan
from mmtrack.jobs.simulate import SimulateJob, load_simulate_config, run_simulate
from mmtrack.report.run import RunData
from mmtrack.report.statistics import RunStatistics
from mmtrack.report.statistics import run_statistics as _run_statistics
from mmtrack.sim.loop import InitialOffset


def retime_plan(
    plan_file: str | Path,
    *,
    robot: str | None = None,
    config: Path | None = None,
    overrides: Sequence[str] = (),
) -> PlanJob:
    """Validate a plan file (CSV/YAML/JSON) and retime it under every limit of ``robot``
    (a shipped name or a robot YAML); ``config`` and ``overrides`` (``"key.path=value"``)
    as ``mmtrack plan --config/--set``."""
    return run_plan(str(plan_file), load_plan_config(config, list(overrides), robot))


def simulate(
    source: str | Path,
    *,
    controller: str | None = None,
    scenarios: Sequence[str] = (),
    seed: int = 0,
    robot: str | None = None,
    config: Path | None = None,
    overrides: Sequence[str] = (),
    initial_offset: InitialOffset | None = None,
) -> SimulateJob:
    """Track a reference file (from :func:`retime_plan` written out, or ``mmtrack plan``) or a
    plan file (retimed on the way) in closed loop, as ``mmtrack simulate``: ``controller`` a
    shipped name or YAML, ``scenarios`` shipped names or YAMLs merged in order. A reference
    file is tracked with the robot it records; a different ``robot`` is refused."""
    cfg = load_simulate_config(config, controller, list(overrides), robot)
    return run_simulate(
        str(source),
        cfg,
        offset=initial_offset,
        scenarios=list(scenarios) or None,
        seed=seed,
        robot_given=robot is not None,
        controller=controller,
    )


def load_run(path: str | Path) -> RunData:
    """A run file written by ``mmtrack simulate`` (schemas ``mmtrack/1`` and ``mmtrack/2``)."""
    return _load_run(str(path))


def run_statistics(run: RunData) -> RunStatistics:
    """The statistics of a run (what ``mmtrack export --what summary`` prints)."""
    return _run_statistics(run)

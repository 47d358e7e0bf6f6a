"""``mmtrack plan`` and ``mmtrack generate``: plans in, retimed references out."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mmtrack.cli.common import (
    ForceOption,
    JsonOption,
    QuietOption,
    RobotOption,
    SetOption,
    TopicOption,
    VerboseOption,
    check_not_input,
    check_output,
    command_line,
    guarded,
    hdf5_target,
    output_format,
    read_binary_input,
    with_topic,
    write_text,
)
from mmtrack.cli.console import print_plan_summary, stderr
from mmtrack.cli.help import PlanFormat, Shape
from mmtrack.cli.progress import progress
from mmtrack.config import apply_overrides, from_dict
from mmtrack.io.text import to_json


def plan(
    plan_file: Annotated[
        str,
        typer.Argument(
            help="Plan file (CSV/YAML/JSON, MoveIt YAML), a rosbag2 folder, - for stdin"
        ),
    ],
    output: Annotated[
        str | None, typer.Option("-o", "--output", help="Reference HDF5 file, - for stdout")
    ] = None,
    robot: RobotOption = None,
    config: Annotated[
        Path | None, typer.Option("--config", help="YAML config (see configs/plan.yaml)")
    ] = None,
    set_: SetOption = None,
    topic: TopicOption = None,
    json_output: JsonOption = False,
    force: ForceOption = False,
    quiet: QuietOption = False,
    verbose: VerboseOption = False,
) -> None:
    """Validate a plan and retime it with TOPP-RA under every limit of the robot."""

    def job() -> None:
        from mmtrack.io.hdf5 import write_reference
        from mmtrack.jobs.plan import load_plan_config, run_plan

        check_not_input(output, plan_file)
        check_output(output, json_output, force)
        cfg = load_plan_config(config, with_topic(set_, topic), robot)
        source, data = read_binary_input(plan_file)
        with progress("off" if quiet else "auto", verbose and not quiet, quiet=quiet):
            result = run_plan(source, cfg, data)
        summary = result.summary()
        if output is not None:
            meta = result.file_metadata(command_line(), summary)
            with hdf5_target(output, force) as tmp:
                write_reference(tmp, result.result.reference, result.plan, meta)
            summary["output"] = output
        if not quiet:
            print_plan_summary(summary)
        if json_output:
            typer.echo(to_json(summary), nl=False)

    guarded(job)


_PLAN_SUFFIXES: dict[str, tuple[str, ...]] = {
    ".yaml": ("yaml",),
    ".yml": ("yaml",),
    ".json": ("json",),
    ".csv": ("csv",),
}


def generate(
    shape: Annotated[Shape, typer.Option("--shape", help="The plan's shape")] = "straight",
    output: Annotated[str, typer.Option("-o", "--output", help="Plan file, - for stdout")] = "-",
    fmt: Annotated[
        PlanFormat | None, typer.Option("--format", help="Plan format (default: from suffix)")
    ] = None,
    robot: RobotOption = None,
    set_: SetOption = None,
    force: ForceOption = False,
    json_output: JsonOption = False,
    quiet: QuietOption = False,
) -> None:
    """Make a USC-style pick-and-transport plan (base never stops during the pick)."""

    def job() -> None:
        from mmtrack.model.robot import load_robot
        from mmtrack.plan.files import format_plan
        from mmtrack.plan.generator import GeneratorConfig, generate_plan

        chosen = output_format(output, fmt, _PLAN_SUFFIXES, "yaml")
        check_output(output, json_output, force, binary=False)
        cfg = from_dict(GeneratorConfig, apply_overrides({"shape": shape}, set_ or []))
        plan = generate_plan(load_robot(robot), cfg)
        write_text(output, format_plan(plan, chosen), force)
        if output != "-" and not quiet:
            stderr.print(f"wrote {output}")
        if json_output:
            summary = {
                "output": output,
                "rows": plan.n_rows,
                "format": chosen,
                "grasp_window_rows": plan.grasp_window,
            }
            typer.echo(to_json(summary), nl=False)

    guarded(job)

"""``mmtrack plan`` and ``mmtrack generate``: plans in, retimed references out."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from mmtrack.cli.common import (
    ForceOption,
    JsonOption,
    RobotOption,
    SetOption,
    TopicOption,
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
from mmtrack.config import apply_overrides, from_dict
from mmtrack.errors import UsageError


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
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No summary on stderr")] = False,
) -> None:
    """Validate a plan and retime it with TOPP-RA under every limit of the robot."""

    def job() -> None:
        from mmtrack.io.hdf5 import write_reference
        from mmtrack.jobs.plan import load_plan_config, run_plan

        check_output(output, json_output, force)
        cfg = load_plan_config(config, with_topic(set_, topic), robot)
        source, data = read_binary_input(plan_file)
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
            typer.echo(json.dumps(summary))

    guarded(job)


_PLAN_SUFFIXES: dict[str, tuple[str, ...]] = {
    ".yaml": ("yaml",),
    ".yml": ("yaml",),
    ".json": ("json",),
    ".csv": ("csv",),
}


def generate(
    shape: Annotated[
        str, typer.Option("--shape", help="straight | curved | pick_place")
    ] = "straight",
    output: Annotated[str, typer.Option("-o", "--output", help="Plan file, - for stdout")] = "-",
    fmt: Annotated[
        str | None, typer.Option("--format", help="yaml | json | csv (default: from suffix)")
    ] = None,
    robot: RobotOption = None,
    set_: SetOption = None,
    force: ForceOption = False,
    json_output: JsonOption = False,
) -> None:
    """Make a USC-style pick-and-transport plan (base never stops during the pick)."""

    def job() -> None:
        from mmtrack.model.robot import load_robot
        from mmtrack.plan.files import FORMATS, format_plan
        from mmtrack.plan.generator import SHAPES, GeneratorConfig, generate_plan

        if shape not in SHAPES:
            raise UsageError(f"--shape must be one of {', '.join(SHAPES)}, got {shape!r}")
        chosen = output_format(output, fmt, _PLAN_SUFFIXES, "yaml")
        if chosen not in FORMATS:
            raise UsageError(f"--format must be one of {', '.join(FORMATS)}, got {chosen!r}")
        check_output(output, json_output, force, binary=False)
        cfg = from_dict(GeneratorConfig, apply_overrides({"shape": shape}, set_ or []))
        plan = generate_plan(load_robot(robot), cfg)
        write_text(output, format_plan(plan, chosen), force)
        if output != "-":
            stderr.print(f"wrote {output}")
        if json_output:
            typer.echo(
                json.dumps(
                    {
                        "output": output,
                        "rows": plan.n_rows,
                        "format": chosen,
                        "grasp_window_rows": plan.grasp_window,
                    }
                )
            )

    guarded(job)

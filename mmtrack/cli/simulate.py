"""``mmtrack simulate``: a reference tracked in closed loop, a run file out."""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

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
    with_topic,
)
from mmtrack.cli.console import print_run_summary
from mmtrack.cli.help import ProgressMode, shipped_or_file
from mmtrack.cli.progress import progress as progress_bar
from mmtrack.configs import shipped
from mmtrack.errors import UsageError
from mmtrack.io.text import read_stream, to_json

if TYPE_CHECKING:
    from mmtrack.jobs.simulate import SimulateJob
    from mmtrack.sim.loop import InitialOffset


MAX_OFFSET = 5.0  # m, the largest initial base error along x or y


def _parse_offset(text: str | None) -> InitialOffset | None:
    from mmtrack.sim.loop import InitialOffset

    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise UsageError(f"--initial-offset expects DX,DY,DTHETA (m, m, rad), got {text!r}")
    dx, dy, dtheta = values
    if max(abs(dx), abs(dy)) > MAX_OFFSET or abs(dtheta) > math.pi:
        raise UsageError(
            f"--initial-offset {text!r}: an initial error is at most {MAX_OFFSET:g} m along x "
            "and y and pi rad in heading (a tracking error, not another start)"
        )
    return InitialOffset(*values)


InputArgument = Annotated[
    str, typer.Argument(help="Reference HDF5 from `mmtrack plan`, a plan file or bag; - for stdin")
]
OutputOption = Annotated[
    str | None, typer.Option("-o", "--output", help="Run HDF5 file, - for stdout")
]
ControllerOption = Annotated[
    str | None,
    typer.Option(
        "--controller",
        help=f"Shipped controller ({', '.join(shipped('controllers'))}) or a YAML file",
        **shipped_or_file("controllers"),
    ),
]
ConfigOption = Annotated[
    Path | None, typer.Option("--config", help="YAML with plan/retime options")
]
OffsetOption = Annotated[
    str | None,
    typer.Option(
        "--initial-offset",
        help="Initial base error DX,DY,DTHETA [m, m, rad]; at most 5 m and pi rad",
    ),
]
ScenarioOption = Annotated[
    list[str] | None,
    typer.Option(
        "--scenario",
        help=f"Shipped scenario ({', '.join(shipped('scenarios'))}) or a YAML file; repeat to merge",
        **shipped_or_file("scenarios"),
    ),
]
SeedOption = Annotated[int, typer.Option("--seed", help="Seed of every random draw")]
ProgressOption = Annotated[
    ProgressMode,
    typer.Option("--progress", help="auto: a bar on a terminal; plain: lines, for logs"),
]


def simulate(
    input_file: InputArgument,
    output: OutputOption = None,
    controller: ControllerOption = None,
    robot: RobotOption = None,
    config: ConfigOption = None,
    set_: SetOption = None,
    topic: TopicOption = None,
    initial_offset: OffsetOption = None,
    scenario: ScenarioOption = None,
    seed: SeedOption = 0,
    json_output: JsonOption = False,
    force: ForceOption = False,
    quiet: QuietOption = False,
    verbose: VerboseOption = False,
    progress: ProgressOption = "auto",
) -> None:
    """Track a retimed reference in closed loop (LTV-MPC on the kinodynamic plant)."""

    def job() -> None:
        from mmtrack.jobs.simulate import load_simulate_config, run_simulate

        check_not_input(output, input_file)
        check_output(output, json_output, force)
        offset = _parse_offset(initial_offset)
        cfg = load_simulate_config(config, controller, with_topic(set_, topic), robot)
        data = read_stream(sys.stdin.buffer, "input") if input_file == "-" else None
        source = "<stdin>" if input_file == "-" else input_file
        shown = "off" if quiet and progress == "auto" else progress
        with progress_bar(shown, verbose and not quiet, quiet=quiet) as update:
            result = run_simulate(
                source,
                cfg,
                data,
                offset,
                update,
                scenario,
                seed,
                robot_given=robot is not None,
                controller=controller,
            )
        statistics = result.statistics
        summary = statistics.to_dict()
        if output is not None:
            _write(result, output, force, summary)
            summary = {**summary, "output": output}
        if not quiet:
            print_run_summary(statistics)
        if json_output:
            typer.echo(to_json(summary), nl=False)

    guarded(job)


def _write(result: SimulateJob, output: str, force: bool, summary: dict[str, Any]) -> None:
    """The run file (atomically, or to stdout for ``-``) with the statistics in ``summary/``."""
    from mmtrack.io.hdf5 import write_run

    meta = {**result.file_metadata(command_line()), "summary": summary}
    with hdf5_target(output, force) as tmp:
        write_run(tmp, result.run.reference, result.datasets(), meta, result.plan)

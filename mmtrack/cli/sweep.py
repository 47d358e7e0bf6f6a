"""``mmtrack sweep`` and ``mmtrack sweep-report``: many runs, and how often they succeed."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from mmtrack.cli.common import (
    JsonOption,
    QuietOption,
    RobotOption,
    VerboseOption,
    guarded,
    write_text,
)
from mmtrack.cli.console import printable, stderr
from mmtrack.cli.progress import progress as progress_bar
from mmtrack.cli.simulate import ProgressOption
from mmtrack.errors import UsageError
from mmtrack.io.text import to_json

SourcesArgument = Annotated[
    list[str], typer.Argument(help="A sweep definition (YAML with plans:), or plan files")
]


ResultsOption = Annotated[
    Path, typer.Option("-o", "--output", help="Results file (Parquet); resumed if it exists")
]
JobsOption = Annotated[
    int | None, typer.Option("--jobs", min=1, max=1024, help="Workers (default: all cores)")
]
SchedulerOption = Annotated[
    str | None,
    typer.Option("--scheduler", help="Dask: 'local' (a LocalCluster) or tcp://host:8786"),
]
ScenariosOption = Annotated[
    str,
    typer.Option(
        "--scenario", help="Scenarios, comma-separated; a+b merges (default: nominal, none)"
    ),
]
ControllersOption = Annotated[
    str, typer.Option("--controller", help="Controllers, comma-separated (default: ltv_mpc)")
]
SeedsOption = Annotated[str, typer.Option("--seeds", help="START:STOP (stop excluded)")]
GridSetOption = Annotated[
    list[str] | None,
    typer.Option("--set", help="key.path=v1,v2: sweep these values (repeatable)"),
]
FreshOption = Annotated[
    bool, typer.Option("--fresh", help="Start over: drop the rows already in the output")
]


def sweep(
    sources: SourcesArgument,
    output: ResultsOption = Path("sweep.parquet"),
    jobs: JobsOption = None,
    scheduler: SchedulerOption = None,
    scenario: ScenariosOption = "",
    controller: ControllersOption = "",
    seeds: SeedsOption = "0:10",
    set_: GridSetOption = None,
    robot: RobotOption = None,
    fresh: FreshOption = False,
    json_output: JsonOption = False,
    quiet: QuietOption = False,
    verbose: VerboseOption = False,
    progress: ProgressOption = "auto",
) -> None:
    """Run a grid of closed-loop cases (plans × scenarios × controllers × settings × seeds)
    on a process pool or Dask, one row per case in a Parquet file."""

    def job() -> None:
        from mmtrack.jobs.sweep import grid_config, run_sweep, sweep_definition

        first = Path(sources[0])
        definition = sweep_definition(first) if len(sources) == 1 else None
        if definition is not None:
            if scenario or controller or set_ or seeds != "0:10":
                raise UsageError("give the grid in the sweep file or on the command line, not both")
            config, base = definition, first.parent
        else:
            names = [s.strip() for s in scenario.split(",") if s.strip()]
            controllers = [c.strip() for c in controller.split(",") if c.strip()]
            config = grid_config(sources, names, controllers, seeds, set_ or [], robot)
            base = Path.cwd()
        if fresh and output.exists():
            _drop(output)
        shown = "off" if quiet and progress == "auto" else progress
        with progress_bar(
            shown, verbose and not quiet, label="cases", stages=False, quiet=quiet
        ) as update:
            outcome = run_sweep(config, base, output, jobs, scheduler, update)
        summary = {
            "output": str(outcome.output),
            "cases": len(outcome.rows),
            "ran": outcome.ran,
            "skipped": outcome.skipped,
            "workers": outcome.workers,
            "wall_s": outcome.wall_s,
        }
        if not quiet:
            stderr.print(
                f"{outcome.ran} cases run, {outcome.skipped} already in {outcome.output}, "
                f"{outcome.workers} workers, {outcome.wall_s:.1f} s"
            )
        if json_output:
            typer.echo(to_json(summary), nl=False)

    guarded(job)


def _drop(output: Path) -> None:
    """Remove a previous results file (only one: never a folder, link or device)."""
    from mmtrack.sweep.results import read_results

    if output.is_symlink() or not output.is_file():
        raise UsageError(f"{output}: not a regular file; --fresh removes results files only")
    read_results(output)  # refuses anything that is not a results file
    output.unlink()


def sweep_report(
    results: Annotated[Path, typer.Argument(help="Results file of mmtrack sweep")],
    output: Annotated[
        str | None, typer.Option("-o", "--output", help="Write the JSON report here")
    ] = None,
    json_output: JsonOption = False,
    plot: Annotated[
        Path | None,
        typer.Option("--plot", help="PNG: grasp-error CDF and success rates (needs [plot])"),
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite the outputs")] = False,
    quiet: QuietOption = False,
) -> None:
    """Success rate (95 % Wilson interval) and tails of every group of a sweep."""

    def job() -> None:
        from mmtrack.jobs.sweep import sweep_report as report
        from mmtrack.sweep.results import read_results

        groups = report(results)
        if not quiet:
            _print_table(groups)
        if plot is not None:
            from mmtrack.report.plots import write_sweep_figure

            write_sweep_figure(groups, read_results(results), plot, force)
        text = to_json({"schema": "mmtrack-sweep-report/1", "groups": groups}, indent=1)
        if output is not None:
            write_text(output, text, force)
        if json_output:
            typer.echo(text, nl=False)

    guarded(job)


def _fmt(value: Any, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


TEXT_COLUMNS = ("plan", "scenario", "controller", "setting", "failures")  # may wrap


def _print_table(groups: list[dict[str, Any]]) -> None:
    table = Table(title="sweep: success rate (95 % Wilson interval) and tails")
    for column in (
        "plan", "scenario", "controller", "setting", "n", "success", "95 % interval",
        "grasp err p50/p95/max [mm]", "EE RMS p95 [mm]", "collisions", "failures",
    ):  # fmt: skip
        table.add_column(column, no_wrap=column not in TEXT_COLUMNS)  # numbers never cut
    for g in groups:
        low, high = g["interval_95"]
        grasp, ee = g["grasp_error_mm"], g["ee_rms_mm"]
        failures = ", ".join(f"{k} {len(v)}" for k, v in g["failures"].items()) or "–"
        table.add_row(
            *(printable(g[k]) for k in ("plan", "scenario", "controller")),
            printable(g["setting"]) or "–", str(g["cases"]),
            f"{100 * g['success_rate']:.1f} %", f"{100 * low:.1f}–{100 * high:.1f} %",
            f"{_fmt(grasp['p50'])}/{_fmt(grasp['p95'])}/{_fmt(grasp['max'])}",
            _fmt(ee["p95"], 3), f"{100 * g['collision_rate']:.1f} %", failures,
        )  # fmt: skip
    stderr.print(table)

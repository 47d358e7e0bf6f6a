"""``mmtrack export``, ``compare`` and ``report``: what users take away from runs."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path
from typing import Annotated

import typer

from mmtrack.cli.common import (
    ForceOption,
    JsonOption,
    QuietOption,
    check_not_input,
    check_output,
    command_line,
    guarded,
    hdf5_target,
    output_format,
    read_binary_input,
    write_text,
)
from mmtrack.cli.console import printable, stderr
from mmtrack.cli.help import CompareFormat, ExportFormat, ExportWhat, FigureFormat
from mmtrack.errors import UsageError
from mmtrack.io.text import to_json


def export(
    run_file: Annotated[str, typer.Argument(help="Run HDF5 from `mmtrack simulate`, - for stdin")],
    what: Annotated[ExportWhat, typer.Option("--what", help="What to write")] = "summary",
    fmt: Annotated[
        ExportFormat | None,
        typer.Option(
            "--format",
            help="rosbag2: a bag folder (MCAP); rerun: a .rrd recording (default: json, or "
            "from the -o suffix)",
        ),
    ] = None,
    rate: Annotated[
        float | None,
        typer.Option(
            "--rate",
            help="Resample to this rate [Hz] (torques held, joint set-points on their cubic Hermite spline, rest linear)",
        ),
    ] = None,
    output: Annotated[str, typer.Option("-o", "--output", help="Output file, - for stdout")] = "-",
    force: ForceOption = False,
    quiet: QuietOption = False,
) -> None:
    """Export command sequences, error series or the error report of a run."""

    def job() -> None:
        from mmtrack.io.hdf5 import write_export
        from mmtrack.jobs import export as jobs

        check_not_input(output, run_file)
        suffix = Path(output).suffix.lower() if output != "-" else ""
        chosen = output_format(output, fmt, _EXPORT_SUFFIXES, "json")
        if chosen in _WHOLE_RUN:  # a bag folder or a recording, never stdout
            if output == "-":
                raise UsageError(f"--format {chosen} writes {_WHOLE_RUN[chosen]}")
            if chosen == "rerun":
                check_output(output, False, force, binary=True)
            source, data = read_binary_input(run_file)
            writer = jobs.write_rosbag if chosen == "rosbag2" else jobs.write_rerun
            writer(jobs.load_run(source, data), source, Path(output), force)
            _wrote(output, quiet)
            return
        check_output(output, False, force, binary=chosen == "hdf5")
        source, data = read_binary_input(run_file)
        run = jobs.load_run(source, data)
        if chosen == "hdf5":
            groups, report = jobs.hdf5_payload(run, what, rate)
            meta = {**run.meta, "command_line": command_line()}
            with hdf5_target(output, force) as tmp:
                write_export(tmp, groups, report, meta)
        else:
            write_text(output, jobs.render_text(run, what, chosen, rate, suffix), force)
        _wrote(output, quiet)

    guarded(job)


def _wrote(output: str, quiet: bool) -> None:
    if output != "-" and not quiet:
        stderr.print(f"wrote {output}")


_WHOLE_RUN = {"rosbag2": "a bag folder: give -o DIR", "rerun": "a recording file: give -o FILE.rrd"}
_EXPORT_SUFFIXES: dict[str, tuple[str, ...]] = {
    ".h5": ("hdf5",),
    ".hdf5": ("hdf5",),
    ".csv": ("csv",),
    ".json": ("json", "ros"),
    ".yaml": ("ros",),
    ".yml": ("ros",),
    ".rrd": ("rerun",),
}


def compare(
    runs: Annotated[list[str], typer.Argument(help="Run HDF5 files")],
    fmt: Annotated[
        CompareFormat | None,
        typer.Option("--format", help="Default: table on a terminal, else CSV"),
    ] = None,
    json_output: JsonOption = False,
    quiet: QuietOption = False,
) -> None:
    """Headline figures of several runs side by side (-q accepted: it writes only to stdout)."""

    def job() -> None:
        from mmtrack.jobs.export import compare as compare_runs
        from mmtrack.report.compare import render_table
        from mmtrack.report.writers import rows_csv

        rows = compare_runs(runs)
        chosen = "json" if json_output else fmt or ("table" if sys.stdout.isatty() else "csv")
        if chosen == "json":
            sys.stdout.write(to_json({"runs": rows}))
        elif chosen == "csv":
            sys.stdout.write(rows_csv(rows))
        else:
            shown = [
                {k: printable(v) if isinstance(v, str) else v for k, v in r.items()} for r in rows
            ]
            sys.stdout.write(render_table(shown, shutil.get_terminal_size().columns))

    guarded(job)


def report(
    run_file: Annotated[str, typer.Argument(help="Run HDF5 from `mmtrack simulate`, - for stdin")],
    output: Annotated[Path, typer.Option("-o", "--output", help="Folder for the plots")] = Path(
        "report"
    ),
    fmt: Annotated[FigureFormat, typer.Option("--format", help="Plot format")] = "png",
    dpi: Annotated[int, typer.Option("--dpi", help="Resolution of PNG (10..1200)")] = 100,
    force: ForceOption = False,
    json_output: JsonOption = False,
    quiet: QuietOption = False,
) -> None:
    """Plots of a run: top view, errors, actuators vs limits, controller time, joints, clearance."""

    def job() -> None:
        from mmtrack.jobs.export import load_run
        from mmtrack.report.plots import write_report

        source, data = read_binary_input(run_file)
        run = load_run(source, data)
        files = write_report(run, output, force, fmt, dpi)
        for path in files if not quiet else ():
            stderr.print(f"wrote {path}")
        if json_output:
            typer.echo(to_json({"files": [str(p) for p in files]}), nl=False)

    guarded(job)

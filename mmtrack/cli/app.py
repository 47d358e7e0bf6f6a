"""Command-line interface: a thin typed layer over the library (no numerics here).

Data goes to stdout (or files), logs and summaries to stderr. Exit codes are
listed in :mod:`mmtrack.errors` and the README.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from mmtrack import __version__
from mmtrack.cli.console import print_plan_summary, print_run_summary, stderr
from mmtrack.cli.console import progress as progress_bar
from mmtrack.config import apply_overrides, from_dict
from mmtrack.errors import EXIT_CODES, IOFailure, MmtrackError, UsageError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Offline trajectory tracking for non-holonomic mobile manipulators.\n\n"
    + "Exit codes: "
    + "; ".join(f"{k} {v}" for k, v in EXIT_CODES.items()),
)

SetOption = Annotated[
    list[str] | None, typer.Option("--set", help="Override a config key: key.path=value")
]
RobotOption = Annotated[
    str | None, typer.Option("--robot", help="Shipped robot name or path to a robot YAML")
]
ForceOption = Annotated[bool, typer.Option("--force", help="Overwrite an existing output file")]
JsonOption = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout")]


def _guarded(job: Callable[[], None]) -> None:
    """Run ``job``; turn our errors into a one-line message and their exit code."""
    try:
        job()
    except MmtrackError as exc:
        stderr.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
        raise typer.Exit(exc.exit_code) from None
    except KeyboardInterrupt:
        stderr.print("interrupted")
        raise typer.Exit(130) from None
    except Exception as exc:
        if os.environ.get("MMTRACK_DEBUG"):
            raise
        stderr.print(
            f"[bold red]internal error:[/] {type(exc).__name__}: {exc} "
            "(a bug: rerun with MMTRACK_DEBUG=1 for the traceback and report it)",
            soft_wrap=True,
        )
        raise typer.Exit(1) from None


def _version(value: bool) -> None:
    if value:
        typer.echo(f"mmtrack {__version__}")
        raise typer.Exit()


@app.callback()
def main_callback(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Show the version")
    ] = False,
) -> None:
    """mmtrack: import, retime, track and export pick-and-transport plans."""


def _check_output(output: str | None, json_output: bool, force: bool) -> None:
    """Reject conflicting stdout use and an existing output file before any work is done."""
    from mmtrack.io.atomic import check_target

    if output == "-" and json_output:
        raise UsageError("--json and -o - both write to stdout: choose one")
    if output not in (None, "-"):
        check_target(Path(output), force)


def _hdf5_target(output: str, force: bool):  # type: ignore[no-untyped-def]
    """Context manager yielding a temp path that becomes ``output`` (or goes to stdout)."""
    from mmtrack.io.atomic import atomic_path, binary_stdout

    return binary_stdout() if output == "-" else atomic_path(Path(output), force)


def _command_line() -> str:
    return " ".join(["mmtrack", *sys.argv[1:]])


def _read_input(name: str) -> tuple[str, str | None]:
    if name == "-":
        return "<stdin>", sys.stdin.read()
    return name, None


@app.command()
def plan(
    plan_file: Annotated[str, typer.Argument(help="Plan file (CSV/YAML/JSON), - for stdin")],
    output: Annotated[
        str | None, typer.Option("-o", "--output", help="Reference HDF5 file, - for stdout")
    ] = None,
    robot: RobotOption = None,
    config: Annotated[
        Path | None, typer.Option("--config", help="YAML config (see configs/plan.yaml)")
    ] = None,
    set_: SetOption = None,
    json_output: JsonOption = False,
    force: ForceOption = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No summary on stderr")] = False,
) -> None:
    """Validate a plan and retime it with TOPP-RA under every limit of the robot."""

    def job() -> None:
        from mmtrack.io.hdf5 import write_reference
        from mmtrack.jobs.plan import load_plan_config, run_plan

        _check_output(output, json_output, force)
        cfg = load_plan_config(config, set_ or [], robot)
        source, text = _read_input(plan_file)
        result = run_plan(plan_file if text is None else source, cfg, text)
        summary = result.summary()
        if output is not None:
            meta = result.file_metadata(_command_line(), summary)
            with _hdf5_target(output, force) as tmp:
                write_reference(tmp, result.result.reference, result.plan, meta)
            summary["output"] = output
        if not quiet:
            print_plan_summary(summary)
        if json_output:
            typer.echo(json.dumps(summary))

    _guarded(job)


def _parse_offset(text: str | None):  # type: ignore[no-untyped-def]
    from mmtrack.sim.loop import InitialOffset

    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3:
        raise UsageError(f"--initial-offset expects DX,DY,DTHETA (m, m, rad), got {text!r}")
    return InitialOffset(*values)


@app.command()
def simulate(
    input_file: Annotated[
        str, typer.Argument(help="Reference HDF5 from `mmtrack plan`, or a plan file; - for stdin")
    ],
    output: Annotated[
        str | None, typer.Option("-o", "--output", help="Run HDF5 file, - for stdout")
    ] = None,
    controller: Annotated[
        str | None,
        typer.Option(
            "--controller",
            help="Shipped controller (ltv_mpc, ltv_mpc_full, nmpc, nmpc_gn, nmpc_sqp, classical) or YAML",
        ),
    ] = None,
    robot: RobotOption = None,
    config: Annotated[
        Path | None, typer.Option("--config", help="YAML with plan/retime options")
    ] = None,
    set_: SetOption = None,
    initial_offset: Annotated[
        str | None,
        typer.Option("--initial-offset", help="Initial base error DX,DY,DTHETA [m, m, rad]"),
    ] = None,
    scenario: Annotated[
        list[str] | None,
        typer.Option("--scenario", help="Shipped scenario name or YAML (repeat to merge)"),
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of every random draw")] = 0,
    json_output: JsonOption = False,
    force: ForceOption = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress or summary")] = False,
) -> None:
    """Track a retimed reference in closed loop (LTV-MPC on the kinodynamic plant)."""

    def job() -> None:
        from mmtrack.io.hdf5 import write_run
        from mmtrack.jobs.simulate import load_simulate_config, run_simulate

        _check_output(output, json_output, force)
        offset = _parse_offset(initial_offset)
        cfg = load_simulate_config(config, controller, set_ or [], robot)
        data = sys.stdin.buffer.read() if input_file == "-" else None
        source = "<stdin>" if input_file == "-" else input_file
        with progress_bar(quiet) as progress:
            result = run_simulate(source, cfg, data, offset, progress, scenario, seed)
        summary = result.run.summary
        if output is not None:
            meta = result.file_metadata(_command_line())
            with _hdf5_target(output, force) as tmp:
                write_run(tmp, result.reference, result.datasets(), meta, result.plan)
            summary = {**summary, "output": output}
        if not quiet:
            print_run_summary(summary)
        if json_output:
            typer.echo(json.dumps(summary))

    _guarded(job)


def _read_binary_input(name: str) -> tuple[str, bytes | None]:
    if name == "-":
        return "<stdin>", sys.stdin.buffer.read()
    return name, None


def _write_text(output: str, text: str, force: bool) -> None:
    from mmtrack.io.atomic import atomic_path

    if output == "-":
        sys.stdout.write(text)
        return
    with atomic_path(Path(output), force) as tmp:
        try:
            tmp.write_text(text)
        except OSError as exc:
            raise IOFailure(f"{output}: {exc.strerror}") from exc


@app.command()
def export(
    run_file: Annotated[str, typer.Argument(help="Run HDF5 from `mmtrack simulate`, - for stdin")],
    what: Annotated[
        str, typer.Option("--what", help="commands | errors | summary | all")
    ] = "summary",
    fmt: Annotated[
        str | None,
        typer.Option("--format", help="hdf5 | csv | json | ros (default: json, or from -o suffix)"),
    ] = None,
    rate: Annotated[
        float | None,
        typer.Option("--rate", help="Resample to this rate [Hz] (torques held, rest linear)"),
    ] = None,
    output: Annotated[str, typer.Option("-o", "--output", help="Output file, - for stdout")] = "-",
    force: ForceOption = False,
) -> None:
    """Export command sequences, error series or the error report of a run."""

    def job() -> None:
        from mmtrack.io.hdf5 import write_export
        from mmtrack.jobs.export import FORMATS, hdf5_payload, load_run, render_text

        suffix = Path(output).suffix.lower() if output != "-" else ""
        chosen = fmt or {".h5": "hdf5", ".hdf5": "hdf5", ".csv": "csv"}.get(suffix, "json")
        if chosen not in FORMATS:
            raise UsageError(f"--format must be one of {', '.join(FORMATS)}, got {chosen!r}")
        if output not in (None, "-"):
            _check_output(output, False, force)
        source, data = _read_binary_input(run_file)
        run = load_run(source, data)
        if chosen == "hdf5":
            groups, report = hdf5_payload(run, what, rate)
            meta = {**run.meta, "command_line": _command_line()}
            with _hdf5_target(output, force) as tmp:
                write_export(tmp, groups, report, meta)
            return
        _write_text(output, render_text(run, what, chosen, rate, suffix), force)

    _guarded(job)


@app.command()
def compare(
    runs: Annotated[list[str], typer.Argument(help="Run HDF5 files")],
    fmt: Annotated[
        str | None,
        typer.Option(
            "--format", help="table | csv | json (default: table on a terminal, else CSV)"
        ),
    ] = None,
    json_output: JsonOption = False,
) -> None:
    """Headline figures of several runs side by side."""

    def job() -> None:
        from mmtrack.jobs.export import compare as compare_runs
        from mmtrack.report.tables import COMPARE_COLUMNS
        from mmtrack.report.writers import rows_csv, to_json

        rows = compare_runs(runs)
        chosen = "json" if json_output else fmt or ("table" if sys.stdout.isatty() else "csv")
        if chosen == "json":
            sys.stdout.write(to_json({"runs": rows}))
        elif chosen == "csv":
            sys.stdout.write(rows_csv(rows))
        elif chosen == "table":
            table = Table(title="runs", title_justify="left")
            for name, unit, _ in COMPARE_COLUMNS:
                table.add_column(escape(f"{name} [{unit}]" if unit else name))
            for row in rows:
                table.add_row(
                    *(f"{v:.3f}" if isinstance(v, float) else str(v) for v in row.values())
                )
            Console().print(table)
        else:
            raise UsageError(f"--format must be table, csv or json, got {chosen!r}")

    _guarded(job)


@app.command()
def report(
    run_file: Annotated[str, typer.Argument(help="Run HDF5 from `mmtrack simulate`, - for stdin")],
    output: Annotated[Path, typer.Option("-o", "--output", help="Folder for the PNG plots")] = Path(
        "report"
    ),
    force: ForceOption = False,
    json_output: JsonOption = False,
) -> None:
    """Plots of a run (PNG): path, errors, actuators vs limits, controller time, joints."""

    def job() -> None:
        from mmtrack.jobs.export import load_run
        from mmtrack.report.plots import write_report

        source, data = _read_binary_input(run_file)
        run = load_run(source, data)
        files = write_report(run, output, force)
        for path in files:
            stderr.print(f"wrote {path}")
        if json_output:
            typer.echo(json.dumps({"files": [str(p) for p in files]}))

    _guarded(job)


@app.command()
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
        from mmtrack.plan.generator import GeneratorConfig, generate_plan

        chosen = fmt or (Path(output).suffix.lstrip(".").replace("yml", "yaml") or "yaml")
        if output == "-" and fmt is None:
            chosen = "yaml"
        if chosen not in FORMATS:
            raise UsageError(f"--format must be one of {', '.join(FORMATS)}, got {chosen!r}")
        if output == "-" and json_output:
            raise UsageError("--json and -o - both write to stdout: choose one")
        cfg = from_dict(GeneratorConfig, apply_overrides({"shape": shape}, set_ or []))
        plan = generate_plan(load_robot(robot), cfg)
        _write_text(output, format_plan(plan, chosen), force)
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

    _guarded(job)


def main() -> None:
    """Console-script entry point."""
    try:
        app()
    except KeyboardInterrupt:  # outside a command's own handling (argument parsing, startup)
        stderr.print("interrupted")
        sys.exit(130)

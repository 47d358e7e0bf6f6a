"""The ``mmtrack`` command: a thin typed layer over :mod:`mmtrack.jobs` (no numerics here).

Data goes to stdout (or files), logs and summaries to stderr. Exit codes are
listed in :mod:`mmtrack.errors` and the README. One module per job: :mod:`.plan`
(plan, generate), :mod:`.simulate`, :mod:`.export` (export, compare, report).
"""

from __future__ import annotations

from typing import Annotated

import typer

from mmtrack import __version__
from mmtrack.cli import export, plan, simulate, sweep
from mmtrack.cli.common import Terminated, handle_sigterm, open_missing_streams
from mmtrack.cli.console import stderr
from mmtrack.cli.help import EXAMPLES, Command
from mmtrack.errors import EXIT_CODES
from mmtrack.interrupts import leave

app = typer.Typer(
    add_completion=True,
    context_settings={"help_option_names": ["-h", "--help"]},
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts say "[m]" for units: never markup
    help="Offline trajectory tracking for non-holonomic mobile manipulators.\n\n"
    + "Exit codes: "
    + "; ".join(f"{k} {v}" for k, v in EXIT_CODES.items()),
)
for command, name in (
    (plan.plan, "plan"),
    (simulate.simulate, "simulate"),
    (export.export, "export"),
    (export.compare, "compare"),
    (export.report, "report"),
    (plan.generate, "generate"),
    (sweep.sweep, "sweep"),
    (sweep.sweep_report, "sweep-report"),
):
    app.command(name=name, cls=Command, epilog=EXAMPLES[name])(command)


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


def main() -> None:
    """Console-script entry point."""
    handle_sigterm()
    open_missing_streams()
    code: int | str | None = 0
    try:
        app()
    except SystemExit as exc:
        code = exc.code
    except KeyboardInterrupt:  # outside a command's own handling (argument parsing, startup)
        stderr.print("interrupted")
        code = 130
    except Terminated:
        stderr.print("terminated")
        code = 143
    leave(code)

"""What every command shares: typed options, error handling, input and output plumbing."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Annotated

import typer
from rich.text import Text

from mmtrack.cli.console import stderr
from mmtrack.errors import IOFailure, MmtrackError, UsageError

SetOption = Annotated[
    list[str] | None, typer.Option("--set", help="Override a config key: key.path=value")
]
RobotOption = Annotated[
    str | None, typer.Option("--robot", help="Shipped robot name or path to a robot YAML")
]
ForceOption = Annotated[bool, typer.Option("--force", help="Overwrite an existing output file")]
JsonOption = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout")]


def guarded(job: Callable[[], None]) -> None:
    """Run ``job``; turn our errors into a one-line message and their exit code."""
    try:
        job()
    except MmtrackError as exc:
        stderr.print(Text("error: ", style="bold red"), str(exc), sep="", soft_wrap=True)
        raise typer.Exit(exc.exit_code) from None
    except KeyboardInterrupt:
        stderr.print("interrupted")
        raise typer.Exit(130) from None
    except Exception as exc:
        if os.environ.get("MMTRACK_DEBUG"):
            raise
        stderr.print(
            Text("internal error: ", style="bold red"),
            f"{type(exc).__name__}: {exc} "
            "(a bug: rerun with MMTRACK_DEBUG=1 for the traceback and report it)",
            sep="",
            soft_wrap=True,
        )
        raise typer.Exit(1) from None


def check_output(output: str | None, json_output: bool, force: bool) -> None:
    """Reject conflicting stdout use and an existing output file before any work is done."""
    from mmtrack.io.atomic import check_target

    if output == "-" and json_output:
        raise UsageError("--json and -o - both write to stdout: choose one")
    if output not in (None, "-"):
        check_target(Path(output), force)


def hdf5_target(output: str, force: bool) -> AbstractContextManager[Path]:
    """Context manager yielding a temp path that becomes ``output`` (or goes to stdout)."""
    from mmtrack.io.atomic import atomic_path, binary_stdout

    return binary_stdout() if output == "-" else atomic_path(Path(output), force)


def command_line() -> str:
    return " ".join(["mmtrack", *sys.argv[1:]])


def read_input(name: str) -> tuple[str, str | None]:
    if name == "-":
        return "<stdin>", sys.stdin.read()
    return name, None


def read_binary_input(name: str) -> tuple[str, bytes | None]:
    if name == "-":
        return "<stdin>", sys.stdin.buffer.read()
    return name, None


def write_text(output: str, text: str, force: bool) -> None:
    from mmtrack.io.atomic import atomic_path

    if output == "-":
        sys.stdout.write(text)
        return
    with atomic_path(Path(output), force) as tmp:
        try:
            tmp.write_text(text)
        except OSError as exc:
            raise IOFailure(f"{output}: {exc.strerror}") from exc

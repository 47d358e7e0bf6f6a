"""What every command shares: typed options, error handling, input and output plumbing."""

from __future__ import annotations

import contextlib
import json
import os
import sys
from collections.abc import Callable
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Annotated

import typer
from rich.text import Text

from mmtrack.cli.console import shorten_quoted, stderr
from mmtrack.cli.help import shipped_or_file
from mmtrack.errors import IOFailure, MmtrackError, UsageError
from mmtrack.interrupts import Terminated, reraise_pending
from mmtrack.interrupts import install as install_signal_handlers
from mmtrack.io.text import read_stream

SetOption = Annotated[
    list[str] | None, typer.Option("--set", help="Override a config key: key.path=value")
]
RobotOption = Annotated[
    str | None,
    typer.Option(
        "--robot", help="Shipped robot name or path to a robot YAML", **shipped_or_file("robots")
    ),
]
TopicOption = Annotated[
    str | None,
    typer.Option(
        "--topic",
        help="A bag's plan topic (DisplayTrajectory, RobotTrajectory or JointTrajectory; "
        "default: the first), same as --set bag.topic=TOPIC",
    ),
]
ForceOption = Annotated[bool, typer.Option("--force", help="Overwrite an existing output file")]
JsonOption = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout")]
QuietOption = Annotated[bool, typer.Option("--quiet", "-q", help="Nothing on stderr but errors")]
VerboseOption = Annotated[
    bool, typer.Option("--verbose", "-v", help="Every stage and its details, timed, on stderr")
]


def with_topic(overrides: list[str] | None, topic: str | None) -> list[str]:
    """The ``--set`` overrides, and ``--topic`` as the override it stands for."""
    return [*(overrides or []), *([f"bag.topic={json.dumps(topic)}"] if topic else [])]


def handle_sigterm() -> None:
    """Turn SIGTERM into :class:`Terminated` (exit 143 after the cleanup) and Ctrl-C into
    ``KeyboardInterrupt`` (exit 130), also inside a foreign library's call."""
    install_signal_handlers()


class ClosedStream:
    """Stands for a standard stream the shell closed (``>&-``, ``<&-``): any use of it is
    an :class:`IOFailure` (exit 5) naming it, not an ``AttributeError`` on ``None``."""

    def __init__(self, name: str) -> None:
        self.name = name

    def _closed(self, *args: object) -> None:
        raise IOFailure(f"{self.name} is closed: give the command a {self.name}")

    write = read = fileno = _closed

    @property
    def buffer(self) -> None:
        self._closed()

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return False


def open_missing_streams() -> None:
    """Put a :class:`ClosedStream` where the shell closed stdin or stdout; messages to a
    closed stderr (``2>&-``) go nowhere, and the exit code still says what happened."""
    if sys.stderr is None:
        sys.stderr = open(os.devnull, "w")  # noqa: SIM115 (the process's stderr until exit)
    if sys.stdin is None:
        sys.stdin = ClosedStream("stdin")
    if sys.stdout is None:
        sys.stdout = ClosedStream("stdout")


def guarded(job: Callable[[], None]) -> None:
    """Run ``job``; turn our errors into a one-line message and their exit code."""
    try:
        job()
        sys.stdout.flush()  # now: a full disk or a gone reader is exit 5, not a warning at exit
    except Terminated:
        stderr.print("terminated")
        raise typer.Exit(143) from None
    except MmtrackError as exc:
        stderr.print(
            Text("error: ", style="bold red"), shorten_quoted(str(exc)), sep="", soft_wrap=True
        )
        raise typer.Exit(exc.exit_code) from None
    except KeyboardInterrupt:
        stderr.print("interrupted")
        raise typer.Exit(130) from None
    except OSError as exc:  # writing to stdout or stderr failed (full disk, closed pipe)
        with contextlib.suppress(OSError):  # what is left in stdout's buffer is not retried
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - lives until the process ends
        message = f"I/O failure ({exc.strerror or exc})"
        stderr.print(Text("error: ", style="bold red"), message, sep="")
        raise typer.Exit(5) from None
    except Exception as exc:
        reraise_pending()  # an interrupt a foreign library turned into an error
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


def check_output(output: str | None, json_output: bool, force: bool, binary: bool = True) -> None:
    """Reject what the output step would refuse, before any work is done.

    Conflicting stdout use, binary output to a terminal, an existing file
    without ``force``, a special file, a missing or read-only folder.
    """
    from mmtrack.io.atomic import check_stdout_binary, check_target

    if output == "-" and json_output:
        raise UsageError("--json and -o - both write to stdout: choose one")
    if output == "-" and binary:
        check_stdout_binary()
    if output not in (None, "-"):
        check_target(Path(output), force)


def output_format(
    output: str | None, fmt: str | None, by_suffix: dict[str, tuple[str, ...]], default: str
) -> str:
    """The format to write: ``--format``, else the one the suffix names, else ``default``.

    ``by_suffix`` maps a suffix to the formats such a file may hold (the first
    is implied); a ``--format`` the suffix contradicts is a usage error.
    """
    suffix = Path(output).suffix.lower() if output not in (None, "-") else ""
    allowed = by_suffix.get(suffix)
    if fmt is not None and allowed is not None and fmt not in allowed:
        raise UsageError(
            f"--format {fmt} but {output!r} names a {allowed[0]} file: "
            "change the suffix or drop --format"
        )
    return fmt or (allowed[0] if allowed else default)


def hdf5_target(output: str, force: bool) -> AbstractContextManager[Path]:
    """Context manager yielding a temp path that becomes ``output`` (or goes to stdout)."""
    from mmtrack.io.atomic import atomic_path, binary_stdout

    return binary_stdout() if output == "-" else atomic_path(Path(output), force)


def command_line() -> str:
    """The command as typed, for file metadata (a name that is not UTF-8 shows its bytes as
    escapes: HDF5 attributes are UTF-8)."""
    return safe_text(" ".join(["mmtrack", *sys.argv[1:]]))


def safe_text(text: str) -> str:
    """``text`` with the undecodable bytes of a file name (surrogate escapes) as ``\\xNN``."""
    return text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")


def check_not_input(output: str | None, *inputs: str) -> None:
    """Refuse an output that is one of the inputs: writing it would destroy what is read."""
    if output in (None, "-") or not Path(output).exists():
        return
    for source in inputs:
        if source != "-" and Path(source).exists() and os.path.samefile(output, source):
            raise UsageError(f"-o {output} is the input {source}: choose another output file")


def read_binary_input(name: str) -> tuple[str, bytes | None]:
    if name == "-":
        return "<stdin>", read_stream(sys.stdin.buffer, "input")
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

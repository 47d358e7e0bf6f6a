"""What a long command shows while it works: the stage it is in and how far it got.

The library logs its stages on the ``mmtrack`` logger (``info``: "retiming", "building the
controller", "compiling the dynamics", "simulating", "holding the final pose until the
robot settles") and their details (``debug``: sizes and durations). Here they become the
label of a progress bar on a terminal (``--progress auto``), lines on stderr for logs
(``plain``), or nothing (``off``, ``-q``); ``-v`` adds the details, each line stamped with
the time since the command started.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time
from collections.abc import Callable, Iterator

from mmtrack.choices import NOTICE, PROGRESS_MODES
from mmtrack.cli.console import stderr
from mmtrack.errors import UsageError

PLAIN_EVERY = 0.1  # plain progress: a line per tenth of the run (and at its first step)
Update = Callable[[int, int], None]
Message = Callable[[str], None]


class _Stages(logging.Handler):
    """Sends the library's stages to ``on_stage``, (verbose) details to ``on_detail``, and
    notices and warnings to ``on_warning`` (a line in every mode: what the user should know,
    e.g. that the first run compiles)."""

    def __init__(
        self,
        on_stage: Callable[[str], None],
        on_detail: Callable[[str], None],
        on_warning: Callable[[str], None],
    ):
        super().__init__(logging.DEBUG)
        self.on_stage, self.on_detail, self.on_warning = on_stage, on_detail, on_warning

    def emit(self, record: logging.LogRecord) -> None:
        message = record.getMessage()
        if record.levelno >= logging.WARNING:
            self.on_warning(f"warning: {message}")
        elif record.levelno >= NOTICE:
            self.on_warning(message)
        else:
            (self.on_stage if record.levelno >= logging.INFO else self.on_detail)(message)


@contextlib.contextmanager
def _listening(handler: _Stages, verbose: bool) -> Iterator[None]:
    logger = logging.getLogger("mmtrack")
    level = logger.level
    logger.setLevel(logging.DEBUG if verbose else logging.INFO)
    logger.addHandler(handler)
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)


@contextlib.contextmanager
def progress(
    mode: str,
    verbose: bool = False,
    label: str = "simulating",
    stages: bool = True,
    quiet: bool = False,
) -> Iterator[Update | None]:
    """Progress on stderr: ``auto`` a bar labelled with the current stage on a terminal
    (nothing elsewhere), ``plain`` a line per stage and, while ``label`` runs, at its first
    step and every tenth (``simulating DONE/TOTAL (about T left)``), ``off`` nothing.
    ``verbose`` prints every stage and detail as a line, whatever the mode. Without
    ``stages`` (a sweep: its workers' stages are per case) only ``verbose`` shows them.
    Warnings are a line on stderr in every mode, unless ``quiet``."""
    if mode not in PROGRESS_MODES:
        raise UsageError(f"--progress must be one of {', '.join(PROGRESS_MODES)}, got {mode!r}")
    start = time.monotonic()

    def stamped(message: str) -> str:
        return f"[{time.monotonic() - start:7.2f} s] {message}"

    def line(message: str) -> None:
        print(stamped(message), file=sys.stderr, flush=True)

    def nothing(message: str) -> None:
        pass

    def warning(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    quiet_line = line if verbose else nothing
    if mode == "auto" and stderr.is_terminal:
        with _bar(stamped if verbose else None, "starting" if stages else label) as bar:
            update, on_stage, on_detail, on_warning = bar
            stage = on_stage if stages else on_detail
            with _listening(_Stages(stage, on_detail, nothing if quiet else on_warning), verbose):
                yield update
        return
    plain = mode == "plain"
    on_stage = line if (plain and stages) or verbose else quiet_line
    with _listening(_Stages(on_stage, quiet_line, nothing if quiet else warning), verbose):
        yield _plain_progress(start, label) if plain else None


@contextlib.contextmanager
def _bar(
    stamped: Callable[[str], str] | None, first: str
) -> Iterator[tuple[Update, Message, Message, Message]]:
    """A bar labelled ``first``, then with each stage; ``stamped`` (verbose) also prints
    every message; warnings are printed above it."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn())
    with Progress(*columns, TimeRemainingColumn(), console=stderr, transient=True) as bar:
        task = bar.add_task(first, total=None)

        def update(done: int, total: int) -> None:
            if done % 10 == 0 or done == total:
                bar.update(task, completed=done, total=total)

        def on_detail(message: str) -> None:
            if stamped is not None:
                bar.console.print(stamped(message), markup=False, highlight=False)

        def on_stage(message: str) -> None:
            bar.update(task, description=message, completed=0, total=None)
            on_detail(message)

        def on_warning(message: str) -> None:
            bar.console.print(message, markup=False, highlight=False)

        yield update, on_stage, on_detail, on_warning


def _plain_progress(start: float, label: str) -> Update:
    """Plain progress lines, with the time left estimated from the rate since ``start``."""

    def update(done: int, total: int) -> None:
        step = max(1, round(PLAIN_EVERY * total))
        if done == 1 or done % step == 0 or done == total:
            elapsed = time.monotonic() - start
            left = elapsed * (total - done) / done if done < total else 0.0
            eta = f" (about {_duration(left)} left)" if done < total and done > 1 else ""
            print(f"{label} {done}/{total}{eta}", file=sys.stderr, flush=True)

    return update


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"

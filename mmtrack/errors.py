"""Exceptions owned by mmtrack and the exit codes the CLI maps them to.

Every failure a user can cause (a bad file, an infeasible plan, a full disk)
is raised as a subclass of :class:`MmtrackError`; third-party exceptions are
caught at the boundary of the module that wraps the library and re-raised as
one of these. The CLI prints ``error: <message>`` on stderr and exits with
:attr:`MmtrackError.exit_code`.

Exit codes
----------
0 ok · 1 internal error (a bug: please report) · 2 usage ·
3 bad input (plan, config, robot file) · 4 infeasible retiming ·
5 I/O failure · 6 solver failure · 130 interrupted (Ctrl-C) · 143 terminated
(SIGTERM); after 130 and 143 no output or temp file is left behind.
"""

from __future__ import annotations


class MmtrackError(Exception):
    """Base class of every error mmtrack reports to a user."""

    exit_code = 1


class UsageError(MmtrackError):
    """The command line itself is wrong (conflicting or missing options)."""

    exit_code = 2


class InputError(MmtrackError):
    """An input file or value is invalid (plan, config, robot description)."""

    exit_code = 3


class ConfigError(InputError):
    """A configuration file or ``--set`` override is invalid."""


class NotApplicable(ConfigError):
    """A scenario cannot be laid out on this plan (e.g. no stretch of its path leaves an
    obstacle clear of the robot where it starts, ends and holds the part)."""


class InfeasibleError(MmtrackError):
    """The path cannot be retimed within the limits."""

    exit_code = 4


class IOFailure(MmtrackError):
    """Reading or writing a file failed (missing, unreadable, disk full, not ours)."""

    exit_code = 5


class SolverError(MmtrackError):
    """A numerical solver failed in a way the caller cannot recover from."""

    exit_code = 6


EXIT_CODES: dict[int, str] = {
    0: "ok",
    1: "internal error (a bug)",
    2: "usage error",
    3: "bad input (plan, config or robot file)",
    4: "infeasible retiming",
    5: "I/O failure",
    6: "solver failure",
    130: "interrupted (Ctrl-C)",
    143: "terminated (SIGTERM)",
}

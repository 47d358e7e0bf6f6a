"""What the CLI shows a person on stderr: summaries, tables and the progress bar."""

from __future__ import annotations

import re
import unicodedata
from typing import TYPE_CHECKING, Any

from rich.console import Console
from rich.table import Table
from rich.text import Text

if TYPE_CHECKING:  # the CLI starts without the numerical stack
    from mmtrack.report.statistics import RunStatistics, ScenarioOutcome


def printable(text: str) -> str:
    """``text`` with every control character but newline and tab escaped (``\x1b``): a file
    name or a value from a file never sends a terminal escape sequence."""
    return "".join(
        c if c in "\n\t" or unicodedata.category(c) != "Cc" else c.encode("unicode_escape").decode()
        for c in text
    )


QUOTED_MAX = 60  # characters of a quoted value an error message shows


def shorten_quoted(message: str) -> str:
    """``message`` with every quoted value longer than :data:`QUOTED_MAX` characters cut
    (a 5000-character cell or ``--set`` value is named, not echoed)."""

    def cut(match: re.Match[str]) -> str:
        quote, value = match.group(1), match.group(2)
        return f"{quote}{value[: QUOTED_MAX - 3]}…{quote} ({len(value)} characters)"

    pattern = r"(['\"])([^'\"\n]{" + str(QUOTED_MAX + 1) + r",})\1"
    return re.sub(pattern, cut, message)


class PlainConsole(Console):
    """A console that never reads user text as markup, emoji codes or highlighting (a path
    ``exp[a]/p.csv`` prints as written) and escapes the control characters of every string
    and text it prints (:func:`printable`); styles are set with :class:`rich.text.Text`."""

    def print(self, *objects: Any, **options: Any) -> None:
        def clean(obj: Any) -> Any:
            if isinstance(obj, str):
                return printable(obj)
            if isinstance(obj, Text):
                return Text(printable(obj.plain), style=obj.style)
            return obj

        super().print(*(clean(o) for o in objects), **options)

    def wrapped(self, text: str) -> None:
        """``text`` wrapped at the console's width between words only, never inside a number
        or between a number and its unit (:func:`keep_numbers_whole`)."""
        self.print(keep_numbers_whole(text, self.width), soft_wrap=True)


def keep_numbers_whole(text: str, width: int, indent: str = "  ") -> str:
    """``text`` broken into lines of at most ``width`` columns (continuations indented) at
    spaces, but not after a word that ends in a digit: ``10.225 s``, ``106.6 %`` stay on one
    line. A word longer than a line is left to the terminal."""
    groups: list[str] = []
    for word in text.split(" "):
        if groups and groups[-1][-1:].isdigit():
            groups[-1] += " " + word
        else:
            groups.append(word)
    lines = [""]
    for group in groups:
        if lines[-1].strip() and len(lines[-1]) + 1 + len(group) > width:
            lines.append(indent + group)
        else:
            lines[-1] += (" " if lines[-1] else "") + group
    return "\n".join(lines)


OFF_TERMINAL_WIDTH = 10_000  # a pipe or a log: lines and tables at their full width


def plain_console(**options: Any) -> PlainConsole:
    """A :class:`PlainConsole`; off a terminal (a pipe, a log file) nothing is wrapped or
    cut at 80 columns: every line and table is written at its full width."""
    console = PlainConsole(markup=False, emoji=False, highlight=False, **options)
    if not console.is_terminal and "width" not in options:
        console.width = OFF_TERMINAL_WIDTH
    return console


stderr = plain_console(stderr=True)


def print_plan_summary(summary: dict[str, Any]) -> None:
    before = summary["duration_input_s"]
    stderr.wrapped(
        f"{summary['plan']}: {summary['rows']} rows on {summary['robot']}; "
        f"duration {'untimed' if before is None else f'{before:.2f} s'} → "
        f"{summary['duration_s']:.3f} s + {summary['settle_s']:.2f} s settling "
        f"(plain TOPP-RA {summary['duration_plain_s']:.3f} s, "
        f"+{summary['margin_overhead_pct']:.2f}% for the dense limit check"
        + (
            f" and the jerk limits (smoothed over {summary['jerk_window_s']:.2f} s)"
            if summary["jerk_window_s"]
            else ""
        )
        + f", {summary['solves']} solves)"
    )
    table = Table(title="peak limit usage (1 kHz check)", title_justify="left")
    table.add_column("limit")
    table.add_column("peak %", justify="right")
    usage = summary["peak_usage_check_pct"]
    for name in sorted(usage, key=lambda k: -usage[k]):
        table.add_row(name, f"{usage[name]:.1f}")
    stderr.print(table)
    from mmtrack.model.limits import is_jerk_limit  # lazily: --help needs no pinocchio

    jerk = {k: v for k, v in summary["peak_usage_pct"].items() if is_jerk_limit(k)}
    if jerk:
        shown = ", ".join(f"{k} {v:.0f} %" for k, v in sorted(jerk.items(), key=lambda i: -i[1]))
        stderr.wrapped(f"jerk over a control period (planning limits): {shown}")
    active = summary["active_limits"]
    if active:
        stderr.print("active limits (≥ 98 %):")
        for item in active[:20]:
            stderr.print(f"  {item['from_s']:7.2f} – {item['to_s']:7.2f} s  {item['limit']}")
        if len(active) > 20:
            stderr.print(f"  … {len(active) - 20} more intervals (see --json)")


def goal_line(stats: RunStatistics) -> str:
    """Whether the run reached its goal, the tail it took and the final errors."""
    g = stats.goal
    if g.reached is None:
        return "goal: not recorded (a file written before 0.3)"
    tail = f" after a {g.tail_s:.2f} s tail" if g.tail_s else ""
    verdict = f"reached{tail}" if g.reached else f"NOT reached ({g.reason})"
    return (
        f"goal {verdict}; final error EE {g.final_ee_pos_mm:.2f} mm, base "
        f"{g.final_base_pos_mm:.2f} mm, heading {g.final_heading_deg:.2f} deg"
    )


def print_run_summary(stats: RunStatistics) -> None:
    """The run statistics as a table and a few lines (user text escaped)."""
    table = Table(
        title=f"{stats.controller}: tracking over {stats.duration_s:.2f} s",
        title_justify="left",
    )
    for column in ("error", "RMS (all)", "max (all)", "RMS (grasp)", "max (grasp)"):
        table.add_column(column, justify="right" if column != "error" else "left")
    rows = (
        ("EE position [mm]", "ee_pos_rms_mm", "ee_pos_max_mm"),
        ("EE orientation [deg]", "ee_rot_rms_deg", "ee_rot_max_deg"),
        ("base position [mm]", "base_pos_rms_mm", "base_pos_max_mm"),
    )
    for label, rms, peak in rows:
        cells = [
            "n/a" if part is None else f"{getattr(part, key):.2f}"
            for part in (stats.errors, stats.grasp)
            for key in (rms, peak)
        ]
        table.add_row(label, *cells)
    stderr.print(table)
    s = stats.scenario
    if s.name != "nominal":
        grasp = "n/a" if s.grasp_error_max_mm is None else f"max {s.grasp_error_max_mm:.2f} mm"
        clearance = "n/a" if s.min_clearance_mm is None else f"{s.min_clearance_mm:.1f} mm"
        stop = (
            "none"
            if s.controlled_stop_s is None
            else f"at {s.controlled_stop_s:.2f} s ({s.controlled_stop_reason})"
        )
        stderr.wrapped(
            f"scenario {s.name} (seed {s.seed}): grasp to the true part {grasp}, success "
            f"{s.grasp_success}; min clearance {clearance}; collisions {s.collision_count}; "
            f"controlled stop {stop}{_replans(s)}"
        )
    stderr.wrapped(goal_line(stats))
    solver = stats.solver
    stderr.wrapped(
        f"controller time per step: median {solver.median_ms:.3f} ms, p95 {solver.p95_ms:.3f} ms, "
        f"max {solver.max_ms:.3f} ms; solver failures {solver.failures}; "
        f"real-time factor {stats.real_time_factor:.1f}"
    )
    rates = stats.command_rate_rms
    torque = max(v for n, v in rates.items() if n.startswith("torque:"))
    stderr.wrapped(
        f"command rate RMS: v̇ {rates['base_v_dot']:.2f} m/s³, ω̇ {rates['base_omega_dot']:.2f} "
        f"rad/s³, torques up to {torque:.1f} N m/s"
    )
    stderr.wrapped(_limits_line(stats))


def _limits_line(stats: RunStatistics) -> str:
    """The verdict on the hardware limits, and the plan's smoothness bounds apart."""

    def listed(names: list[str]) -> str:
        return ", ".join(f"{n} {stats.limits[n].peak_pct:.1f} %" for n in names)

    hardware = f"exceeded: {listed(stats.violations)}" if stats.violations else "none exceeded"
    planning = (
        f"; above the plan's smoothness bounds (joint accelerations and jerks the retimer "
        f"keeps; feedback on top of them, not a fault): {listed(stats.planning_exceeded)}"
        if stats.planning_exceeded
        else ""
    )
    return f"hardware limits (1 kHz check): {hardware}{planning}"


def _replans(s: ScenarioOutcome) -> str:
    """The replanner's part of the scenario line: its detours and why it gave up, if it did."""
    failed = [e for e in s.events if e["event"] == "replan_failed"]
    if not s.replans and not failed:
        return ""
    text = f"; replans {s.replans} ({s.time_lost_s:.2f} s lost"
    if s.replan_compute_max_ms is not None:
        text += f", compute up to {s.replan_compute_max_ms:.0f} ms"
    text += ")"
    return text + "".join(f"; no detour around {e['obstacle']!r}: {e['reason']}" for e in failed)

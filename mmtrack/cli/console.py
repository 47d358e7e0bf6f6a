"""What the CLI shows a person on stderr: summaries, tables and the progress bar."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from typing import Any

from rich.console import Console
from rich.markup import escape
from rich.table import Table

stderr = Console(stderr=True)


def print_plan_summary(summary: dict[str, Any]) -> None:
    before = summary["duration_input_s"]
    stderr.print(
        f"[bold]{summary['plan']}[/]: {summary['rows']} rows on {summary['robot']}; "
        f"duration {'untimed' if before is None else f'{before:.2f} s'} → "
        f"{summary['duration_s']:.3f} s (plain TOPP-RA {summary['duration_plain_s']:.3f} s, "
        f"+{summary['margin_overhead_pct']:.2f}% for the dense limit check, "
        f"{summary['solves']} solves)"
    )
    table = Table(title="peak limit usage (1 kHz check)", title_justify="left")
    table.add_column("limit")
    table.add_column("peak %", justify="right")
    usage = summary["peak_usage_check_pct"]
    for name in sorted(usage, key=lambda k: -usage[k]):
        table.add_row(name, f"{usage[name]:.1f}")
    stderr.print(table)
    active = summary["active_limits"]
    if active:
        stderr.print("active limits (≥ 98 %):")
        for item in active[:20]:
            stderr.print(f"  {item['from_s']:7.2f} – {item['to_s']:7.2f} s  {item['limit']}")
        if len(active) > 20:
            stderr.print(f"  … {len(active) - 20} more intervals (see --json)")


@contextlib.contextmanager
def progress(quiet: bool) -> Iterator[Callable[[int, int], None] | None]:
    """A rich progress bar on stderr (only on a terminal and without --quiet)."""
    if quiet or not stderr.is_terminal:
        yield None
        return
    from rich.progress import BarColumn, Progress, TimeRemainingColumn

    with Progress(
        "simulating",
        BarColumn(),
        "{task.completed}/{task.total}",
        TimeRemainingColumn(),
        console=stderr,
        transient=True,
    ) as bar:
        task = bar.add_task("simulate", total=None)

        def update(done: int, total: int) -> None:
            if done % 10 == 0 or done == total:
                bar.update(task, completed=done, total=total)

        yield update


def print_run_summary(summary: dict[str, Any]) -> None:
    errors = summary["errors"]
    table = Table(
        title=f"{summary['controller']}: tracking over {summary['duration_s']:.2f} s",
        title_justify="left",
    )
    for column in ("error", "RMS (all)", "max (all)", "RMS (grasp)", "max (grasp)"):
        table.add_column(column, justify="right" if column != "error" else "left")
    rows = (
        ("EE position [mm]", "ee_position", 1e3),
        ("EE orientation [deg]", "ee_orientation", 57.29577951308232),
        ("base position [mm]", "base_position", 1e3),
        ("base heading [deg]", "base_heading", 57.29577951308232),
    )
    for label, key, scale in rows:
        cells = [
            errors[part][key][stat] * scale for part in ("all", "grasp") for stat in ("rms", "max")
        ]
        table.add_row(escape(label), *(f"{c:.2f}" for c in cells))
    stderr.print(table)
    if summary.get("scenario", "nominal") != "nominal":
        part = summary["grasp_to_true_part"]
        clearance = summary["min_clearance_m"]
        stderr.print(
            f"scenario {summary['scenario']} (seed {summary['seed']}): grasp to the true part "
            f"max {1e3 * (part['max_m'] or 0):.2f} mm, success {part['success']}; min clearance "
            f"{'n/a' if clearance is None else f'{clearance:.3f} m'}; collisions {summary['collision_count']}",
            soft_wrap=True,
        )
    ms = summary["controller_ms"]
    stderr.print(
        f"controller time per step: median {ms['median']:.3f} ms, p95 {ms['p95']:.3f} ms, "
        f"max {ms['max']:.3f} ms; QP failures {summary['qp_failures']}; limits over 100 %: "
        f"{summary['violations']['count_over_100pct']}; real-time factor {summary['real_time_factor']:.1f}",
        soft_wrap=True,
    )

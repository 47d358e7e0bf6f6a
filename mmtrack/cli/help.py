"""How the commands describe themselves: conventional help, choices, examples, completion.

Help follows the convention of POSIX tools: ``Usage: mmtrack plan [OPTIONS] PLAN_FILE``,
options with a metavar saying what they take (``--set KEY=VALUE``, ``--robot NAME|FILE``,
``--format [png|svg|pdf]``), no type tags; every command ends with examples. Options
naming a shipped config (``--controller``, ``--scenario``, ``--robot``) accept a shipped
name or an existing YAML file: anything else is a usage error (exit 2) listing the shipped
names, and the shell completes them (``mmtrack --install-completion``).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TypeAlias

import typer
from typer.core import TyperArgument, TyperCommand, TyperOption

from mmtrack.choices import (
    COMPARE_FORMATS,
    EXPORT_FORMATS,
    EXPORT_WHAT,
    FIGURE_FORMATS,
    GENERATOR_SHAPES,
    PLAN_FORMATS,
    PROGRESS_MODES,
)
from mmtrack.configs import shipped

if TYPE_CHECKING:  # what the values are; typer reads the choices below
    Shape: TypeAlias = str
    PlanFormat: TypeAlias = str
    ExportWhat: TypeAlias = str
    ExportFormat: TypeAlias = str
    CompareFormat: TypeAlias = str
    FigureFormat: TypeAlias = str
    ProgressMode: TypeAlias = str
else:  # choices typer checks (a usage error, exit 2, lists them) and completes
    Shape = Literal[GENERATOR_SHAPES]
    PlanFormat = Literal[PLAN_FORMATS]
    ExportWhat = Literal[EXPORT_WHAT]
    ExportFormat = Literal[EXPORT_FORMATS]
    CompareFormat = Literal[COMPARE_FORMATS]
    FigureFormat = Literal[FIGURE_FORMATS]
    ProgressMode = Literal[PROGRESS_MODES]

METAVARS = {
    "output": "FILE",
    "config": "FILE",
    "plot": "FILE",
    "robot": "NAME|FILE",
    "controller": "NAME|FILE",
    "scenario": "NAME|FILE",
    "set_": "KEY=VALUE",
    "topic": "TOPIC",
    "rate": "HZ",
    "dpi": "DPI",
    "jobs": "N",
    "seed": "N",
    "seeds": "START:STOP",
    "scheduler": "ADDRESS",
    "initial_offset": "DX,DY,DTHETA",
}
"""What each option takes, by parameter name (choices show their values)."""
TYPE_NAMES = {"str": "TEXT", "int": "INTEGER", "float": "FLOAT", "path": "PATH"}


class Command(TyperCommand):
    """A typer command whose help has conventional metavars instead of type tags."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        for param in self.params:
            if isinstance(param, TyperArgument):
                param.metavar = (param.name or "").upper()
            elif isinstance(param, TyperOption) and not param.is_flag and param.metavar is None:
                described = param.type_descriptor
                if described.is_choice:
                    choices = described.choices or ()
                    param.metavar = "[" + "|".join(str(c) for c in choices) + "]"
                else:
                    bare = param.bare_type()
                    param.metavar = METAVARS.get(param.name or "", TYPE_NAMES.get(bare, bare))

    def collect_usage_pieces(self, ctx: Any) -> list[str]:
        pieces = [self.options_metavar] if self.options_metavar else []
        for param in self.get_params(ctx):
            if isinstance(param, TyperArgument):
                name = f"{param.metavar}..." if param.nargs != 1 else str(param.metavar)
                pieces.append(name if param.required else f"[{name}]")
        return pieces

    def format_options(self, ctx: Any, formatter: Any) -> None:
        arguments: list[tuple[str, str]] = []
        options: list[tuple[str, str]] = []
        for param in self.get_params(ctx):
            record = param.get_help_record(ctx)
            if record is None:
                continue
            if isinstance(param, TyperArgument):
                arguments.append((str(param.metavar), record[1]))
            else:
                options.append(record)
        for title, rows in (("Arguments", arguments), ("Options", options)):
            if rows:
                with formatter.section(title):
                    formatter.write_dl(rows)


def examples(*lines: str) -> str:
    """An epilog of example command lines, printed as written."""
    return "Examples:\n\n\b\n" + "\n".join(f"  {line}" for line in lines)


EXAMPLES = {
    "plan": examples(
        "mmtrack plan trajectories/straight_pass.yaml -o straight.ref.h5",
        "mmtrack plan trajectories/curved_pass.yaml --robot my_robot.yaml --set retime.headroom=0.05",
        "mmtrack plan examples/bags/straight_pass_display --topic /display_planned_path -o ref.h5",
    ),
    "simulate": examples(
        "mmtrack simulate straight.ref.h5 -o run.h5",
        "mmtrack simulate trajectories/pick_and_place.yaml --scenario obstacle_path -o run.h5",
        "mmtrack simulate ref.h5 --controller ltv_mpc_precise --scenario payload --seed 3 --json",
        "mmtrack plan plan.yaml -o - -q | mmtrack simulate - -o run.h5",
    ),
    "export": examples(
        "mmtrack export run.h5 --what summary | jq -e '.scenario.collision_count == 0'",
        "mmtrack export run.h5 --what commands --rate 500 -o commands.csv",
        "mmtrack export run.h5 --format rosbag2 -o run_bag",
        "mmtrack export run.h5 -o run.rrd",
    ),
    "compare": examples(
        "mmtrack compare runs/*.h5",
        "mmtrack compare a.h5 b.h5 --format csv > compare.csv",
    ),
    "report": examples(
        "mmtrack report run.h5 -o plots",
        "mmtrack report run.h5 -o figures --format pdf --force",
    ),
    "generate": examples(
        "mmtrack generate --shape curved -o curved.yaml",
        "mmtrack generate --shape pick_place --set rows=400 -o - | mmtrack plan - -o ref.h5",
    ),
    "sweep": examples(
        "mmtrack sweep trajectories/*.yaml --scenario realistic --seeds 0:1000 -o realistic.parquet",
        "mmtrack sweep configs/sweeps/shipped_plans.yaml --scheduler local",
        "mmtrack sweep plan.yaml --controller ltv_mpc,classical --set mpc.horizon=20,40",
    ),
    "sweep-report": examples(
        "mmtrack sweep-report realistic.parquet",
        "mmtrack sweep-report realistic.parquet --json --plot success.png",
    ),
}
"""An epilog of examples per command (each is tested to parse)."""


def shipped_or_file(kind: str) -> dict[str, Any]:
    """``typer.Option`` arguments for an option naming a shipped ``kind`` config
    (``controllers``, ``scenarios``, ``robots``) or a YAML file: checked, and completed."""
    names = shipped(kind)

    def check(value: Any) -> Any:
        for item in value if isinstance(value, list) else [value]:
            if item is not None and item not in names and not Path(item).is_file():
                raise typer.BadParameter(
                    f"{item!r} is neither a shipped {kind[:-1]} ({', '.join(names)}) "
                    "nor a YAML file"
                )
        return value

    def complete(incomplete: str) -> list[str]:
        return [name for name in names if name.startswith(incomplete)]

    return {"callback": check, "autocompletion": complete}

"""``docs/cli.md``, generated from the CLI's own commands, arguments, options and help.

    python -m mmtrack.cli.reference > docs/cli.md

A test fails when the committed file is stale.
"""

from __future__ import annotations

from typing import Any

import typer
import typer.core

from mmtrack.cli.app import app


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _parameter(param: Any, ctx: typer.Context) -> str:
    names = ", ".join(f"`{n}`" for n in (*param.opts, *param.secondary_opts))
    kind = "flag" if getattr(param, "is_flag", False) else str(param.metavar)
    default = param.default if not callable(param.default) else None
    hidden = default in (None, False, (), "") or param.required
    shown = "" if hidden else f"`{default}`"
    text = getattr(param, "help", None) or ""
    required = "yes" if param.required else ""
    return f"| {names} | {_cell(kind)} | {required} | {_cell(shown)} | {_cell(text)} |"


def markdown() -> str:
    """The reference of every command, in the order ``mmtrack --help`` lists them."""
    group = typer.main.get_command(app)
    assert isinstance(group, typer.core.TyperGroup)
    ctx = typer.Context(group, info_name="mmtrack")
    lines = [
        "# Command-line reference",
        "",
        "Generated from the CLI itself (`python -m mmtrack.cli.reference > docs/cli.md`);",
        "`mmtrack COMMAND --help` prints the same.",
        "",
        (group.help or "").strip(),
        "",
    ]
    for name in group.list_commands(ctx):
        command = group.get_command(ctx, name)
        assert command is not None
        sub = typer.Context(command, info_name=name, parent=ctx)
        usage = " ".join(command.collect_usage_pieces(sub))
        lines += [f"## `mmtrack {name}`", "", (command.help or "").strip(), ""]
        lines += ["```", f"mmtrack {name} {usage}", "```", ""]
        if command.epilog:  # the examples, as -h prints them
            examples = command.epilog.replace("\b\n", "").split("\n\n", 1)[1]
            lines += [
                "Examples:",
                "",
                "```bash",
                *(x.strip() for x in examples.splitlines()),
                "```",
                "",
            ]
        params = [p for p in command.params if p.name != "help"]
        if params:
            lines += [
                "| parameter | takes | required | default | meaning |",
                "|---|---|---|---|---|",
            ]
            lines += [_parameter(p, sub) for p in params]
            lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown(), end="")

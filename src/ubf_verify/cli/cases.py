"""``ubf-verify cases``: list the built-in cases; ``cases show NAME`` prints one."""

from __future__ import annotations

from typing import Annotated

import typer

from ..case import case_text, list_cases
from .common import user_errors

app = typer.Typer(
    help="List the built-in cases, or print one (`cases show NAME`) to copy and edit.",
    invoke_without_command=True,
    no_args_is_help=False,
    rich_markup_mode="markdown",
    add_completion=False,
)


@app.callback()
def cases(ctx: typer.Context) -> None:
    """List the built-in cases with a one-line description."""
    if ctx.invoked_subcommand is None:
        rows = list_cases()
        width = max(len(name) for name, _ in rows)
        for name, description in rows:
            typer.echo(f"{name:<{width}}  {description}")


@app.command("show")
def show(
    name: Annotated[str, typer.Argument(help="Built-in case name (see `ubf-verify cases`).")],
) -> None:
    """Print a built-in case as TOML, ready to copy into a file and edit."""
    with user_errors():
        typer.echo(case_text(name), nl=False)

"""``ubf-verify methods``: list the built-in controllers; ``methods show NAME`` prints one."""

from __future__ import annotations

from typing import Annotated

import typer

from .common import user_errors

app = typer.Typer(
    help="List the built-in controllers (method ids), or print one (`methods show NAME`) as a "
    "method file to copy and edit.",
    invoke_without_command=True,
    no_args_is_help=False,
    rich_markup_mode="markdown",
    add_completion=False,
)


@app.callback()
def methods(ctx: typer.Context) -> None:
    """List the built-in controllers and every controller x observer id."""
    if ctx.invoked_subcommand is None:
        from ..methods.registry import list_methods, method_ids

        rows = list_methods()
        width = max(len(name) for name, _ in rows)
        for name, description in rows:
            typer.echo(f"{name:<{width}}  {description}")
        typer.echo("ids: " + ", ".join(method_ids()) + " (or a method file, .toml)")


@app.command("show")
def show(
    name: Annotated[str, typer.Argument(help="Built-in controller (see `ubf-verify methods`).")],
) -> None:
    """Print a built-in controller as a method file, ready to copy and edit."""
    with user_errors():
        from ..methods.files import method_file_text

        typer.echo(method_file_text(name), nl=False)

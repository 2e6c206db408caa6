"""``ubf-verify methods``: list the built-in controllers; ``methods show NAME`` prints one."""

from __future__ import annotations

from typing import Annotated

import typer

from .common import echo_rows, listing_app, user_errors

app = listing_app(
    "List the built-in controllers (method ids), or print one (`methods show NAME`) as a "
    "method file to copy and edit."
)


@app.callback()
def methods(ctx: typer.Context) -> None:
    """List the built-in controllers and every controller x observer id."""
    if ctx.invoked_subcommand is None:
        from ..methods.registry import list_methods, method_ids

        echo_rows(list_methods())
        typer.echo("ids: " + ", ".join(method_ids()) + " (or a method file, .toml)")


@app.command("show")
def show(
    name: Annotated[
        str,
        typer.Argument(
            help="Built-in controller (see `ubf-verify methods`); with --generated also a "
            "method id or a method file (.toml)."
        ),
    ],
    generated: Annotated[
        bool,
        typer.Option(
            "--generated",
            help="Print the generated Python/numba module that runs this controller's closed "
            "loop (the case's signal jets, the barrier's terms, the loop's rhs, events and "
            "metrics), as the compiled backends import it; the file it lives in on stderr.",
        ),
    ] = False,
    case: Annotated[
        str | None,
        typer.Option(help="With --generated: built-in case name or case TOML file [paper]."),
    ] = None,
) -> None:
    """Print a built-in controller as a method file, ready to copy and edit; or, with
    --generated, the source that runs it."""
    with user_errors():
        if not generated:
            if case is not None:
                from ..errors import UserInputError

                raise UserInputError("--case: only with --generated (the case whose loop to print)")
            from ..methods.files import method_file_text

            typer.echo(method_file_text(name), nl=False)
            return
        from ..case import load_case
        from ..methods.registry import resolve_method
        from ..simulation.compiled import loop_module_source

        choice = resolve_method(name)
        loaded = load_case(case if case is not None else "paper")
        source, path = loop_module_source(loaded, choice.method)
        typer.echo(f"# {path}", err=True)
        typer.echo(source, nl=False)

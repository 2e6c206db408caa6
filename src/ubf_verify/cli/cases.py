"""``ubf-verify cases``: list the built-in cases; ``cases show NAME`` prints one."""

from __future__ import annotations

import typer

from ..case import case_text, list_cases
from .common import add_show_command, echo_rows, listing_app

app = listing_app("List the built-in cases, or print one (`cases show NAME`) to copy and edit.")


@app.callback()
def cases(ctx: typer.Context) -> None:
    """List the built-in cases with a one-line description."""
    if ctx.invoked_subcommand is None:
        echo_rows(list_cases())


add_show_command(
    app,
    case_text,
    help="Print a built-in case as TOML, ready to copy into a file and edit.",
    name_help="Built-in case name (see `ubf-verify cases`).",
)

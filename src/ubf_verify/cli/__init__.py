"""The ``ubf-verify`` command line: one module per command, each a thin layer over the library."""

from __future__ import annotations

import typer

from . import bench, campaign, cases, check, compare, methods, reproduce, simulate

app = typer.Typer(
    name="ubf-verify",
    help=(
        "Check, reproduce and compare barrier-Lyapunov-function controllers for marine "
        "vessels (Zhang, Zhang, Zhang 2024, J. Mar. Sci. Eng. 12:1545)."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.command("reproduce")(reproduce.reproduce)
app.command("simulate")(simulate.simulate)
app.command("bench")(bench.bench)
app.add_typer(cases.app, name="cases")
app.add_typer(methods.app, name="methods")
app.command("compare")(compare.compare)
app.command("check")(check.check)
campaign.app.command("run")(campaign.run)
app.add_typer(campaign.app, name="campaign")


def main() -> None:
    """Console-script entry point."""
    app()

"""The ``ubf-verify`` command line: one module per command, each a thin layer over the library.

A command's module (and with it the library: python-control, SciPy, sympy) is imported only
when that command runs or shows its own help, so ``ubf-verify --help`` and ``--version``
answer at once. Help texts are rendered as Markdown, so units in brackets (``[s]``, ``[m]``)
show as written.
"""

from __future__ import annotations

import importlib
from typing import Annotated, Any

import click
import typer
from typer.core import TyperGroup

from .errors import OneLineErrors
from .help import install as _install_help_layout

_install_help_layout()

__all__ = ["COMMANDS", "MARKUP", "app", "main"]

#: How Typer renders help texts: Markdown keeps ``[s]`` literal (Rich markup would eat it).
MARKUP = "markdown"

#: Command name -> (module in this package, attribute, one-line help for the command list).
#: The one-line help is the first line of the command's own help (a test keeps them equal).
COMMANDS: dict[str, tuple[str, str, str]] = {
    "reproduce": ("reproduce", "reproduce",
                  "Reproduce the paper's simulation (PBF vs TBF) with its five figures."),
    "simulate": ("simulate", "simulate",
                 "Simulate one case with one controller and report its metrics."),
    "check": ("check", "check",
              "Check the paper's claims (Theorems 1-2, Remarks 2-3, Eqs. (15), (22), (35))."),
    "compare": ("compare", "compare", "Compare universal and traditional barriers, with and "
                "without observer, across cases."),
    "cases": ("cases", "app",
              "List the built-in cases, or print one (`cases show NAME`) to copy and edit."),
    "methods": ("methods", "app", "List the built-in controllers (method ids), or print one "
                "(`methods show NAME`) as a method file to copy and edit."),
    "bench": ("bench", "bench",
              "Time the interconnected, fast and batched simulators against a SciPy baseline."),
    "campaign": ("campaign", "app", "Robustness campaigns: Monte Carlo certificates and "
                 "falsification (`campaign run`)."),
    "certify": ("certify", "certify",
                "Certify Theorem 2 (32) for the implemented loop, with optimised constants."),
}  # fmt: skip


def load_command(name: str) -> click.Command:
    """Import the module of command ``name`` and build its click command."""
    module_name, attribute, _ = COMMANDS[name]
    module = importlib.import_module(f"{__name__}.{module_name}")
    obj = getattr(module, attribute)
    if name == "campaign" and not any(c.name == "run" for c in obj.registered_commands):
        obj.command("run")(module.run)  # the module keeps `run` a plain function
    if not isinstance(obj, typer.Typer):
        single = typer.Typer(rich_markup_mode=MARKUP, add_completion=False,
                             pretty_exceptions_enable=False)  # fmt: skip
        single.command(name)(obj)
        obj = single
    command = typer.main.get_command(obj)
    command.name = name
    return command


class _LazyGroup(TyperGroup):
    """A group that lists its commands from :data:`COMMANDS` and imports one only to run it."""

    _listing = False

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in COMMANDS:
            return None
        if self._listing:  # the group's own help: name and one line, nothing imported
            short = COMMANDS[cmd_name][2]
            return click.Command(cmd_name, help=short, short_help=short)
        return load_command(cmd_name)

    def format_help(self, ctx: click.Context, formatter: click.HelpFormatter) -> Any:
        self._listing = True
        try:
            return super().format_help(ctx, formatter)
        finally:
            self._listing = False


class _CommandLine(OneLineErrors, _LazyGroup):
    """The top-level group: lazy commands, and every usage error as one line."""


app = typer.Typer(
    name="ubf-verify",
    cls=_CommandLine,
    help=(
        "Check, reproduce and compare barrier-Lyapunov-function controllers for marine "
        "vessels (Zhang, Zhang, Zhang 2024, J. Mar. Sci. Eng. 12:1545)."
    ),
    no_args_is_help=True,
    add_completion=True,  # --install-completion / --show-completion (bash, zsh, fish, pwsh)
    pretty_exceptions_enable=False,
    rich_markup_mode=MARKUP,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _print_version(value: bool) -> None:
    if value:
        from .._version import __version__

        typer.echo(f"ubf-verify {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", help="Print the version and exit.", is_eager=True,
                     callback=_print_version),
    ] = False,
) -> None:
    """Options of the command line itself (the help text is the app's)."""


def main() -> None:
    """Console-script entry point (also ``python -m ubf_verify``).

    The program is named ``ubf-verify`` whichever way it was started, so usage lines and the
    shell completion (``--install-completion``, ``--show-completion``; variable
    ``_UBF_VERIFY_COMPLETE``) name the installed command.
    """
    app(prog_name="ubf-verify")

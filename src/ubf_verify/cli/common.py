"""Shared pieces of the commands: option types and the handling of user errors.

Annotations are evaluated where they stand (no ``from __future__ import annotations``):
:func:`add_show_command` builds its argument's type from the caller's help text.
"""

import contextlib
import sys
from collections.abc import Callable, Iterator, Sequence
from enum import StrEnum
from typing import Annotated

import typer

from ..errors import UserInputError
from ..simulation.settings import BACKEND_DESCRIPTIONS

__all__ = [
    "BackendName",
    "TimeLimitOption",
    "add_show_command",
    "echo_rows",
    "fail",
    "listing_app",
    "user_errors",
]

#: ``--time-limit`` of the commands that simulate: wall-clock seconds for the whole command.
TimeLimitOption = Annotated[
    float,
    typer.Option(
        "--time-limit",
        help="Wall-clock limit of the command \\[s]; a run still going then ends with exit 2.",
    ),
]


#: Simulation backends selectable from the command line
#: (:data:`ubf_verify.simulation.settings.BACKEND_DESCRIPTIONS`).
BackendName = StrEnum("BackendName", {name: name for name in BACKEND_DESCRIPTIONS})


def listing_app(help: str) -> typer.Typer:
    """The app of a listing command: without a subcommand it lists (its callback), ``show
    NAME`` prints one entry."""
    return typer.Typer(
        help=help,
        invoke_without_command=True,
        no_args_is_help=False,
        rich_markup_mode="markdown",
        add_completion=False,
    )


def add_show_command(
    app: typer.Typer, text: Callable[[str], str], *, help: str, name_help: str
) -> None:
    """Register ``show NAME`` on ``app``: print the built-in file ``text(NAME)`` as shipped.

    Parameters
    ----------
    app : typer.Typer
        The command group.
    text : callable
        ``text(name)``: the built-in's TOML text; a :class:`UserInputError` for an unknown
        name (reported in one line, exit code 2).
    help : str
        Help of the command.
    name_help : str
        Help of its ``NAME`` argument.
    """

    def show(name: Annotated[str, typer.Argument(help=name_help)]) -> None:
        with user_errors():
            typer.echo(text(name), nl=False)

    app.command("show", help=help)(show)


def echo_rows(rows: Sequence[tuple[str, str]]) -> None:
    """Print ``name  description`` rows, the descriptions aligned in one column."""
    width = max(len(name) for name, _ in rows)
    for name, description in rows:
        typer.echo(f"{name:<{width}}  {description}")


def fail(message: str, code: int = 2) -> typer.Exit:
    """Print ``error: message`` on stderr and return the exit to raise."""
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code)


@contextlib.contextmanager
def user_errors(time_limit: float | None = None) -> Iterator[None]:
    """Turn a user's mistake into one line on stderr and exit code 2 (no traceback).

    A run limit (steps, step size, ``time_limit`` seconds of wall clock for every run and
    every barrier derivation inside the block) is reported the same way; a refused write ends
    with exit code 1. A kernel that numba cannot compile is reported in one line too (the
    barrier checks before code generation are meant to make that unreachable).
    """
    from ..methods.budget import command_deadline
    from ..simulation.events import time_limit as deadline

    try:
        with deadline(time_limit), command_deadline(time_limit):
            yield
    except UserInputError as exc:
        raise fail(str(exc)) from None
    except Exception as exc:
        if type(exc).__module__.startswith("numba"):
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[-1][:200]
            raise fail(
                f"the compiled backend could not compile this barrier's kernels ({first}); "
                f"use --backend reference"
            ) from None
        raise
    except FileNotFoundError as exc:
        raise fail(f"no such file or folder: {exc.filename}") from None
    except OSError as exc:
        # Writing an output the system refuses (permissions, a full disk, ...).
        where = f" ({exc.filename})" if exc.filename else ""
        raise fail(f"cannot write output{where}: {exc.strerror or exc}", code=1) from None
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)

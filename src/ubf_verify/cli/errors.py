"""One-line errors for the whole command line: bad options, closed or full outputs.

Click prints a usage panel for a bad option value; the commands promise one line on stderr
and exit code 2 instead. A write to standard output that the system refuses (``> /dev/full``,
a closed pipe) ends with one line and exit code 1, not a traceback.
"""

from __future__ import annotations

import os
import sys
from typing import Any

import typer
from typer._click.exceptions import ClickException, NoArgsIsHelpError
from typer.core import TyperGroup

__all__ = ["OneLineErrors", "WRITE_FAILED"]

#: Exit code of a run whose output could not be written.
WRITE_FAILED = 1


def _one_line(text: str) -> str:
    return " ".join(text.split()).replace("Value error, ", "")


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush cannot fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


class OneLineErrors(TyperGroup):
    """The top-level group: every usage error is one ``error: ...`` line, exit code 2."""

    def main(self, args: Any = None, prog_name: str | None = None, complete_var: str | None = None,
             standalone_mode: bool = True, **extra: Any) -> Any:  # fmt: skip
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except NoArgsIsHelpError as exc:
            typer.echo(exc.ctx.get_help() if exc.ctx else exc.format_message())
            sys.exit(exc.exit_code)
        except ClickException as exc:
            command = f"{exc.ctx.command_path}: " if getattr(exc, "ctx", None) else ""
            typer.echo(f"error: {command}{_one_line(exc.format_message())}", err=True)
            sys.exit(exc.exit_code)
        except typer.Abort:
            typer.echo("interrupted", err=True)
            sys.exit(130)
        except OSError as exc:
            _silence_stdout()
            where = f" ({exc.filename})" if exc.filename else " (standard output)"
            typer.echo(f"error: cannot write output{where}: {exc.strerror or exc}", err=True)
            sys.exit(WRITE_FAILED)
        sys.exit(code if isinstance(code, int) else 0)

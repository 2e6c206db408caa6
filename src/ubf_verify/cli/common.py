"""Shared pieces of the commands: option types and the handling of user errors."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from enum import StrEnum

import typer

from ..errors import UserInputError
from ..simulation.settings import BACKENDS

__all__ = ["BackendName", "user_errors", "fail"]


#: Simulation backends selectable from the command line (:data:`ubf_verify.simulation.BACKENDS`).
BackendName = StrEnum("BackendName", {name: name for name in BACKENDS})


def fail(message: str, code: int = 2) -> typer.Exit:
    """Print ``error: message`` on stderr and return the exit to raise."""
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code)


@contextlib.contextmanager
def user_errors() -> Iterator[None]:
    """Turn a user's mistake into one line on stderr and exit code 2 (no traceback)."""
    try:
        yield
    except UserInputError as exc:
        raise fail(str(exc)) from None
    except FileNotFoundError as exc:
        raise fail(f"no such file or folder: {exc.filename}") from None
    except OSError as exc:
        # Writing an output the system refuses (permissions, a full disk, ...).
        where = f" ({exc.filename})" if exc.filename else ""
        raise fail(f"cannot write output{where}: {exc.strerror or exc}") from None
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        sys.exit(130)

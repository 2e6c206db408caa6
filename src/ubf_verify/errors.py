"""Errors that describe a user's mistake rather than a defect of the toolkit.

The command-line interface prints these as one line and exits with code 2;
anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = ["UserInputError", "SettingsError", "InputFileError", "suggest", "shown_source"]


def shown_source(source: str, what: str) -> str:
    """An origin label as a message shows it: ``built-in:paper`` -> ``built-in case paper``.

    ``what`` names the kind of file (``case``, ``campaign``); a path or any other label is
    returned unchanged. The labels themselves (``Case.source``, recorded in outputs) keep
    the ``built-in:`` form.
    """
    if source.startswith("built-in:"):
        return f"built-in {what} {source.removeprefix('built-in:')}"
    return source


def suggest(key: object, valid: Iterable[object]) -> str:
    """``" (did you mean 'x'?)"`` for the closest of ``valid`` to ``key``, else ``""``.

    A key that differs only in case (``v`` for ``V``) is matched first; otherwise the
    closest spelling (:func:`difflib.get_close_matches`, cutoff 0.6, case-insensitive).
    The one helper behind every "did you mean" of cases, methods, campaigns and options.
    """
    text = str(key)
    names = [str(v) for v in valid]
    if text in names:
        return ""
    for name in names:
        if name.lower() == text.lower():
            return f" (did you mean {name!r}?)"
    lowered = {name.lower(): name for name in names}
    match = difflib.get_close_matches(text.lower(), list(lowered), n=1, cutoff=0.6)
    return f" (did you mean {lowered[match[0]]!r}?)" if match else ""


class UserInputError(ValueError):
    """Bad input from a user: a case file, an expression, an option value."""


class SettingsError(UserInputError):
    """An invalid simulation or check setting (horizon, tolerance, solver, ...)."""


class InputFileError(UserInputError):
    """An invalid input file: one line ``file: dotted.key: reason``.

    The base of the errors of case, method and campaign files (read through
    :class:`ubf_verify.tables.Reader`).

    Attributes
    ----------
    source : str
        The file, ``"built-in:NAME"`` or another origin label (empty when a command-line
        option is named instead).
    key : str
        Dotted key of the offending entry (``"constraints.lower[1]"``, ``"methods[0]"``,
        an option such as ``"--budget"``); empty when the problem concerns the whole file.
    reason : str
        What is wrong.
    """

    #: The kind of file, as :func:`shown_source` names a built-in one (``built-in case x``).
    what = "file"

    def __init__(self, source: str, key: str, reason: str) -> None:
        self.source, self.key, self.reason = source, key, reason
        shown = shown_source(source, self.what)
        super().__init__(": ".join(part for part in (shown, key, reason) if part))

"""Errors that describe a user's mistake rather than a defect of the toolkit.

The command-line interface prints these as one line and exits with code 2;
anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

__all__ = ["UserInputError", "SettingsError"]


class UserInputError(ValueError):
    """Bad input from a user: a case file, an expression, an option value."""


class SettingsError(UserInputError):
    """An invalid simulation or check setting (horizon, tolerance, solver, ...)."""

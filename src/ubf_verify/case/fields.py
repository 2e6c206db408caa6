"""Shared pieces of case handling: the error type, checks of single values, field equality."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import UserInputError, shown_source, suggest

__all__ = [
    "CaseError", "DISTURBANCE_AXES", "OLD_DISTURBANCE_AXES", "source_context", "real", "vector",
    "kind", "suggest", "shown", "equal_fields",
]  # fmt: skip

_SHOWN_CHARS = 60

#: Keys of the ``[disturbance]`` components: body-frame surge, sway, yaw [N, N, N m] (the
#: ``d_u``, ``d_v``, ``d_r`` of the signals).
DISTURBANCE_AXES: tuple[str, ...] = ("u", "v", "r")
#: The older spelling of those keys, still read (``x, y, psi``).
OLD_DISTURBANCE_AXES: tuple[str, ...] = ("x", "y", "psi")


class CaseError(UserInputError):
    """A case is invalid.

    Attributes
    ----------
    source : str
        The case file, ``"built-in:NAME"`` or another origin label.
    key : str
        Dotted key of the offending entry (e.g. ``"constraints.lower[1]"``); empty when
        the problem concerns the whole file.
    reason : str
        What is wrong.
    """

    def __init__(self, source: str, key: str, reason: str) -> None:
        self.source = source
        self.key = key
        self.reason = reason
        shown = shown_source(source, "case")
        super().__init__(": ".join(part for part in (shown, key, reason) if part))


@contextmanager
def source_context(source: str) -> Iterator[None]:
    """Re-raise :class:`CaseError` from nested constructors with ``source``."""
    try:
        yield
    except CaseError as exc:
        if exc.source == source:
            raise
        raise CaseError(source, exc.key, exc.reason) from None


def real(value: Any, source: str, key: str) -> float:
    """A finite real number (ints accepted, bools and strings rejected)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise CaseError(source, key, f"expected a number, got {kind(value)} {shown(value)}")
    if isinstance(value, complex | np.complexfloating):
        raise CaseError(source, key, f"expected a real number, got {value!r}")
    try:
        number = float(value)
    except OverflowError:
        raise CaseError(
            source, key, f"number {shown(value)} is beyond the range of a double (1.8e308)"
        ) from None
    if not math.isfinite(number):
        raise CaseError(source, key, f"must be finite, got {value!r}")
    return number


def vector(value: Any, source: str, key: str) -> NDArray[np.float64]:
    """Three finite real numbers as a read-only array."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise CaseError(
            source, key, f"expected a list of 3 numbers, got {kind(value)} {shown(value)}"
        )
    if len(value) != 3:
        raise CaseError(source, key, f"expected exactly 3 entries (x, y, psi), got {len(value)}")
    array = np.array([real(v, source, f"{key}[{i}]") for i, v in enumerate(value)])
    array.setflags(write=False)
    return array


def kind(value: Any) -> str:
    """TOML-flavoured name of a value's type, for messages."""
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, str):
        return "string"
    if isinstance(value, Mapping):
        return "table"
    if isinstance(value, (list, tuple)):
        return "array"
    if isinstance(value, (int, float)):
        return "number"
    return type(value).__name__


def shown(value: Any) -> str:
    """``repr(value)`` cut to a readable length for messages."""
    try:
        text = repr(value)
    except ValueError:  # an integer beyond sys.get_int_max_str_digits()
        return f"<integer of {value.bit_length()} bits>"
    return text if len(text) <= _SHOWN_CHARS else text[: _SHOWN_CHARS - 3] + "..."


def equal_fields(a: Any, b: Any, skip: tuple[str, ...] = ()) -> bool:
    """Whether the dataclass instances ``a`` and ``b`` hold equal values in every compared
    field not named in ``skip``, in field order (arrays element by element)."""
    for f in dataclasses.fields(a):
        if not f.compare or f.name in skip:
            continue
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            if not np.array_equal(x, y):
                return False
        elif x != y:
            return False
    return True

"""Shared pieces of case handling: the error type, checks of single values, field equality.

The checks are those of every input file (:class:`ubf_verify.tables.Reader`), raising
:class:`CaseError`; the model's constructors use them directly.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InputFileError, suggest
from ..tables import Reader, kind, shown

__all__ = [
    "CaseError", "DISTURBANCE_AXES", "OLD_DISTURBANCE_AXES", "real", "vector",
    "read_only_vector", "kind", "suggest", "shown", "equal_fields",
]  # fmt: skip

#: Keys of the ``[disturbance]`` components: body-frame surge, sway, yaw [N, N, N m] (the
#: ``d_u``, ``d_v``, ``d_r`` of the signals).
DISTURBANCE_AXES: tuple[str, ...] = ("u", "v", "r")
#: The older spelling of those keys, still read (``x, y, psi``).
OLD_DISTURBANCE_AXES: tuple[str, ...] = ("x", "y", "psi")


class CaseError(InputFileError):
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

    what = "case"


def real(value: Any, source: str, key: str) -> float:
    """A finite real number (ints accepted, bools and strings rejected)."""
    return Reader(source, CaseError).real(value, key)


def read_only_vector(reader: Reader, value: Any, key: str) -> NDArray[np.float64]:
    """Three finite real numbers as a read-only array (a converter of the case's tables)."""
    array = np.array(reader.vector(value, key, positive=False), dtype=float)
    array.setflags(write=False)
    return array


def vector(value: Any, source: str, key: str) -> NDArray[np.float64]:
    """Three finite real numbers as a read-only array."""
    return read_only_vector(Reader(source, CaseError), value, key)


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

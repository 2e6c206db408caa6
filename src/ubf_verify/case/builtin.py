"""The built-in cases and :func:`load_case`, which resolves a name, a file or a Case.

The built-in cases (paper Section 6 and the Remark 6 matrix of Section 7) are TOML files
in the package ``ubf_verify.cases``, read with the same reader as any case file.
"""

from __future__ import annotations

import functools
import importlib.resources
import os
from pathlib import Path
from typing import Any

from ..files import builtin_descriptions, read_text
from .fields import CaseError, suggest
from .model import Case, default_tail_start
from .toml_io import CASE_FILE, case_from_toml, check_overrides, is_default_tail

__all__ = ["BUILTIN_CASES", "case_text", "list_cases", "load_case"]

#: Names of the built-in cases, in presentation order.
BUILTIN_CASES: tuple[str, ...] = (
    "paper",
    "symmetric-tv",
    "asymmetric-ti",
    "symmetric-ti",
    "unconstrained",
)


def _builtin_resource(name: str) -> Any:
    return importlib.resources.files("ubf_verify.cases").joinpath(f"{name}.toml")


def case_text(name: str) -> str:
    """Raw TOML text of a built-in case.

    Parameters
    ----------
    name : str
        One of :data:`BUILTIN_CASES`.

    Raises
    ------
    CaseError
        If there is no built-in case of that name.
    """
    if name not in BUILTIN_CASES:
        raise CaseError(
            f"built-in:{name}",
            "",
            f"no built-in case named {name!r}{suggest(name, BUILTIN_CASES)}; "
            f"built-in cases: {', '.join(BUILTIN_CASES)}",
        )
    return _builtin_resource(name).read_text(encoding="utf-8")


def list_cases() -> list[tuple[str, str]]:
    """Built-in cases as ``(name, description)`` pairs (the title if no description)."""
    return builtin_descriptions(BUILTIN_CASES, case_text)


def load_case(case: str | os.PathLike[str] | Case, **overrides: Any) -> Case:
    """Load and validate a case.

    Parameters
    ----------
    case : str, path-like or Case
        A :class:`Case` (returned as is, or with the overrides applied), the name of a
        built-in case (see :func:`list_cases`), or the path of a TOML case file.
    **overrides
        As for :func:`case_from_toml`, for a :class:`Case` too.

    Returns
    -------
    Case
        The validated case.

    Raises
    ------
    CaseError
        If the file does not exist, cannot be read, is not valid TOML, or describes an
        invalid case.
    """
    if isinstance(case, Case):
        changes: dict[str, Any] = check_overrides(overrides, case.source)
        if not changes:
            return case
        if "t_final" in changes and "tail_start" not in changes:
            if is_default_tail(case.tail_start, case.t_final):
                changes["tail_start"] = default_tail_start(changes["t_final"])
        return case.replace(**changes)
    if isinstance(case, str) and case in BUILTIN_CASES:
        given = tuple(sorted((k, v) for k, v in overrides.items() if v is not None))
        try:
            hash(given)
        except TypeError:  # an unhashable override value: parsed afresh, and refused there
            return case_from_toml(case_text(case), source=f"built-in:{case}", **overrides)
        return _parsed_builtin(case_text(case), case, given)
    if not isinstance(case, (str, os.PathLike)):
        raise CaseError("<case>", "", f"expected a case name, path or Case, got {case!r}")
    path = Path(case)
    source = os.fspath(case)
    if not path.exists() or path.is_dir():
        what = "is a directory, not a case file" if path.is_dir() else "no such case file"
        raise CaseError(
            source,
            "",
            f"{what}{suggest(source, BUILTIN_CASES)}; built-in cases: {', '.join(BUILTIN_CASES)}",
        )
    text = read_text(path, CASE_FILE, source=source)
    return case_from_toml(text, source=source, **overrides)


@functools.lru_cache(maxsize=32)
def _parsed_builtin(text: str, name: str, overrides: tuple[tuple[str, Any], ...]) -> Case:
    """A built-in case parsed once per content and overrides.

    A :class:`Case` is immutable (frozen, read-only arrays), so every caller may share
    one; keyed by the file's text, an edited file is read afresh. Sharing also keeps the
    signals' compiled evaluators (built on first use), which a fresh parse would rebuild.
    """
    return case_from_toml(text, source=f"built-in:{name}", **dict(overrides))

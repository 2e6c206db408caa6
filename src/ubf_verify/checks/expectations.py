"""Expected verdicts: a record of what each claim should come out as, for CI.

An expectation maps claim ids to the verdict (or the list of verdicts) each claim is expected
to get. ``ubf-verify check --expect FILE|NAME`` compares the verdicts of a run against it, so a
CI job can say "(15) is expected to fail; fail me on anything else". A claim the expectation
does not list is expected not to fail (any verdict but ``failed``), which is the meaning of the
exit code of ``check`` without an expectation.

File formats (chosen by the suffix): TOML or JSON, either flat::

    eq15 = "failed"
    thm1-9 = ["passed", "proven"]

or one table per barrier (as the built-in expectations are written)::

    [universal]
    eq15 = "failed"
    [traditional]
    thm1-9 = "failed"

Built-in expectations (package data, ``ubf_verify/checks/expected/NAME.toml``):

``paper``
    the verdicts of the default run of ``ubf-verify check --case paper`` (200 examples, seed 0,
    20 s trajectories) for the universal and the traditional barrier.
"""

from __future__ import annotations

import importlib.resources
import json
import os
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tomli_w

from ..errors import UserInputError
from ..files import InputKind, atomic_write, read_json, read_toml
from . import CLAIMS, VERDICTS
from ._common import CheckResult

__all__ = [
    "BUILTIN_EXPECTATIONS",
    "Expectation",
    "Mismatch",
    "check_expectation_path",
    "compare_verdicts",
    "expectation_text",
    "load_expectation",
    "write_expectation",
]

#: Names of the built-in expectations.
BUILTIN_EXPECTATIONS: tuple[str, ...] = ("paper",)

#: Verdicts that do not refute a claim: what an unlisted claim is expected to get.
NOT_FAILED: tuple[str, ...] = tuple(v for v in VERDICTS if v != "failed")

#: An expectation: claim id -> allowed verdicts.
Expectation = dict[str, tuple[str, ...]]

_FORMATS = (".toml", ".json")
#: Largest accepted expectation file [bytes].
MAX_EXPECTATION_BYTES = 1_000_000


def _file_error(source: str, key: str, reason: str) -> UserInputError:
    return UserInputError(f"{source}: {key}: {reason}" if key else f"{source}: {reason}")


#: An expectation file, as the bounded reader reads it.
_EXPECTATION_FILE = InputKind("expectation file", MAX_EXPECTATION_BYTES, _file_error)


@dataclass(frozen=True)
class Mismatch:
    """A claim whose verdict is not one of the expected ones.

    Attributes
    ----------
    claim_id : str
        The claim.
    expected : tuple of str
        The verdicts the expectation allows.
    got : str
        The verdict of the run.
    counterexample : dict or None
        The run's counterexample, when it found one.
    listed : bool
        Whether the expectation lists the claim (``False``: expected not to fail by default).
    """

    claim_id: str
    expected: tuple[str, ...]
    got: str
    counterexample: dict[str, Any] | None = None
    listed: bool = True

    def describe(self) -> str:
        """One line: claim, expected verdict(s), verdict of the run."""
        expected = " or ".join(self.expected) if self.listed else "not failed (not listed)"
        line = f"{self.claim_id}: expected {expected}, got {self.got}"
        if self.got == "failed" and self.counterexample:
            text = json.dumps(self.counterexample, default=str)
            line += f"; counterexample {text if len(text) <= 300 else text[:297] + '...'}"
        return line


def _parse(data: Any, source: str, barrier: str) -> Expectation:
    """Validate the parsed file and pick the barrier's table when there is one per barrier."""
    if not isinstance(data, Mapping):
        raise UserInputError(f"{source}: expected a mapping of claim id to verdict(s)")
    tables = [k for k, v in data.items() if isinstance(v, Mapping)]
    if tables:
        if len(tables) != len(data):
            flat = sorted(k for k in data if k not in tables)
            raise UserInputError(
                f"{source}: mixes per-barrier tables ({', '.join(tables)}) with claims at the "
                f"top level ({', '.join(flat)}); use one or the other"
            )
        if barrier not in data:
            raise UserInputError(
                f"{source}: no expectation for barrier {barrier!r}; "
                f"the file has: {', '.join(tables)}"
            )
        data = data[barrier]
        source = f"{source} [{barrier}]"
    out: Expectation = {}
    for cid, value in data.items():
        if cid not in CLAIMS:
            raise UserInputError(
                f"{source}: unknown claim {cid!r}; allowed: {', '.join(CLAIMS)}"
            )
        values = [value] if isinstance(value, str) else value
        if not isinstance(values, list) or not values or not all(
            isinstance(v, str) for v in values
        ):
            raise UserInputError(
                f"{source}, claim {cid}: expected a verdict or a non-empty list of verdicts, "
                f"got {value!r}"
            )
        for v in values:
            if v not in VERDICTS:
                raise UserInputError(
                    f"{source}, claim {cid}: unknown verdict {v!r}; allowed: {', '.join(VERDICTS)}"
                )
        out[cid] = tuple(dict.fromkeys(values))
    return out


def load_expectation(spec: str | os.PathLike[str], barrier: str = "universal") -> Expectation:
    """Read an expectation from a TOML or JSON file, or a built-in one by name.

    Parameters
    ----------
    spec : str or path-like
        A file (``.toml`` or ``.json``) or the name of a built-in expectation
        (:data:`BUILTIN_EXPECTATIONS`). An existing file wins over a built-in name.
    barrier : str
        Barrier of the run; selects the table of a file written per barrier.

    Returns
    -------
    dict
        Claim id -> tuple of allowed verdicts.

    Raises
    ------
    UserInputError
        For a missing or unreadable file, a syntax error, an unknown claim or verdict, or no
        table for ``barrier`` (the message names the file, the key and what is allowed).
    """
    path = Path(spec)
    if not path.exists() and str(spec) in BUILTIN_EXPECTATIONS:
        resource = importlib.resources.files("ubf_verify.checks").joinpath(
            f"expected/{spec}.toml"
        )
        source = f"built-in expectation {spec!r}"
        data = tomllib.loads(resource.read_text(encoding="utf-8"))
        if barrier not in data:
            raise UserInputError(
                f"{source} covers the barriers {', '.join(data)}, not {barrier!r}; "
                "write your own with --write-expect"
            )
        return _parse(data, source, barrier)
    if path.suffix.lower() not in _FORMATS:
        if not path.exists():
            raise UserInputError(
                f"no expectation file {str(spec)!r} and no built-in expectation of that name; "
                f"built-ins: {', '.join(BUILTIN_EXPECTATIONS)}; files end in .toml or .json"
            )
        raise UserInputError(f"expectation file {path}: use a .toml or .json file")
    source = f"expectation file {path}"
    if path.suffix.lower() == ".toml":
        data = read_toml(path, _EXPECTATION_FILE, source=source)
    else:
        data = read_json(path, _EXPECTATION_FILE, source=source)
    return _parse(data, source, barrier)


def compare_verdicts(
    results: Iterable[CheckResult], expected: Mapping[str, Sequence[str]]
) -> list[Mismatch]:
    """The results whose verdict the expectation does not allow.

    A claim absent from ``expected`` is expected not to fail; claims of ``expected`` that were
    not run are ignored.
    """
    out = []
    for r in results:
        listed = r.claim_id in expected
        allowed = tuple(expected[r.claim_id]) if listed else NOT_FAILED
        if r.verdict not in allowed:
            out.append(Mismatch(r.claim_id, allowed, r.verdict, r.counterexample, listed))
    return out


def check_expectation_path(path: str | os.PathLike[str]) -> Path:
    """Validate where ``--write-expect`` will write, before any work.

    Raises
    ------
    UserInputError
        If the suffix is not ``.toml`` or ``.json`` or the path is a folder.
    """
    path = Path(path)
    if path.suffix.lower() not in _FORMATS:
        raise UserInputError(f"expectation file {path}: use a .toml or .json file")
    if path.is_dir():
        raise UserInputError(f"expectation file {path} is a folder")
    return path


def expectation_text(results: Iterable[CheckResult], fmt: str = "toml", *,
                     header: str = "") -> str:  # fmt: skip
    """The verdicts of ``results`` as an expectation file (flat: claim id = verdict).

    Parameters
    ----------
    results : iterable of CheckResult
        The run to record.
    fmt : {"toml", "json"}
        File format.
    header : str
        A comment line for TOML (what run the verdicts come from); ignored for JSON.
    """
    verdicts = {r.claim_id: r.verdict for r in results}
    if fmt == "json":
        return json.dumps(verdicts, indent=2) + "\n"
    comments = "".join(f"# {line}\n" for line in header.splitlines())
    return comments + tomli_w.dumps(verdicts)


def write_expectation(path: str | os.PathLike[str], results: Iterable[CheckResult], *,
                      header: str = "") -> Path:  # fmt: skip
    """Write the verdicts of ``results`` to ``path`` (``.toml`` or ``.json``), atomically."""
    path = check_expectation_path(path)
    text = expectation_text(results, path.suffix.lower().lstrip("."), header=header)
    return atomic_write(path, lambda fh: fh.write(text))

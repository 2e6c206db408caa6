"""Method files: a controller as a small TOML file, read and written from one schema.

A method file names a barrier ``V`` and the choices of the law (17)/(28)::

    name = "tangent"                       # the method's id in reports
    label = "tangent barrier"              # optional: legends and tables
    [barrier]
    name = "tangent"                       # optional: the barrier's name (default: name)
    V = "k**2/pi * tan(pi*E**2/2)"         # V(E, k) with E = z1/k; or use z and k
    [law]
    n = "derived"      # "derived": n = k_dot (dV/dk)/(dV/dz), Remark 3; "zero": n = 0, as (39)
    hbar1 = true       # the Hbar1 z1 term in the virtual control, as (17) and (39)
    observer = true    # the method's default observer setting

The built-in methods (``pbf``, ``tbf``, ``quadratic``, ``tangent``) are files of exactly this
kind, shipped in ``ubf_verify/methods/builtin`` and read by the same code.
"""

from __future__ import annotations

import importlib.resources
import os
import re
from dataclasses import dataclass
from typing import Any

import tomli_w

from ..errors import InputFileError, UserInputError, suggest
from ..files import InputKind, parse_toml, read_text
from ..tables import Converter, Derived, Key, Reader, Table, choice, subtable

__all__ = [
    "BUILTIN_METHODS",
    "METHOD_FILE",
    "MethodFileError",
    "MethodSpecification",
    "builtin_specification",
    "method_file_text",
    "read_method_file",
    "specification_data",
    "specification_from_toml",
    "specification_to_toml",
]

#: Names of the built-in method files, in report order.
BUILTIN_METHODS: tuple[str, ...] = ("pbf", "tbf", "quadratic", "tangent")

_N_MODES = ("derived", "zero")
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.]{0,39}$")
#: Largest accepted method file [bytes].
MAX_FILE_BYTES = 64 * 1024
#: Deepest accepted nesting of a method file's tables (it needs 2).
MAX_NESTING = 8


class MethodFileError(InputFileError):
    """A method file that cannot be read; the message names the file, the key and the reason."""

    what = "method"


#: A method file, as the bounded reader reads it.
METHOD_FILE = InputKind("method file", MAX_FILE_BYTES, MethodFileError)


@dataclass(frozen=True)
class MethodSpecification:
    """The plain content of a method file (no derived objects).

    Attributes
    ----------
    name : str
        The method's id in reports (``-obs``/``-noobs`` are appended for the other observer
        setting).
    label : str
        One line for legends and tables.
    barrier_name : str
        The barrier's name.
    V : str
        The barrier text, ``V(E, k)`` or ``V(z, k)``.
    n : str
        ``"derived"`` (Remark 3) or ``"zero"`` (Eq. (39)).
    hbar1 : bool
        Whether the virtual control carries the ``Hbar1 z1`` term of Eq. (17).
    observer : bool
        Default observer setting (Eq. (24)).
    source : str
        Where it was read from (a path or ``builtin:NAME``).
    """

    name: str
    label: str
    barrier_name: str
    V: str
    n: str
    hbar1: bool
    observer: bool
    source: str


def _identifier(what: str) -> Converter:
    def convert(r: Reader, value: Any, key: str) -> str:
        name = r.string(value, key)
        if not _NAME.match(name):
            raise r.error(key, f"{name!r} is not a {what} (a letter, then up to 39 letters, "
                          "digits, '_' or '.')")  # fmt: skip
        return name

    return convert


def _method_id(r: Reader, value: Any, key: str) -> str:
    name = _identifier("method id")(r, value, key)
    if name.endswith(("-obs", "-noobs")):
        raise r.error(key, "must not end in -obs or -noobs (those are ids)")
    return name


def _label(r: Reader, value: Any, key: str) -> str:
    label = r.string(value, key)
    if any(ord(ch) < 32 or ord(ch) == 127 for ch in label) or len(label) > 200:
        raise r.error(key, "must be one line of at most 200 characters without control "
                      "characters")  # fmt: skip
    return label


#: ``[barrier]``: the barrier's name (default: the method's) and its text.
_BARRIER = Table((Key("name", _identifier("barrier name")), Key("V", Reader.string, required=True)))
#: ``[law]``: the choices of the law (17)/(28), each with its default.
_LAW = Table((
    Key("n", choice(_N_MODES), default="derived"),
    Key("hbar1", Reader.boolean, default=True),
    Key("observer", Reader.boolean, default=True),
))  # fmt: skip
#: The top level of a method file.
_FILE = Table((
    Key("name", _method_id, required=True),
    Key("label", _label, default=Derived(lambda values: values["name"])),
    Key("barrier", subtable(_BARRIER), required=True),
    Key("law", subtable(_LAW)),
))  # fmt: skip


def specification_from_toml(text: str, *, source: str = "<string>") -> MethodSpecification:
    """Read a method file's text (see the module notes); nothing is evaluated."""
    data = parse_toml(text, source=source, max_depth=MAX_NESTING, error=MethodFileError)
    r = Reader(source, MethodFileError)
    values = r.read(data, _FILE)
    barrier = values["barrier"]
    law = values["law"] if "law" in values else r.read({}, _LAW, "law.")
    return MethodSpecification(
        name=values["name"],
        label=values["label"],
        barrier_name=barrier.get("name", values["name"]),
        V=barrier["V"],
        n=law["n"],
        hbar1=law["hbar1"],
        observer=law["observer"],
        source=source,
    )


def specification_data(spec: MethodSpecification) -> dict[str, Any]:
    """The data of ``spec``'s method file (what :func:`tomllib.loads` gives for its text):
    every key, in the layout of the module notes."""
    return {
        "name": spec.name,
        "label": spec.label,
        "barrier": {"name": spec.barrier_name, "V": spec.V},
        "law": {"n": spec.n, "hbar1": spec.hbar1, "observer": spec.observer},
    }


def specification_to_toml(spec: MethodSpecification) -> str:
    """``spec`` as a method file's text; reading it gives ``spec`` again (but its ``source``)."""
    return tomli_w.dumps(specification_data(spec))


def read_method_file(path: str | os.PathLike[str]) -> MethodSpecification:
    """Read a method file from disk (a regular file of at most :data:`MAX_FILE_BYTES`, UTF-8;
    see :func:`ubf_verify.files.read_text`)."""
    source = os.fspath(path)
    text = read_text(path, METHOD_FILE, source=source)
    return specification_from_toml(text, source=source)


def _builtin_resource(name: str) -> Any:
    return importlib.resources.files("ubf_verify.methods").joinpath("builtin", f"{name}.toml")


def method_file_text(name: str) -> str:
    """The text of the built-in method file ``name`` (to copy and edit)."""
    if name not in BUILTIN_METHODS:
        raise UserInputError(
            f"unknown built-in method {name!r}{suggest(name, BUILTIN_METHODS)}; "
            f"built-in: {', '.join(BUILTIN_METHODS)}"
        )
    return _builtin_resource(name).read_text(encoding="utf-8")


def builtin_specification(name: str) -> MethodSpecification:
    """The specification of the built-in method ``name``."""
    return specification_from_toml(method_file_text(name), source=f"builtin:{name}")
